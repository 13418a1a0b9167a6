"""Quasi-static reproduction of the study at the `--quick` resolution (0.8 mm elements,
0.5 mm increments, half models), through `tisim reproduce` itself.

Each claim of the study gets one test. Where the model reproduces the claim the
test asserts it; where it does not, the test records what the model does instead
(with a comment saying so), so a change in behaviour is noticed either way.
Tolerances: the quick mesh changes F(3 mm) by +0.9 % against the 0.4 mm mesh
(measured: 105.1 against 104.2 N/m) and that mesh is within 0.3 % of its
refinement, so bounds on forces are 3 %; bounds on strain ratios and positions
are set around the measured quick-mesh values with a margin of about 0.1 for mesh
dependence (the full-resolution values are in docs/reproduction.md).
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from tisim.reproduce import SETUPS, reproduce, reproduce_all
from tisim.result import load_fields

from conftest import ROOT, tisim_cli

# under pytest-xdist on the worker of the session pool's tests (conftest.workers): one
# `tisim reproduce --quick` shared by the module's tests
pytestmark = pytest.mark.xdist_group("pool")


@pytest.fixture(scope="module")
def both(tmp_path_factory, workers):
    """`tisim reproduce --quick`: the literature-default and the study-calibrated scene sets."""
    out = tmp_path_factory.mktemp("reproduce_quick")
    return out, reproduce_all(out, quick=True, jobs=2, scene_dir=ROOT / "scenes", workers=workers)


@pytest.fixture(scope="module")
def quick(both):
    """The literature-default scene set (single_bubble.yaml, double_bubble.yaml)."""
    out, data = both
    return out / "literature", data["scene_sets"]["literature"]


def claim(data, cid):
    return next(c for c in data["claims"] if c["id"] == cid)


def curve(data, setup, p):
    return next(c for c in data["setups"][setup]["curves"] if abs(c["initial_pressure_ratio"] - p) < 1e-9)


def state(data, setup, p):
    return next(
        s for s in data["reference_states"] if s["setup"] == setup and abs(s["initial_pressure_ratio"] - p) < 1e-9
    )


def test_reproduce_writes_every_figure_the_report_and_all_numbers(quick):
    out, data = quick
    for name in (
        "fig3_shapes.png",
        "fig4_force_displacement.png",
        "stiffness_vs_pressure.png",
        "fig5_single_maps.png",
        "fig6_double_maps.png",
    ):
        assert (out / name).stat().st_size > 10_000, name
    report = (out / "report.md").read_text()
    for c in data["claims"]:
        assert c["claim"] in report
        assert c["verdict"] in {"agree", "agree (calibrated)", "partly", "disagree"}
        assert c["verdict"].startswith("agree") or c["explanation"], f"{c['id']}: a disagreement needs a reason"
    assert json.loads((out / "reproduction.json").read_text())["claims"] == data["claims"]
    assert all(c["converged"] for s in data["setups"].values() for c in s["curves"])
    assert [c["initial_pressure_ratio"] for c in data["setups"]["single"]["curves"]] == list(SETUPS[0].pressures)
    assert [c["initial_pressure_ratio"] for c in data["setups"]["double"]["curves"]] == list(SETUPS[1].pressures)


def test_both_scene_sets_in_one_claims_table_with_calibrated_rows_marked(both):
    """One column per scene set; the rows each set was fitted to are marked calibrated and left
    out of its prediction counts, which add up to the other rows."""
    out, data = both
    assert set(data["scene_sets"]) == {"literature", "calibrated"}
    report = (out / "report.md").read_text()
    assert "| claim | study | literature default | study-calibrated |" in report
    lit, cal = (data["scene_sets"][n]["claims"] for n in ("literature", "calibrated"))
    assert [c["id"] for c in lit] == [c["id"] for c in cal]
    marked = {
        n: {c["id"] for c in d["claims"] if "(calibrated)" in c["verdict"]} for n, d in data["scene_sets"].items()
    }
    assert marked == {
        "literature": {"force_single_0.3"},
        "calibrated": {"force_single_0.3", "min_pressure_single", "min_pressure_double"},
    }
    for n, k in data["prediction_counts"].items():
        rows = data["scene_sets"][n]["claims"]
        assert k["predictions"] == len(rows) - len(marked[n]) == k["agree"] + k["partly"] + k["disagree"]
        assert f"{k['agree']} agree, {k['partly']} partly agree, {k['disagree']} disagree" in report
    for n in data["scene_sets"]:
        assert (out / n / "report.md").is_file() and (out / n / "fig4_force_displacement.png").is_file()
    assert json.loads((out / "reproduction.json").read_text())["prediction_counts"] == data["prediction_counts"]


def test_fields_are_taken_at_exactly_the_reference_force(quick):
    """Linear interpolation between the bracketing increments: the force interpolated
    with the same weights is 104 N/m, and d lies strictly inside the bracket."""
    _, data = quick
    for st in data["reference_states"]:
        f = load_fields(st["case_dir"])
        d_ref = st["displacement_at_reference_force_mm"] * 1e-3
        k = int(np.searchsorted(f.displacement, d_ref))
        assert f.force[k - 1] < 104.0 <= f.force[k]
        assert f.displacement[k - 1] < d_ref <= f.displacement[k]
        assert np.interp(d_ref, f.displacement, f.force) == pytest.approx(104.0, rel=1e-9)


def test_calibrated_force_single_bubble_at_0_3(quick):
    # The one calibrated number (subcutaneous constants, tools/calibrate.py): not a prediction.
    _, data = quick
    assert curve(data, "single", 0.3)["force_at_3mm_N_per_m"] == pytest.approx(104.0, rel=0.03)
    assert claim(data, "force_single_0.3")["verdict"] == "agree (calibrated)"


def test_inflation_raises_the_bubble_volume(quick):
    # Reproduced (study Fig. 3): the inflated area grows strictly with dp0.
    _, data = quick
    for name in ("single", "double"):
        growth = [c["inflated_area_m2"][0] / c["initial_area_m2"][0] for c in data["setups"][name]["curves"]]
        assert growth[0] == pytest.approx(1.0, abs=1e-9)
        assert np.all(np.diff(growth) > 0), growth
    assert claim(data, "inflation_volume")["verdict"] == "agree"


@pytest.mark.parametrize("setup, study_min, excess", [("single", 0.3, 0.20), ("double", 0.05, 0.05)])
def test_minimum_stiffness_pressure_is_not_reproduced(quick, setup, study_min, excess):
    # NOT reproduced. The study finds the lowest stiffness at dp0/p_at = 0.3 (single) and
    # 0.05 (double). Our stiffness rises monotonically with dp0 over the study's range, so the
    # search ends at the lower bound; the bubble never collapses onto the plate within 3 mm,
    # which is what a low-pressure stiffening branch would need (docs/reproduction.md).
    _, data = quick
    o = data["setups"][setup]["optimize"]
    k = [c["secant_stiffness_N_per_m2"] for c in data["setups"][setup]["curves"]]
    assert np.all(np.diff(k) > 0), k
    assert o["best_value"] == 0.0 and o["at_bound"] and o["converged"] and o["unimodal"]
    k_study = next(e["stiffness_N_per_m2"] for e in o["evaluations"] if abs(e["value"] - study_min) < 1e-9)
    assert k_study / o["best_stiffness_N_per_m2"] - 1 > excess  # measured: +25 % (single), +9 % (double)
    assert claim(data, f"min_pressure_{setup}")["verdict"] == "disagree"


def test_double_contact_strains_the_tissue_less_than_single(quick):
    # Partly reproduced: the study reports about 0.5 at 104 N/m; ours points the same way but
    # is weaker (measured 0.76 at the study's pressures). Bounds: 0.6-0.9.
    _, data = quick
    ratio = (
        state(data, "double", 0.05)["volumetric_strain_max"]["abs"]
        / state(data, "single", 0.3)["volumetric_strain_max"]["abs"]
    )
    assert 0.6 < ratio < 0.9
    assert claim(data, "strain_double_over_single")["verdict"] == "partly"


def test_single_strain_at_zero_pressure_is_not_halved(quick):
    # NOT reproduced: the study reports that dp0 = 0 gives about 50 % of the strain at 0.3 p_at.
    # Ours is nearly the same (measured 0.96): the stiff wall changes the bubble shape little.
    _, data = quick
    r = (
        state(data, "single", 0.0)["volumetric_strain_max"]["abs"]
        / state(data, "single", 0.3)["volumetric_strain_max"]["abs"]
    )
    assert 0.85 < r < 1.05


def test_double_strain_is_the_same_at_zero_and_0_05(quick):
    # Reproduced: about identical (measured 0.99); agreement band 0.75-1.25.
    _, data = quick
    r = (
        state(data, "double", 0.0)["volumetric_strain_max"]["abs"]
        / state(data, "double", 0.05)["volumetric_strain_max"]["abs"]
    )
    assert 0.75 < r < 1.25
    assert claim(data, "strain_double_zero_over_0.05")["verdict"] == "agree"


def test_strain_maxima_locations(quick):
    # Reproduced: one peak at the bone-tissue interface (the global maximum, within 1 mm of
    # the bone in every state). NOT reproduced: the study puts the interior peak at the centre
    # of the subcutaneous tissue for the single bubble and near the skin junction for the
    # double; ours is the other way round (measured positions 0.13 single, 0.80 double, where
    # 0 is the skin / subcutaneous junction and 1 the bone).
    _, data = quick
    for st in data["reference_states"]:
        assert st["volumetric_strain_max"]["distance_to_bone_mm"] < 1.0
        assert st["volumetric_strain_max"]["layer"] == "subcutaneous"
        pos = st["volumetric_strain_interior_max"]["position_skin0_bone1"]
        if st["setup"] == "single":
            assert pos < 0.3
        else:
            assert pos > 0.6
    assert claim(data, "strain_peak_bone")["verdict"] == "agree"


def test_maximal_displacement_at_the_contact_interface(quick):
    # Reproduced in the bone's frame (the plate rising into a held finger): the largest vertical
    # displacement relative to the bone is on the skin surface.
    _, data = quick
    assert all(st["displacement"]["relative_max_on_skin_surface"] for st in data["reference_states"])


def test_rerun_reuses_complete_cases_and_gives_the_same_report(quick):
    out, data = quick
    summary = out / "curves" / "single_dp0=0.3" / "summary.json"
    before = os.stat(summary).st_mtime_ns
    again = reproduce(out, quick=True, jobs=2, scene_dir=ROOT / "scenes")
    assert os.stat(summary).st_mtime_ns == before
    assert again["claims"] == data["claims"]


def test_cli_sweep_matches_the_reproduction_curves_exactly(quick, tmp_path):
    """`tisim sweep` with the quick overrides reruns two of the study's cases; serial-mode
    runs are deterministic, so the forces must agree to every printed digit."""
    import csv

    _, data = quick
    from tisim.reproduce import RESOLUTIONS

    sets = [a for o in RESOLUTIONS["quick"].overrides for a in ("--set", o)]
    cmd = ["sweep", ROOT / "scenes" / "single_bubble.yaml", "-q", "--param", "gas.initial_pressure_ratio=0.0,0.3"]
    p = tisim_cli(*cmd, "-j", "2", "-o", tmp_path / "sw", *sets)
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader(open(tmp_path / "sw" / "sweep.csv")))
    assert [r["gas.initial_pressure_ratio"] for r in rows] == ["0.0", "0.3"]
    for r in rows:
        ours = curve(data, "single", float(r["gas.initial_pressure_ratio"]))["force_at_3mm_N_per_m"]
        assert float(r["force_at_max_displacement_N_per_m"]) == pytest.approx(ours, rel=1e-9)
    assert (tmp_path / "sw" / "force_displacement.png").is_file() and (tmp_path / "sw" / "stiffness.png").is_file()


def test_reference_states_rerun_a_search_minimum_and_a_short_curve_at_the_curves_increments(monkeypatch, tmp_path):
    """Plumbing of step 3 without simulations: the curve at dp0 = 0 stops below the reference
    force (rerun further), the best value comes from a search run with 3 increments (rerun
    to 3 mm at the curves' 0.2 mm increments), the study's minimum needs nothing."""
    import tisim.reproduce as rp
    from tisim.optimize import Evaluation, OptimizeResult
    from tisim.sweep import Case, CaseResult

    def result(name, d_max, n, f_end):
        d = np.linspace(0.0, d_max, n + 1)
        hist = {"displacement_m": d, "force_N_per_m": f_end * d / d_max}
        return CaseResult(Case(name, "s.yaml", ()), tmp_path / name, {"converged": True}, hist)

    reruns = []

    def fake_run_cases(cases, outdir, jobs=None, progress=None, force=False, workers=None):
        reruns.extend(cases)
        out = []
        for c in cases:
            over = dict(a.split("=", 1) for a in c.overrides)
            out.append(result(c.name, float(over["loading.max_displacement"]), int(over["loading.increments"]), 150.0))
        return out

    class FakeFields:
        def at_force(self, force):
            return 1e-3, np.zeros((3, 2)), np.ones(2)

    monkeypatch.setattr(rp, "run_cases", fake_run_cases)
    monkeypatch.setattr(rp, "load_fields", lambda outdir: FakeFields())
    s = rp.SETUPS[0]  # single: study minimum 0.3
    family = [result(f"single_dp0={p:g}", 3e-3, 15, 84.0 if p == 0.0 else 110.0) for p in s.pressures]
    opt = OptimizeResult("gas.initial_pressure_ratio", 0.0, 0.7, 0.01, "secant", None)
    opt.evaluations = [Evaluation(p, 3e4 + p, c, 0) for p, c in zip(s.pressures, family)]
    opt.evaluations.append(Evaluation(0.05, 2e4, result("search", 3e-3, 3, 106.0), 2))
    opt.evaluations.sort(key=lambda e: e.x)
    res = rp.RESOLUTIONS["full"]
    runs = rp._Runs(res, ROOT / "scenes", tmp_path, 2, None, print, None, False)
    states = rp._reference_states(s, opt, family, runs)

    # reach 3 mm * 104 / 84 * 1.15 = 4.27 mm -> 22 increments of 0.2 mm
    assert [c.name for c in reruns] == ["single_dp0=0_to_4.4mm", "single_dp0=0.05_to_3mm"]
    assert [dict(a.split("=", 1) for a in c.overrides)["loading.increments"] for c in reruns] == ["22", "15"]
    assert all(c.overrides[: len(res.overrides)] == res.overrides for c in reruns)
    got = {(st.pressure, st.role): (st.rerun, st.source.case.name) for st in states}
    assert got == {
        (0.0, "zero"): (True, "single_dp0=0_to_4.4mm"),
        (0.3, "study minimum"): (False, "single_dp0=0.3"),
        (0.05, "our minimum"): (True, "single_dp0=0.05_to_3mm"),
    }
