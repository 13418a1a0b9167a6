"""A `Workers` pool kept over several `run_cases` calls (as `tisim reproduce` does): the same
processes serve every call, and the results are those of another pool."""

from __future__ import annotations

import pytest

from tisim.sweep import Workers, grid_cases, run_cases

from conftest import SCENES

COARSE = ("mesh.element_size=1.0e-3", "loading.max_displacement=1.0e-3", "loading.increments=2")


@pytest.mark.xdist_group("pool")  # with the other tests of the session pool (conftest.workers)
def test_workers_serve_several_calls_with_the_same_processes_and_results(tmp_path, workers):
    cases = grid_cases(SCENES / "single_bubble.yaml", [("gas.initial_pressure_ratio", ["0", "0.3"])], COARSE)
    other = run_cases(cases, tmp_path / "other", workers=workers)  # the session's pool, which ran other cases
    with Workers(2) as pool:
        first = run_cases(cases[:1], tmp_path / "shared", workers=pool)
        pids = set(pool._pool._processes)
        second = run_cases(cases[1:], tmp_path / "shared", workers=pool)
        assert set(pool._pool._processes) == pids  # no new process for the second call
    assert pool._pool is None  # shut down on leaving the block
    shared = first + second
    assert all(r.converged for r in other + shared)
    # both pools of 2 give each case cores // 2 threads, and a model this small steps serially: deterministic
    assert [r.summary["force_at_max_displacement_N_per_m"] for r in shared] == [
        r.summary["force_at_max_displacement_N_per_m"] for r in other
    ]
    assert [r.summary["total_steps"] for r in shared] == [r.summary["total_steps"] for r in other]


def test_stopped_workers_refuse_new_cases_instead_of_starting_a_new_pool():
    """`tisim reproduce` stops both configurations when one fails: the other one's thread
    must not get fresh processes on its next call."""
    workers = Workers(1)
    workers.terminate()
    with pytest.raises(RuntimeError, match="the pool was stopped"):
        workers.submit(None, [], "")
    assert workers._pool is None
