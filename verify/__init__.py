"""verify: independent checkers of the conditions optcoord's designs rely on.

Each checker takes plain data (arrays, nested lists, scipy.sparse matrices, and the problem
file's expression strings, read by :mod:`verify.expressions`), recomputes its condition from
the numbers with its own code, and returns a :class:`~verify.verdict.Verdict`.  The package imports
nothing of optcoord, transitively (a test checks it in a fresh interpreter), so that a bug in a
design cannot hide in the check of the same design.

Modules: :mod:`~verify.completeness` (Definitions 2-3), :mod:`~verify.gain_conditions`
(Theorems 1-2), :mod:`~verify.lyapunov` (decrease, contraction, Theorem 4),
:mod:`~verify.optimality` (Theorem 3, epsilon-Nash gaps), :mod:`~verify.observers`
(Theorem 5), :mod:`~verify.coverage` (Sec. 6.2), :mod:`~verify.run_consistency` (a run is a
solution of its closed loop); and their own :mod:`~verify.inputs`,
:mod:`~verify.expressions`, :mod:`~verify.trajectories`.
"""

from verify.inputs import InvalidInput
from verify.verdict import Verdict

__all__ = ["InvalidInput", "Verdict"]
