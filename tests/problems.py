"""Problems shared by the tests, read from the files optcoord ships, so that no matrix of the
report is pasted into a test: the sequences (5) and (7) of the report's Example 1."""

import tomllib

from optcoord.io.examples import example_path


def network_matrices(example: str) -> list[list[list[int]]]:
    """The ``network.matrices`` of a shipped example, as nested lists."""
    return tomllib.loads(example_path(example).read_text())["network"]["matrices"]


SEQUENCE_5 = network_matrices("report_sequence_5.toml")
"""The report's sequence (5): three agents, a period of three matrices."""

SEQUENCE_7 = network_matrices("report_sequence_7.toml")
"""The report's sequence (7)."""
