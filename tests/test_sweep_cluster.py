"""Sweeps on a Dask distributed cluster (`--scheduler`): the same table as local processes."""

from __future__ import annotations

import csv

import pytest

from tisim.scene import SceneError
from tisim.sweep import sweep

from conftest import SCENES

COARSE = ("mesh.element_size=1.0e-3", "loading.max_displacement=1.0e-3", "loading.increments=2")
PARAMS = [("gas.initial_pressure_ratio", ["0", "0.3", "0.7"]), ("bubbles.0.membrane.thickness", ["0.2e-3", "0.3e-3"])]


def _table(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r.pop("wall_time_s")
    return rows


def test_six_case_sweep_on_a_local_dask_cluster_matches_the_local_sweep(tmp_path):
    """6 cases through a LocalCluster (2 worker processes, 1 thread each) against the local
    process pool: sweep.csv identical except the wall times (both run solver.threads = 1,
    which is deterministic)."""
    distributed = pytest.importorskip("distributed")
    local = sweep(SCENES / "single_bubble.yaml", PARAMS, tmp_path / "local", jobs=2, overrides=COARSE)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = sweep(
            SCENES / "single_bubble.yaml",
            PARAMS,
            tmp_path / "dask",
            overrides=COARSE,
            scheduler=cluster.scheduler_address,
        )
    assert len(remote.cases) == 6 and all(c.converged for c in remote.cases)
    assert _table(tmp_path / "dask" / "sweep.csv") == _table(tmp_path / "local" / "sweep.csv")
    assert [c.summary["force_at_max_displacement_N_per_m"] for c in remote.cases] == [
        c.summary["force_at_max_displacement_N_per_m"] for c in local.cases
    ]


def test_unreachable_scheduler_is_a_clear_input_error(tmp_path):
    pytest.importorskip("distributed")
    with pytest.raises(SceneError, match="--scheduler tcp://127.0.0.1:9: cannot connect"):
        sweep(SCENES / "single_bubble.yaml", PARAMS[:1], tmp_path, overrides=COARSE, scheduler="tcp://127.0.0.1:9")
