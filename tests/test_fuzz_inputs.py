"""No input a user can type escapes the project's own errors.

Every shipped example and documented snippet, mutated structurally and byte-wise
(``tests/fuzz_cases.py``), then loaded and validated by each command; problem files with
text-level faults, damaged records, run directories and campaign files
(``tests/fuzz_files.py``), each read by its reader.  Fixed seed (the
derandomized profile) and a bounded budget; the long run is ``benchmarks/fuzz_inputs.py``.
"""

import pytest
from fuzz_cases import SEEDS, bytewise, run_case, structural, to_text
from fuzz_files import FILE_KINDS, run_file_case
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

BUDGET = settings(
    max_examples=3500,  # a fixed, derandomized set; the long run covers 100,000
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def test_the_seeds_cover_the_examples_and_the_docs():
    assert len([n for n in SEEDS if n.endswith(".toml")]) >= 6
    assert any(n.startswith("README.md#") for n in SEEDS)
    assert any(n.startswith("problem-files.md#") for n in SEEDS)


@BUDGET
@given(structural())
def test_structural_mutations_load_or_are_refused_cleanly(case):
    _, data = case
    run_case(*to_text(data))


@BUDGET
@given(bytewise())
def test_bytewise_mutations_load_or_are_refused_cleanly(case):
    _, raw = case
    run_case(".toml", raw)


FILE_BUDGET = settings(BUDGET, max_examples=400)


@pytest.mark.parametrize("kind", sorted(FILE_KINDS))
@FILE_BUDGET
@given(data=st.data())
def test_damaged_files_of_each_kind_are_refused_or_read_cleanly(kind, data):
    """Problem text with text-level faults, records, run directories and campaign files."""
    run_file_case(kind, data.draw(FILE_KINDS[kind]))
