"""Sweep, optimisation and curve measures without simulations: the grid, the bracketing
search on stiffness functions with known minima, and the curve interpolants."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tisim import optimize as opt
from tisim.curves import displacement_at_force, secant_stiffness, tangent_stiffness_at_force
from tisim.scene import SceneError
from tisim.sweep import Case, CaseResult, grid_cases, parse_param

from conftest import SCENES


def test_parse_param_and_grid_order():
    assert parse_param("gas.initial_pressure_ratio=0, 0.3,0.7") == ("gas.initial_pressure_ratio", ["0", "0.3", "0.7"])
    with pytest.raises(SceneError, match="expected dotted.key=v1,v2"):
        parse_param("gas.initial_pressure_ratio")
    with pytest.raises(SceneError, match="non-empty"):
        parse_param("a=1,,2")
    cases = grid_cases("s.yaml", [("a", ["1", "2"]), ("b", ["x", "y", "z"])])
    assert [c.params for c in cases][:4] == [
        (("a", "1"), ("b", "x")),
        (("a", "1"), ("b", "y")),
        (("a", "1"), ("b", "z")),
        (("a", "2"), ("b", "x")),
    ]
    assert len({c.name for c in cases}) == 6 and cases[0].name == "000_a=1_b=x"


def test_curve_measures_are_exact_on_a_quadratic_curve():
    d = np.linspace(0.0, 3e-3, 16)
    F = 2e4 * d + 5e6 * d**2  # N/m
    assert secant_stiffness(d, F) == pytest.approx(2e4 + 5e6 * 3e-3)
    x = (-2e4 + np.sqrt(4e8 + 4 * 5e6 * 50.0)) / (2 * 5e6)  # F(x) = 50 N/m
    assert tangent_stiffness_at_force(d, F, 50.0) == pytest.approx(2e4 + 1e7 * x, rel=1e-9)
    assert displacement_at_force(d, F, 50.0) == pytest.approx(x, rel=2e-3)  # chord error of the linear interpolant
    assert np.isnan(displacement_at_force(d, F, 1e3))


def search(tmp_path, lo=0.0, hi=0.8, **kw):
    """The bracketing search over the single bubble's initial pressure."""
    return opt.minimize_stiffness(
        str(SCENES / "single_bubble.yaml"), "gas.initial_pressure_ratio", lo, hi, tmp_path, **kw
    )


class FakeRuns:
    """Stands in for run_cases: each 'run' has the secant stiffness k(x) (F = k d)."""

    def __init__(self, k):
        self.k, self.calls, self.overrides = k, [], []

    def __call__(self, cases, outdir, jobs=None, progress=None, force=False, workers=None, scheduler=None):
        self.calls.append([float(c.params[0][1]) for c in cases])
        self.overrides += [c.overrides for c in cases]
        out = []
        for c in cases:
            x = float(c.params[0][1])
            d = np.linspace(0.0, 3e-3, 4)
            out.append(
                CaseResult(
                    c, Path(outdir) / c.name, {"converged": True}, {"displacement_m": d, "force_N_per_m": self.k(x) * d}
                )
            )
        return out


@pytest.mark.parametrize("x_min", [0.237, 0.0, 0.8, 0.05])
def test_bracketing_search_finds_a_known_minimum_within_its_tolerance(monkeypatch, tmp_path, x_min):
    runs = FakeRuns(lambda x: 3e4 * (1.0 + (x - x_min) ** 2))
    monkeypatch.setattr(opt, "run_cases", runs)
    r = search(tmp_path, tol=0.01)
    assert r.converged and r.unimodal
    assert abs(r.best.x - x_min) <= 0.01
    a, c = r.bracket
    assert a <= x_min <= c
    assert r.at_bound == (x_min in (0.0, 0.8))
    assert all(len(call) <= 5 for call in runs.calls) and len(runs.calls) <= 1 + opt.MAX_ROUNDS
    assert (tmp_path / "optimize.json").is_file() and (tmp_path / "optimize.png").is_file()


def test_search_reports_a_curve_with_two_minima(monkeypatch, tmp_path):
    monkeypatch.setattr(opt, "run_cases", FakeRuns(lambda x: 3e4 * (1.0 + np.cos(12 * x) * 0.1 + x)))
    r = search(tmp_path, tol=0.01, points=9)
    assert not r.unimodal
    assert "not unimodal" in r.describe()


def test_search_rejects_a_bad_range_and_a_tangent_without_force(tmp_path):
    with pytest.raises(SceneError, match="lo < hi"):
        opt.minimize_stiffness("s.yaml", "k", 0.8, 0.0, tmp_path)
    with pytest.raises(SceneError, match="at-force"):
        opt.minimize_stiffness("s.yaml", "k", 0.0, 0.8, tmp_path, kind="tangent")


def test_search_runs_take_the_given_increments_and_the_known_runs_stay(monkeypatch, tmp_path):
    runs = FakeRuns(lambda x: 3e4 * (1.0 + (x - 0.2) ** 2))
    monkeypatch.setattr(opt, "run_cases", runs)
    seeds = [0.0, 0.35, 0.7]
    seeded = FakeRuns(runs.k)([Case(f"k{x}", "s.yaml", (("k", repr(x)),)) for x in seeds], tmp_path / "known")
    kw = dict(tol=0.01, overrides=("symmetry=half",), known=list(zip(seeds, seeded)), increments=3)
    r = search(tmp_path, hi=0.7, **kw)
    assert r.converged and abs(r.best.x - 0.2) <= 0.01
    assert runs.overrides and all(o == ("symmetry=half", "loading.increments=3") for o in runs.overrides)
    assert sorted(e.x for e in r.evaluations if e.round == 0) == seeds  # the seeds are used, not rerun
    assert not set(seeds) & {x for call in runs.calls for x in call}


def test_search_increments_are_refused_where_the_end_state_depends_on_the_path(tmp_path):
    with pytest.raises(SceneError, match="contact.friction is 0.3: expected 0"):
        search(tmp_path, overrides=("contact.friction=0.3",), increments=3)
    with pytest.raises(SceneError, match="only with --stiffness secant"):
        search(tmp_path, kind="tangent", at_force=50.0, increments=3)
    with pytest.raises(SceneError, match="expected a whole number >= 1"):
        search(tmp_path, increments=0)


def test_search_where_no_run_converges_says_so(monkeypatch, tmp_path):
    class Failing(FakeRuns):
        def __call__(self, cases, outdir, jobs=None, progress=None, force=False, workers=None, scheduler=None):
            out = super().__call__(cases, outdir, jobs, progress)
            for r in out:
                r.summary["converged"] = False
            return out

    monkeypatch.setattr(opt, "run_cases", Failing(lambda x: 1.0))
    r = search(tmp_path)
    assert not r.found and not r.converged and r.best is None and len(r.failed) == 5
    assert "no run converged" in r.describe()
    assert json.loads((tmp_path / "optimize.json").read_text())["best_value"] is None


def test_search_narrows_past_a_failed_run(monkeypatch, tmp_path):
    """A run that fails next to the minimum must not stall the search: it bisects between the
    failed value and the best one and still converges to the tolerance."""

    class FailingNear(FakeRuns):
        def __call__(self, cases, outdir, jobs=None, progress=None, force=False, workers=None, scheduler=None):
            out = super().__call__(cases, outdir, jobs, progress)
            for r in out:
                r.summary["converged"] = not (0.04 < float(r.case.params[0][1]) < 0.05)
            return out

    runs = FailingNear(lambda x: 3e4 * (1.0 + (x - 0.0875) ** 2 * 50))
    monkeypatch.setattr(opt, "run_cases", runs)
    r = search(tmp_path, hi=0.7, tol=0.01, initial=[0.0, 0.0875, 0.175, 0.35, 0.7])
    assert r.failed and r.converged, r.describe()
    assert abs(r.best.x - 0.0875) <= 0.01
