"""Sweeps and calibrations on a Dask distributed cluster (`--scheduler`): the same results as local processes."""

from __future__ import annotations

import csv

import pytest

from tisim.scene import SceneError
from tisim.sweep import sweep

from conftest import SCENES
from test_calibrate import spec_text, targets_for, write_spec
from tisim.calibrate import calibrate

# under pytest-xdist on the worker of the session pool's tests (conftest.workers), which also holds
# the one Dask cluster (conftest.dask_cluster)
pytestmark = pytest.mark.xdist_group("pool")

COARSE = ("mesh.element_size=1.0e-3", "loading.max_displacement=1.0e-3", "loading.increments=2")
PARAMS = [("gas.initial_pressure_ratio", ["0", "0.3", "0.7"]), ("bubbles.0.membrane.thickness", ["0.2e-3", "0.3e-3"])]


def _table(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r.pop("wall_time_s")
    return rows


def test_six_case_sweep_on_a_local_dask_cluster_matches_the_local_sweep(tmp_path, dask_cluster, workers):
    """6 cases through a LocalCluster (2 worker processes, 1 thread each) against the local
    process pool: sweep.csv identical except the wall times (both run solver.threads = 1,
    which is deterministic)."""
    local = sweep(SCENES / "single_bubble.yaml", PARAMS, tmp_path / "local", overrides=COARSE, workers=workers)
    remote = sweep(
        SCENES / "single_bubble.yaml",
        PARAMS,
        tmp_path / "dask",
        overrides=COARSE,
        scheduler=dask_cluster.scheduler_address,
    )
    assert len(remote.cases) == 6 and all(c.converged for c in remote.cases)
    assert _table(tmp_path / "dask" / "sweep.csv") == _table(tmp_path / "local" / "sweep.csv")
    assert [c.summary["force_at_max_displacement_N_per_m"] for c in remote.cases] == [
        c.summary["force_at_max_displacement_N_per_m"] for c in local.cases
    ]


def test_unreachable_scheduler_is_a_clear_input_error(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr("tisim.sweep.SCHEDULER_TIMEOUT_S", 1.0)  # nothing listens there: no need to wait 10 s
    with pytest.raises(SceneError, match="--scheduler tcp://127.0.0.1:9: cannot connect"):
        sweep(SCENES / "single_bubble.yaml", PARAMS[:1], tmp_path, overrides=COARSE, scheduler="tcp://127.0.0.1:9")


@pytest.mark.parametrize("scene", ["single_bubble.yaml", "own_mesh.yaml"])
def test_workers_that_do_not_share_the_clients_disk_or_folder(tmp_path, monkeypatch, scene, dask_cluster):
    """The client in one folder with a relative scene path and a relative output folder, the
    workers in another working directory: the scene goes to the workers as data, the case
    folders come back and are written by the client; the workers' folder stays empty. An own
    mesh file travels with its scene. (Before, the workers got the scene's relative path: "cannot
    read file".)"""
    import os
    import shutil

    import distributed

    client_dir, worker_dir = tmp_path / "client", tmp_path / "worker"
    client_dir.mkdir()
    worker_dir.mkdir()
    shutil.copy(SCENES / scene, client_dir / "cell.yaml")
    shutil.copytree(SCENES / "meshes", client_dir / "meshes")
    monkeypatch.chdir(client_dir)
    with distributed.Client(dask_cluster.scheduler_address) as c:
        home = c.run(os.getcwd)
        c.run(os.chdir, str(worker_dir))
    try:
        res = sweep("cell.yaml", PARAMS[:1], "out", overrides=COARSE, scheduler=dask_cluster.scheduler_address)
    finally:
        with distributed.Client(dask_cluster.scheduler_address) as c:
            for address, folder in home.items():
                c.run(os.chdir, folder, workers=[address])
    assert len(res.cases) == 3 and all(case.converged for case in res.cases)
    for case in res.cases:
        folder = client_dir / "out" / case.case.name
        assert case.outdir.resolve() == folder.resolve()
        assert (folder / "summary.json").exists() and (folder / "history.csv").exists()
    assert list(worker_dir.iterdir()) == []
    # a rerun reads every case back (the record names the client's scene, not the worker's copy)
    again = sweep("cell.yaml", PARAMS[:1], "out", overrides=COARSE, scheduler="tcp://127.0.0.1:9")
    assert all(case.reused for case in again.cases)


def test_calibration_on_a_local_dask_cluster_matches_the_local_pool(tmp_path, workers, dask_cluster):
    """The trials' runs through a LocalCluster (--scheduler) give the same trials as the local
    worker pool: the same points and quantities (to round-off, as in the resume test). The
    targets are near the true point's quantities; their values do not matter here."""
    spec = write_spec(tmp_path, spec_text(targets_for({"F0": 242.0, "area3": 2.66e-5}), trials=3))
    local = calibrate(spec, tmp_path / "local", confirm=False, workers=workers)
    remote = calibrate(spec, tmp_path / "dask", scheduler=dask_cluster.scheduler_address, confirm=False)
    assert [r["values"] for r in remote.trials] == [r["values"] for r in local.trials]
    for a, b in zip(remote.trials, local.trials):
        assert a["quantities"] == pytest.approx(b["quantities"], rel=1e-6)
