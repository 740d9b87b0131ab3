"""optcoord: design and verification of multiagent coordination controllers.

The designs of the technical report "Multiagent task coordination using a distributed
optimization approach", as a library: network conditions, discontinuous cooperative control,
optimal cooperative control and applications.  The checkers live in the sibling package
:mod:`verify`.
"""

from optcoord.errors import DimensionError, ExpressionError, OptcoordError, SpecError, TopologyError
from optcoord.network import SwitchingSequence, Topology, pinning, range_topology, union

__all__ = [
    "DimensionError",
    "ExpressionError",
    "OptcoordError",
    "SpecError",
    "SwitchingSequence",
    "Topology",
    "TopologyError",
    "__version__",
    "pinning",
    "range_topology",
    "union",
]

__version__ = "0.1.0"
