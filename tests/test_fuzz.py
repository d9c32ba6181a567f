"""Fuzzing the readers: mutated bytes of every file kind give typed errors, never a traceback.

Each example mutates one file of a valid demonstration (Parquet, CSV, rosbag2 in
sqlite3 and MCAP storage, and each one's ``setup.yaml`` and the bag's
``metadata.yaml``) with 1–3 byte edits drawn by hypothesis, and runs the readers
and checks (:func:`fuzzing.run_case`). A few hundred examples here; the long
seeded run is ``benchmarks/fuzz.py``.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fuzzing import OPS, TARGETS, TOKENS, Mutation, make_seeds, run_case

MUTATION = st.builds(Mutation, op=st.sampled_from(OPS),
                     where=st.floats(0.0, 1.0, exclude_max=True),
                     size=st.integers(1, 64), token=st.integers(0, len(TOKENS) - 1),
                     value=st.integers(0, 255))
FUZZ = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return make_seeds(tmp_path_factory.mktemp("seeds"))


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("work")


CASES = [(fmt, target) for fmt, targets in TARGETS.items() for target in targets]


@pytest.mark.parametrize(("fmt", "target"), CASES, ids=[f"{f}-{t}" for f, t in CASES])
@FUZZ
@given(mutations=st.lists(MUTATION, min_size=1, max_size=3))
def test_mutated_files_give_only_typed_errors(seeds, work, fmt, target, mutations):
    outcome = run_case(seeds[fmt], work, target, mutations)
    assert outcome.kind != "untyped", f"{fmt} {target} {mutations}:\n{outcome.detail}"


def test_the_unmutated_seeds_are_valid(seeds, work):
    """The fuzzing starts from valid recordings, so a rejection is the mutation's doing."""
    for fmt, target in CASES:
        assert run_case(seeds[fmt], work, target, []).kind == "accepted", (fmt, target)
