"""Interrupted work loses nothing: a sweep killed with SIGKILL mid-way resumes to the same
table as an uninterrupted one; SIGINT / SIGTERM stop a run cleanly with the converged
increments written and marked incomplete; existing outputs are not overwritten without
--force."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tisim.sweep import sweep

from conftest import SCENES, tisim_cli

PRESSURES = ["0", "0.1", "0.2", "0.3", "0.4", "0.5"]
SETS = ["mesh.element_size=1.0e-3", "loading.increments=3"]
SWEEP = ["sweep", str(SCENES / "single_bubble.yaml"), "--param", "gas.initial_pressure_ratio=" + ",".join(PRESSURES)]
SWEEP += ["-j", "2", "-q", "--set", SETS[0], "--set", SETS[1]]
RUN = [sys.executable, "-m", "tisim"]


def _table(path):
    """sweep.csv without the columns that measure the machine (wall time)."""
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]


@pytest.mark.xdist_group("pool")  # with the other tests of the session pool (conftest.workers)
def test_sweep_killed_with_sigkill_resumes_to_the_uninterrupted_table(tmp_path, workers):
    # the uninterrupted reference in this process, on the session's pool (the same cases and table)
    grid = [("gas.initial_pressure_ratio", PRESSURES)]
    sweep(SCENES / "single_bubble.yaml", grid, tmp_path / "whole", overrides=SETS, workers=workers)

    out = tmp_path / "killed"
    p = subprocess.Popen(RUN + SWEEP + ["-o", str(out)], start_new_session=True, stdout=subprocess.DEVNULL)
    t0 = time.time()
    while len(list(out.glob("*/summary.json"))) < 2 and time.time() - t0 < 300:
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGKILL)  # the sweep and its workers, mid-way
    p.wait()
    finished = {s.parent.name: s.read_text() for s in out.glob("*/summary.json")}
    assert 2 <= len(finished) < 6, f"{len(finished)} cases had finished when the sweep was killed"
    assert not (out / "sweep.csv").exists()

    # resumed in this process on the session's pool (the command's own pool would load the kernels again)
    sweep(SCENES / "single_bubble.yaml", grid, out, overrides=SETS, workers=workers)
    assert _table(out / "sweep.csv") == _table(tmp_path / "whole" / "sweep.csv")
    for name, text in finished.items():  # complete cases were read back, not rerun (same wall time)
        assert (out / name / "summary.json").read_text() == text
    print(f"killed after {len(finished)} of 6 cases; resumed table equals the uninterrupted one")


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (/proc/PID/stat fields 14 and 15), 0 once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_sigterm_stops_a_sweep_and_its_workers(tmp_path):
    """SIGTERM to the sweep's main process while both workers are in a case (each has used 3 s of
    CPU: started, kernels loaded and more than a second into its first case of ~50 s): it stops
    its workers instead of waiting for their cases, exits 130 and leaves no process running."""
    out = tmp_path / "sw"
    # cases of ~50 s of CPU: none ends within the test, even after a cold compile
    slow = SWEEP[:-1] + ["loading.increments=150"]
    p = subprocess.Popen(RUN + slow + ["-o", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    workers: list[int] = []
    while time.time() - t0 < 300:
        workers = [
            int(c) for c in subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True, text=True).stdout.split()
        ]
        if sum(_cpu_seconds(w) >= 3.0 for w in workers) >= 2:
            break
        time.sleep(0.2)
    assert workers, "the sweep runs its cases in worker processes"
    assert not list(out.glob("*/history.csv")), "a case finished before the stop: make the cases longer"
    p.send_signal(signal.SIGTERM)  # the main process only: it must stop its workers itself
    t_sig = time.time()
    stdout, stderr = p.communicate(timeout=120)
    assert time.time() - t_sig < 4.0, "the sweep waited for its running cases instead of stopping them"
    assert p.returncode == 130, stderr
    assert "cases complete in" in stdout and "Traceback" not in stderr
    assert not (out / "sweep.csv").exists()
    time.sleep(1.0)
    alive = [w for w in workers if Path(f"/proc/{w}").exists() and "Z" not in _state(w)]
    assert not alive, f"worker processes left running: {alive}"


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return "Z"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_a_run_with_partial_results_marked_incomplete(tmp_path, sig):
    out = tmp_path / "out"
    cmd = RUN + ["run", str(SCENES / "single_bubble.yaml"), "-o", str(out), "--set", "mesh.element_size=0.8e-3"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in p.stdout:  # the per-increment lines (no progress bar without a terminal)
        if "increment   3/" in line:
            break
    p.send_signal(sig)
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr and "interrupted" in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["converged"] is False
    assert "interrupted" in summary["failure"]
    with open(out / "history.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) >= 4 and len(rows) == summary["increments_converged"] + 1


def test_existing_output_needs_force_and_foreign_case_folders_are_kept(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    scene = str(SCENES / "single_bubble.yaml")
    p = tisim_cli("run", scene, "-o", out)
    assert p.returncode == 2 and "use --force" in p.stderr and (out / "notes.txt").read_text() == "mine"
    assert not (out / "summary.json").exists()

    # a sweep case folder holding a complete run of another scene is not replaced silently
    case = tmp_path / "sw" / "000_initial_pressure_ratio=0"
    case.mkdir(parents=True)
    (case / "summary.json").write_text(json.dumps({"tisim_version": "0.0.1", "complete": True}))
    args = ["sweep", scene, "--param", "gas.initial_pressure_ratio=0", "-o", str(tmp_path / "sw")]
    p = tisim_cli(*args)
    assert p.returncode == 2 and "holds a complete run of another scene" in p.stderr
    assert json.loads((case / "summary.json").read_text())["tisim_version"] == "0.0.1"
