"""tools/sensitivity.py: a Morris study of a spec over real runs ranks the factors, writes its outputs and resumes."""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
from pathlib import Path

from conftest import PROBE_SCENE, ROOT

TOOL = ROOT / "tools" / "sensitivity.py"


SPEC = """
name: probe_sensitivity
seed: 3
scenes: {probe: probe.yaml}
parameters:
  height:
    range: [2.5e-3, 5.0e-3]
    source: test range (dome height)
    set: {probe: [bubbles.0.height]}
  wall:
    range: [0.2e-3, 0.5e-3]
    scale: log
    source: test range (wall thickness)
    set: {probe: [bubbles.0.membrane.thickness]}
  dummy:
    range: [8.0e-3, 8.1e-3]
    source: test range (probe radius within 1.25 %, hardly matters)
    set: {probe: [probe.radius]}
quantities:
  F0: {kind: force, scene: probe, pressure: 0.0}
  F3: {kind: force, scene: probe, pressure: 0.3}
"""


def _tool():
    """tools/sensitivity.py as a module (it is a script, not part of the package)."""
    import importlib.util

    mod_spec = importlib.util.spec_from_file_location("sensitivity_tool", TOOL)
    tool = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(tool)
    return tool


def _run(spec: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    """The tool's main in this process (its worker pool as on the command line), from the checkout."""
    argv = [str(spec), "--method", "morris", "--trajectories", "2", "-j", "2", "-o", str(out), *extra]
    stdout, stderr = io.StringIO(), io.StringIO()
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            rc = _tool().main(argv)
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(argv, rc, stdout.getvalue(), stderr.getvalue())


def test_morris_ranks_factors_writes_outputs_and_reuses_points(tmp_path):
    """2 trajectories of 4 points (8 points, 16 runs): dome height and wall thickness rank above the
    dummy (a 1.25 % probe radius range), the JSON / PNG / markdown outputs are written, and a rerun
    into the same folder reuses every point (no run repeated, the same indices)."""
    (tmp_path / "probe.yaml").write_text(PROBE_SCENE)
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    first = _run(spec, out)
    assert first.returncode == 0, first.stderr[-3000:]

    data = json.loads((out / "sensitivity_morris.json").read_text())
    assert data["method"] == "morris" and data["design"]["trajectories"] == 2 and len(data["points"]) == 8
    assert data["points_failed"] == 0 and data["points_reused"] == 0
    assert [f["name"] for f in data["factors"]] == ["height", "wall", "dummy"] and data["factors"][1]["log"]
    for q in ("F0", "F3"):
        entry = data["indices"][q]
        assert entry["trajectories_used"] == 2
        rows = entry["rows"]
        assert {r["factor"] for r in rows[:2]} == {"height", "wall"}, rows
        assert rows[-1]["factor"] == "dummy" and rows[-1]["mu_star"] < 0.1 * rows[1]["mu_star"], rows
    point = json.loads((out / "points" / "0000" / "point.json").read_text())
    assert set(point["values"]) == {"height", "wall", "dummy"} and set(point["quantities"]) == {"F0", "F3"}
    assert point["failures"] == [] and point["wall_s"] > 0
    assert (out / "sensitivity_morris.png").stat().st_size > 0
    table = (out / "sensitivity_morris.md").read_text()
    assert (
        table.startswith("| output |")
        and "| F0 | 2 complete trajectories, 2-2 effects per factor |" in table
        and table in first.stdout
    )
    assert first.stdout.count(" s\n") >= 8  # one line per point, with its wall time

    runs = sorted(out.rglob("summary.json"))
    assert len(runs) == 16
    stamps = {p: p.stat().st_mtime_ns for p in runs + sorted(out.rglob("point.json"))}
    again = _run(spec, out)
    assert again.returncode == 0, again.stderr[-3000:]
    assert again.stdout.count("; reused") == 8 and "(8 reused, 0 failed)" in again.stdout
    assert all(p.stat().st_mtime_ns == m for p, m in stamps.items())
    assert json.loads((out / "sensitivity_morris.json").read_text())["indices"] == data["indices"]

    bad = _run(spec, tmp_path / "bad", "--factors", "height,walls")
    assert bad.returncode == 2 and "--factors" in bad.stderr and not (tmp_path / "bad").exists()


def test_invalid_design_groups_are_replaced_by_the_next_valid_ones():
    """A trajectory with a point outside the valid region is skipped for the next one of the seeded stream;
    where every point is valid the design is SALib's own (no runs: a plain predicate)."""
    import numpy as np

    from tisim.sensitivity import Factor, morris_design

    tool = _tool()
    factors = [Factor("a"), Factor("b"), Factor("c")]
    make = lambda c: morris_design(factors, c, 4, 5)  # noqa: E731
    plain, _ = make(4)
    U, points, drawn, skipped = tool.valid_design(make, 4, 4, lambda p: True)
    assert np.array_equal(U, plain) and (drawn, skipped) == (4, 0)
    ok = lambda p: p["a"] + p["b"] < 1.5  # noqa: E731
    U, points, drawn, skipped = tool.valid_design(make, 4, 4, ok)
    stream, all_points = make(drawn)
    good = np.array([ok(p) for p in all_points]).reshape(-1, 4).all(axis=1)
    first = np.flatnonzero(good)[:4]
    assert skipped > 0 and skipped == (~good[: first[-1] + 1]).sum() and all(ok(p) for p in points)
    assert np.array_equal(U, stream.reshape(-1, 4, 3)[first].reshape(-1, 3))
