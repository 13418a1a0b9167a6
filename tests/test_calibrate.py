"""tisim calibrate: spec checks, recovery of known parameters, resume after a kill, outputs."""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import tisim
from tisim.calibrate import best_scene_texts, calibrate, evaluate_point, pareto_front
from tisim.scene import SceneError, load_scene
from tisim.studyspec import evaluate_expression, load_spec

from conftest import PROBE_SCENE, tisim_cli

# under pytest-xdist on the worker of the session pool's tests (conftest.workers): the module's
# reference runs (`truth`) computed once, and one pool whose processes have loaded the kernels
pytestmark = pytest.mark.xdist_group("pool")

TRUE = {"height": 3.5e-3, "wall": 0.3e-3}


SPEC = """
name: recovery
seed: SEED
trials: TRIALS
startup_trials: 8
scenes: {probe: probe.yaml}
parameters:
  height:
    range: [2.5e-3, 5.0e-3]
    source: test range
    set: {probe: [bubbles.0.height]}
  wall:
    range: [0.2e-3, 0.5e-3]
    scale: log
    source: test range (wall thickness)
    set:
      probe: {bubbles.0.membrane.thickness: "wall"}
EXTRA
quantities:
  F0: {kind: force, scene: probe, pressure: 0.0}
  F3: {kind: force, scene: probe, pressure: 0.3}
  F3_half: {kind: force, scene: probe, pressure: 0.3, displacement: 0.75e-3}
  ratio: {kind: ratio, of: [F3, F0]}
  area3: {kind: summary, scene: probe, pressure: 0.3, key: cells.0.inflated_area_m2}
TARGETS
"""


def spec_text(targets: str = "", trials: int = 24, extra_param: str = "", seed: int = 3) -> str:
    text = SPEC.replace("SEED", str(seed)).replace("TRIALS", str(trials))
    return text.replace("EXTRA\n", extra_param).replace("TARGETS\n", targets)


def write_spec(tmp_path, text: str):
    (tmp_path / "probe.yaml").write_text(PROBE_SCENE)
    p = tmp_path / "spec.yaml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def truth(tmp_path_factory, workers):
    """The quantities at the true parameters: the targets of the recovery test."""
    d = tmp_path_factory.mktemp("truth")
    spec = load_spec(write_spec(d, spec_text()))
    pr = evaluate_point(spec, TRUE, d / "runs", workers)
    assert pr.ok, pr.failures
    return pr.quantities


def targets_for(q: dict) -> str:
    return (
        "targets:\n"
        f"  - {{quantity: F0, value: {q['F0']!r}, tolerance: {0.01 * q['F0']!r}}}\n"
        f"  - {{quantity: area3, value: {q['area3']!r}, tolerance: {0.002 * q['area3']!r}}}\n"
        "pareto: [F0, area3]\n"
    )


def test_point_quantities_match_direct_runs(truth, tmp_path):
    """force at d_max, at an inner displacement (interpolated in the history) and a ratio."""
    base = tmp_path / "probe.yaml"
    base.write_text(PROBE_SCENE)
    r = tisim.simulate(tisim.load_scene(base, ["gas.initial_pressure_ratio=0.3"]))
    assert math.isclose(truth["F3"], r.history["force_N_per_m"][-1], rel_tol=1e-12)
    assert math.isclose(truth["F3_half"], np.interp(0.75e-3, r.history["displacement_m"], r.history["force_N_per_m"]))
    assert math.isclose(truth["ratio"], truth["F3"] / truth["F0"])
    assert truth["F3"] > truth["F0"] > 0  # the gas stiffens the cell
    assert math.isclose(truth["area3"], r.summary["cells"][0]["inflated_area_m2"], rel_tol=1e-12)


def test_calibration_recovers_two_known_parameters(truth, tmp_path, workers):
    """Targets made by runs at height 3.5 mm and wall thickness 0.3 mm: the search finds them back
    to 4 % of each value (5.6 % of the height range, 13 % of the log thickness range)."""
    spec = write_spec(tmp_path, spec_text(targets_for(truth), trials=60))
    res = calibrate(spec, tmp_path / "out", workers=workers)
    b = res.best
    print(f"recovered (trial {b['number']} of 60): {b['values']} against {TRUE}")  # shown with pytest -s
    assert b is not None and b["objective"] < 2.0, b
    assert abs(b["values"]["height"] / TRUE["height"] - 1) < 0.04, b["values"]
    assert abs(b["values"]["wall"] / TRUE["wall"] - 1) < 0.04, b["values"]
    data = json.loads((tmp_path / "out" / "calibrate.json").read_text())
    assert len(data["trials"]) == 60 and data["best"]["number"] == b["number"]
    rows = (tmp_path / "out" / "calibrate.csv").read_text().splitlines()
    assert len(rows) == 61 and rows[0].startswith("study,trial,state,height,wall,F0,F3,F3_half,area3,ratio,objective")
    for f in ("calibrate.png", "pareto.png", "best/probe.yaml"):
        assert (tmp_path / "out" / f).is_file(), f
    # the trials' runs: their data, no figure each
    runs = list((tmp_path / "out" / "trials").glob("*/runs/*"))
    assert runs and all((r / "history.csv").is_file() and not list(r.glob("*.png")) for r in runs)
    # the best point as a scene file: loads, carries the values, marks them calibrated
    text = (tmp_path / "out" / "best" / "probe.yaml").read_text()
    s = load_scene(tmp_path / "out" / "best" / "probe.yaml")
    assert s.bubbles[0].height == pytest.approx(b["values"]["height"], rel=1e-12)
    assert s.bubbles[0].membrane.thickness == pytest.approx(b["values"]["wall"], rel=1e-12)
    assert text.count("   # CALIBRATED: calibrated against") == 2


def _running_trials(db: Path) -> list[int]:
    """The numbers of the RUNNING trials of the study "recovery" in the calibration's Optuna
    storage `db`, read with SQLite, read-only, from Optuna's tables: quick enough to poll every
    10 ms, and it cannot create the tables (Optuna's own `load_study` would, from this process
    while the calibration creates them: seen failing the calibration, "table trial_heartbeats
    already exists")."""
    try:
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1.0)) as con:
            rows = con.execute(
                "SELECT t.number FROM trials t JOIN studies s ON t.study_id = s.study_id"
                " WHERE s.study_name = 'recovery' AND t.state = 'RUNNING'"
            ).fetchall()
    except sqlite3.OperationalError:  # no file or no tables yet
        return []
    return sorted(r[0] for r in rows)


def _kill_in_a_trial(cmd: list[str], db: Path, folder, timeout: float) -> int:
    """Start `cmd` and SIGKILL it while a trial (number >= 1, so one has finished) is RUNNING and
    one of its two runs is done (its case folder is there); returns the number of the trial left
    RUNNING, read back from the storage after the kill. The trial seen may end in the moment
    before the kill, with no next one begun: then the (resuming) command starts again and is
    killed again, at most three times."""
    for _ in range(3):
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
        )
        t0 = time.time()
        try:
            while time.time() - t0 < timeout:
                assert proc.poll() is None, "the calibration ended before a kill found a trial running"
                if any(n >= 1 and any((folder / f"{n:04d}").glob("runs/*")) for n in _running_trials(db)):
                    break
                time.sleep(0.01)
            else:
                raise AssertionError("no trial >= 1 started in time")
        finally:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        running = _running_trials(db)
        if running:
            assert len(running) == 1 and running[0] >= 1, running
            return running[0]
    raise AssertionError("three kills found no trial running")


def test_killed_calibration_resumes_and_ends_where_a_straight_one_does(truth, tmp_path, workers):
    """SIGKILL while a trial runs (it stays RUNNING in the storage), rerun: the finished
    trials are reused (no new runs for them), the interrupted trial is evaluated again under
    its own number, and every trial equals that of an uninterrupted calibration. A point
    outside the valid geometry is a failed trial, recorded and not fatal."""
    bad = (
        "  stretch:\n"
        "    range: [1.0, 8.0]\n"
        "    source: test range (a wall thicker than half the dome height is refused, a failed trial)\n"
        "    set: {probe: {bubbles.0.membrane.thickness: 'wall * stretch'}}\n"
    )
    # 24 increments: a trial's two runs take ~0.5 s each here, so the 10 ms poll finds one running
    text = spec_text(targets_for(truth), trials=6, extra_param=bad).replace(
        "startup_trials: 8", "startup_trials: 8\noverrides: [loading.increments=24]"
    )
    spec = write_spec(tmp_path, text)
    cmd = [sys.executable, "-m", "tisim", "calibrate", str(spec), "-j", "1", "-o"]
    killed = tmp_path / "killed"
    number = _kill_in_a_trial(cmd + [str(killed)], killed / "calibrate.db", killed / "trials", 240)
    done = [p for p in (killed / "trials").rglob("summary.json") if int(p.parts[len(killed.parts) + 1]) < number]
    before = {p: p.stat().st_mtime_ns for p in done}
    resumed = tisim_cli(*cmd[3:], killed)  # the same command, in this process
    assert resumed.returncode == 0, resumed.stderr
    assert f"resume: trial {number} was interrupted" in resumed.stdout
    calibrate(spec, tmp_path / "straight", workers=workers)  # the same calibration, uninterrupted
    a = json.loads((killed / "calibrate.json").read_text())
    b = json.loads((tmp_path / "straight" / "calibrate.json").read_text())
    # the same trials and points; quantities to round-off (a run repeated in a worker that ran
    # other cases before may differ in the last digits: 1e-9 relative seen)
    key = lambda t: (t["number"], t["state"], t["values"])  # noqa: E731
    assert [key(t) for t in a["trials"]] == [key(t) for t in b["trials"]] and len(a["trials"]) == 6
    for ta, tb in zip(a["trials"], b["trials"]):
        for q, v in ta["quantities"].items():
            assert (v is None and tb["quantities"][q] is None) or v == pytest.approx(tb["quantities"][q], rel=1e-6)
    assert key(a["best"]) == key(b["best"])
    assert any(t["state"] == "FAIL" and t["failures"][0].startswith("scene:") for t in a["trials"])
    assert before and all(p.stat().st_mtime_ns == m for p, m in before.items())  # reused, not rerun


@pytest.mark.parametrize(
    "edit, key",
    [
        (("source: test range\n", "\n"), "parameters.height.source"),
        (("bubbles.0.height]", "bubbles.0.heigth]"), "bubbles.0.heigth"),
        (("scale: log", "scale: logarithmic"), "parameters.wall.scale"),
        (('"wall"}', '"walls"}'), "parameters.wall.set.probe.bubbles.0.membrane.thickness"),
        (("kind: ratio, of: [F3, F0]", "kind: ratio, of: [F3, F9]"), "quantities.ratio.of"),
        (("F0: {kind: force", "F0: {kind: forse"), "quantities.F0.kind"),
        (("range: [2.5e-3, 5.0e-3]", "range: [5.0e-3, 2.5e-3]"), "parameters.height.range"),
        (("seed: 3", "seed: 3\ntrails: 4"), "trails"),
    ],
)
def test_bad_spec_is_exit_2_with_one_line_naming_the_key(tmp_path, edit, key):
    text = spec_text("targets:\n  - {quantity: F0, value: 1.0, tolerance: 0.1}\n")
    assert edit[0] in text
    spec = write_spec(tmp_path, text.replace(edit[0], edit[1], 1))
    p = tisim_cli("calibrate", spec, "-o", tmp_path / "o")
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and str(spec) in lines[0], lines
    assert not (tmp_path / "o").exists()  # nothing written


def test_expressions_and_pareto_front(tmp_path):
    assert evaluate_expression("width / 2 + gap / 2", {"width": 4.0, "gap": 1.0}) == 2.5
    assert evaluate_expression("max(a, 2) ** 2 - -1", {"a": 1.0}) == 5.0
    spec = write_spec(tmp_path, spec_text().replace('"wall"}', '"__import__(1)"}'))
    with pytest.raises(SceneError, match="only numbers"):
        load_spec(spec)
    pts = np.array([[0.0, 3.0], [1.0, 1.0], [2.0, 2.0], [3.0, 0.0], [1.0, 1.0]])
    assert sorted(pareto_front(pts).tolist()) == [0, 1, 3, 4]


def test_best_scene_text_applies_no_run_overrides(tmp_path):
    """The best-point scene runs at the scene's own resolution: the spec's overrides are not in it."""
    spec = load_spec(
        write_spec(tmp_path, spec_text().replace("seed: 3", "seed: 3\noverrides: [mesh.element_size=1.6e-3]"))
    )
    best = {"values": TRUE, "study": "recovery", "number": 0, "objective": 0.0}
    text = best_scene_texts(spec, best)["probe"]
    assert (
        load_scene(tmp_path / "probe.yaml").mesh.element_size
        == tisim.load_scene(_write(tmp_path / "b.yaml", text)).mesh.element_size
    )


def _write(p, text):
    p.write_text(text)
    return p


def test_only_targets_keeps_the_quantities_scenes_and_keys_they_need(tmp_path):
    """--targets F3: the ratio and F0 go, the targets and the Pareto pair that need them too;
    an unknown target is a bad spec naming it; the restriction is part of the digest."""
    text = spec_text(targets_for({"F0": 1.0, "F3": 2.0, "area3": 3.0}))
    text = text.replace("  - {quantity: F0,", "  - {quantity: F3, value: 2.0, tolerance: 0.1}\n  - {quantity: F0,")
    spec = write_spec(tmp_path, text)
    full = load_spec(spec)
    part = load_spec(spec, ["F3"])
    assert list(part.quantities) == ["F3"] and [t.quantity for t in part.targets] == ["F3"]
    assert part.pareto == () and part.name == "recovery[F3]" and part.digest() != full.digest()
    assert [p.name for p in part.parameters] == ["height", "wall"]
    with pytest.raises(SceneError, match="--targets: 'ratio'"):
        load_spec(spec, ["ratio"])


def test_a_categorical_key_run_per_value_gets_one_study_each(truth, tmp_path, workers):
    """mode: per_value: one Optuna study per value, each with the spec's trial count; the best
    point is the best over all studies and its folder carries the value."""
    per_value = (
        "  base:\n"
        "    choices: [seams, bonded]\n"
        "    mode: per_value\n"
        "    source: test (seams and bonded inflate alike)\n"
        "    set: {probe: [bubbles.0.base]}\n"
    )
    spec = write_spec(tmp_path, spec_text(targets_for(truth), trials=3, extra_param=per_value))
    res = calibrate(spec, tmp_path / "out", confirm=False, workers=workers)
    studies = sorted({r["study"] for r in res.trials})
    assert studies == ["recovery[base=bonded]", "recovery[base=seams]"]
    assert all(sum(r["study"] == s for r in res.trials) == 3 for s in studies)
    assert all(r["values"]["base"] == r["study"].split("=")[1][:-1] for r in res.trials)
    assert res.best["objective"] == min(r["objective"] for r in res.trials)
    assert (tmp_path / "out" / "trials" / "base-seams" / "0000").is_dir()
