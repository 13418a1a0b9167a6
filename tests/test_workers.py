"""A `Workers` pool kept over several `run_cases` calls (as `tisim reproduce` does): the same
processes serve every call, and the results are those of a pool of the call's own."""

from __future__ import annotations

import pytest

from tisim.sweep import Workers, grid_cases, run_cases

from conftest import SCENES

COARSE = ("mesh.element_size=1.0e-3", "loading.max_displacement=1.0e-3", "loading.increments=2")


def test_workers_serve_several_calls_with_the_same_processes_and_results(tmp_path):
    cases = grid_cases(SCENES / "single_bubble.yaml", [("gas.initial_pressure_ratio", ["0", "0.3"])], COARSE)
    fresh = run_cases(cases, tmp_path / "fresh", jobs=2)
    with Workers(2) as workers:
        first = run_cases(cases[:1], tmp_path / "shared", workers=workers)
        pids = set(workers._pool._processes)
        second = run_cases(cases[1:], tmp_path / "shared", workers=workers)
        assert set(workers._pool._processes) == pids  # no new process for the second call
    assert workers._pool is None  # shut down on leaving the block
    shared = first + second
    assert all(r.converged for r in fresh + shared)
    # both pools give each case cores // 2 threads, and a model this small steps serially: deterministic
    assert [r.summary["force_at_max_displacement_N_per_m"] for r in shared] == [
        r.summary["force_at_max_displacement_N_per_m"] for r in fresh
    ]
    assert [r.summary["total_steps"] for r in shared] == [r.summary["total_steps"] for r in fresh]


def test_stopped_workers_refuse_new_cases_instead_of_starting_a_new_pool():
    """`tisim reproduce` stops both configurations when one fails: the other one's thread
    must not get fresh processes on its next call."""
    workers = Workers(1)
    workers.terminate()
    with pytest.raises(RuntimeError, match="the pool was stopped"):
        workers.submit(None, [], "")
    assert workers._pool is None
