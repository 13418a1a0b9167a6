"""tisim.sensitivity on cheap analytic functions with known indices (no simulations, no Taichi kernels)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tisim.sensitivity import (
    Factor,
    markdown_table,
    morris_design,
    morris_indices,
    plot_indices,
    problem,
    sobol_design,
    sobol_indices,
)

UNIT4 = [Factor(f"x{i}") for i in range(1, 5)]
LINEAR = {"x1": 10.0, "x2": -3.0, "x3": 0.1, "x4": 0.0}  # y = sum c_i x_i on [0, 1]^4
ISHIGAMI = [Factor(f"x{i}", -math.pi, math.pi) for i in range(1, 4)]
# Ishigami a = 7, b = 0.1: analytic first- and total-order indices (Saltelli et al. 2008, Global Sensitivity Analysis)
ISHIGAMI_S1 = (0.3139, 0.4424, 0.0)
ISHIGAMI_ST = (0.5576, 0.4424, 0.2437)


def linear(p: dict) -> float:
    return sum(c * p[k] for k, c in LINEAR.items())


def ishigami(p: dict) -> float:
    return math.sin(p["x1"]) + 7.0 * math.sin(p["x2"]) ** 2 + 0.1 * p["x3"] ** 4 * math.sin(p["x1"])


def evaluate(points, f) -> np.ndarray:
    return np.array([f(p) for p in points])


def by_factor(rows: list[dict]) -> dict:
    return {r["factor"]: r for r in rows}


@pytest.fixture(scope="module")
def morris_linear():
    U, points = morris_design(UNIT4, trajectories=20, seed=3)
    return U, points, {"y": evaluate(points, linear)}


@pytest.fixture(scope="module")
def sobol_ishigami():
    U, points = sobol_design(ISHIGAMI, 1024, seed=1)
    return U, points, {"y": evaluate(points, ishigami)}


# ----------------------------------------------------------------------------- factors


def test_problem_is_the_unit_cube():
    assert problem(UNIT4) == {"num_vars": 4, "names": ["x1", "x2", "x3", "x4"], "bounds": [[0.0, 1.0]] * 4}
    with pytest.raises(ValueError, match="unique"):
        problem([Factor("a"), Factor("a")])


def test_linear_and_log_factor_mapping():
    f = Factor("a", 2.0, 6.0)
    assert [f.value(u) for u in (0.0, 0.25, 1.0)] == [2.0, 3.0, 6.0]
    g = Factor("k", 1e-3, 1e1, log=True)
    assert g.value(0.0) == pytest.approx(1e-3, rel=1e-12)
    assert g.value(1.0) == pytest.approx(1e1, rel=1e-12)
    assert g.value(0.5) == pytest.approx(math.sqrt(1e-3 * 1e1), rel=1e-12)  # linear would give ~5
    assert g.value(0.25) == pytest.approx(1e-2, rel=1e-12)
    with pytest.raises(ValueError):
        Factor("bad", 0.0, 1.0, log=True)
    with pytest.raises(ValueError):
        g.value(1.5)


def test_categorical_factor_maps_to_its_levels_evenly():
    f = Factor("base", levels=("seams", "free", "glued"))
    assert [f.value(u) for u in (0.0, 0.3, 1 / 3, 0.5, 0.66, 2 / 3, 1.0)] == [
        "seams",
        "seams",
        "free",
        "free",
        "free",
        "glued",
        "glued",
    ]
    counts = {lv: 0 for lv in f.levels}
    for u in np.linspace(0.0, 1.0, 3001)[:-1]:  # [0, 1): equal bins hold equal counts
        counts[f.value(u)] += 1
    assert list(counts.values()) == [1000, 1000, 1000]
    # on the 4-level Morris grid {0, 1/3, 2/3, 1} every level appears
    U, points = morris_design([f, Factor("x")], trajectories=10, seed=0)
    assert {p["base"] for p in points} == set(f.levels)


def test_design_points_follow_the_unit_cube(morris_linear):
    U, points, _ = morris_linear
    assert U.shape == (20 * 5, 4)
    assert set(np.round(U.ravel(), 12)) <= {0.0, round(1 / 3, 12), round(2 / 3, 12), 1.0}
    assert all(p["x2"] == u[1] for p, u in zip(points, U))
    with pytest.raises(ValueError, match="power of 2"):
        sobol_design(ISHIGAMI, 1000)


# ----------------------------------------------------------------------------- Morris


def test_morris_linear_ranking_and_exact_effects(morris_linear):
    """Elementary effects of a linear function are its coefficients exactly (unit ranges)."""
    U, _, out = morris_linear
    res = morris_indices(UNIT4, U, out)["y"]
    assert res["trajectories_used"] == 20
    assert [r["factor"] for r in res["rows"]] == ["x1", "x2", "x3", "x4"]
    rows = by_factor(res["rows"])
    for k, c in LINEAR.items():
        assert rows[k]["mu_star"] == pytest.approx(abs(c), rel=1e-9, abs=1e-12)
        assert rows[k]["mu"] == pytest.approx(c, rel=1e-9, abs=1e-12)  # signed: x2 lowers y
        assert rows[k]["sigma"] < 1e-9


def test_morris_effects_are_per_full_factor_range():
    """y = 10 x on x in [0, 2]: one unit coordinate spans 2, so mu* = 20 (the mapping is applied)."""
    fs = [Factor("x", 0.0, 2.0), Factor("z", 5.0, 6.0)]
    U, points = morris_design(fs, trajectories=8, seed=0)
    res = morris_indices(fs, U, {"y": evaluate(points, lambda p: 10.0 * p["x"] + p["z"])})["y"]
    rows = by_factor(res["rows"])
    assert rows["x"]["mu_star"] == pytest.approx(20.0, rel=1e-9)
    assert rows["z"]["mu_star"] == pytest.approx(1.0, rel=1e-9)


def test_morris_sigma_flags_only_the_interacting_factors():
    """y = 5 x1 + 4 x2 x3 + x4: x2 and x3 interact (effects vary along the trajectories), x1 and x4 do not."""
    U, points = morris_design(UNIT4, trajectories=20, seed=5)
    y = evaluate(points, lambda p: 5.0 * p["x1"] + 4.0 * p["x2"] * p["x3"] + p["x4"])
    rows = by_factor(morris_indices(UNIT4, U, {"y": y})["y"]["rows"])
    assert rows["x1"]["sigma"] < 1e-9 and rows["x4"]["sigma"] < 1e-9
    assert rows["x2"]["sigma"] > 0.5 and rows["x3"]["sigma"] > 0.5
    assert rows["x1"]["mu_star"] == pytest.approx(5.0, rel=1e-9)


def test_morris_nan_removes_only_the_two_effects_it_enters(morris_linear):
    """A NaN at the first or the last row of trajectory 1 (rows 5..9) removes the one step it
    ends (a point inside a trajectory: two); the other effects of that trajectory stay, and a
    cut shifted by one row would keep a NaN step (and spoil every index) or drop a good one."""
    U, _, out = morris_linear
    first, last, inner = out["y"].copy(), out["y"].copy(), out["y"].copy()
    first[5] = last[9] = inner[7] = np.nan
    res = morris_indices(UNIT4, U, {"first": first, "last": last, "inner": inner, "clean": out["y"]})
    assert res["clean"]["trajectories_used"] == 20 and sum(res["clean"]["effects_used"].values()) == 80
    for name, lost in (("first", 1), ("last", 1), ("inner", 2)):
        assert res[name]["trajectories_used"] == 19
        assert sum(res[name]["effects_used"].values()) == 80 - lost
        assert [r["factor"] for r in res[name]["rows"]] == ["x1", "x2", "x3", "x4"]
        rows = by_factor(res[name]["rows"])
        for k, c in LINEAR.items():
            assert rows[k]["mu_star"] == pytest.approx(abs(c), rel=1e-9, abs=1e-12)
        assert rows["x1"]["sigma"] < 1e-9  # a misaligned step would mix points of two trajectories


def test_morris_effects_of_complete_trajectories_are_salibs():
    """The elementary effects used where points failed give SALib's mu*, mu and sigma on complete data."""
    from SALib.analyze import morris

    from tisim.sensitivity import elementary_effects, problem

    U, points = morris_design(UNIT4, trajectories=12, seed=2)
    y = evaluate(points, lambda p: 5.0 * p["x1"] + 4.0 * p["x2"] * p["x3"] + p["x4"] ** 2)
    si = morris.analyze(problem(UNIT4), U, y, num_levels=4, seed=0)
    ee = elementary_effects(U, y, 5)
    for i in range(4):
        assert len(ee[i]) == 12
        assert np.abs(ee[i]).mean() == pytest.approx(si["mu_star"][i], rel=1e-12)
        assert ee[i].mean() == pytest.approx(si["mu"][i], rel=1e-12, abs=1e-12)
        assert ee[i].std(ddof=1) == pytest.approx(si["sigma"][i], rel=1e-12, abs=1e-12)


def test_morris_factor_with_under_two_effects_gives_nan():
    U, points = morris_design(UNIT4, trajectories=2, seed=0)
    y = evaluate(points, linear)
    y[0] = np.nan  # the first step of trajectory 0 goes: its factor keeps one effect
    res = morris_indices(UNIT4, U, {"y": y})["y"]
    assert res["trajectories_used"] == 1
    nan = [r["factor"] for r in res["rows"] if math.isnan(r["mu_star"])]
    assert len(nan) == 1 and res["effects_used"][nan[0]] == 1
    assert sorted(r["factor"] for r in res["rows"]) == ["x1", "x2", "x3", "x4"]


# ----------------------------------------------------------------------------- Sobol


def test_sobol_ishigami_indices_and_ranking(sobol_ishigami):
    U, _, out = sobol_ishigami
    assert U.shape == (1024 * 5, 3)
    res = sobol_indices(ISHIGAMI, U, out)["y"]
    assert res["samples_used"] == 1024
    assert [r["factor"] for r in res["rows"]] == ["x1", "x2", "x3"]
    rows = by_factor(res["rows"])
    for i, k in enumerate(("x1", "x2", "x3")):
        assert abs(rows[k]["S1"] - ISHIGAMI_S1[i]) < 0.05, (k, rows[k])
        assert abs(rows[k]["ST"] - ISHIGAMI_ST[i]) < 0.05, (k, rows[k])
        assert 0 < rows[k]["ST_conf"] < 0.1


def test_sobol_is_reproducible(sobol_ishigami):
    U, _, out = sobol_ishigami
    U2, _ = sobol_design(ISHIGAMI, 1024, seed=1)
    assert np.array_equal(U, U2)
    assert sobol_indices(ISHIGAMI, U, out) == sobol_indices(ISHIGAMI, U, out)  # seeded confidence intervals


def test_sobol_nan_drops_exactly_one_block(sobol_ishigami):
    from SALib.analyze import sobol

    U, _, out = sobol_ishigami
    y = out["y"].copy()
    y[5 * 100 + 4] = np.nan  # the last row of block 100 (rows 500..504): a cut shifted by one row would keep it
    res = sobol_indices(ISHIGAMI, U, {"y": y})["y"]
    assert res["samples_used"] == 1023
    assert [r["factor"] for r in res["rows"]] == ["x1", "x2", "x3"]
    cut = np.delete(out["y"], np.arange(500, 505))  # the same block removed by hand
    ref = sobol.analyze(problem(ISHIGAMI), cut, calc_second_order=False, seed=np.random.default_rng(0))
    rows = by_factor(res["rows"])
    for i, k in enumerate(("x1", "x2", "x3")):
        assert rows[k]["ST"] == pytest.approx(ref["ST"][i], rel=1e-12)
        assert rows[k]["S1"] == pytest.approx(ref["S1"][i], rel=1e-12)


def test_output_length_must_match_the_design(sobol_ishigami):
    U, _, out = sobol_ishigami
    with pytest.raises(ValueError, match="rows"):
        sobol_indices(ISHIGAMI, U, {"y": out["y"][:-5]})


# ----------------------------------------------------------------------------- reporting


def test_plot_writes_a_png(tmp_path, morris_linear, sobol_ishigami):
    U, _, out = morris_linear
    m = morris_indices(UNIT4, U, {"y": out["y"], "minus_y": -out["y"]})
    plot_indices(m, tmp_path / "morris.png", "morris", title="linear")
    U, _, out = sobol_ishigami
    plot_indices(sobol_indices(ISHIGAMI, U, out), tmp_path / "sobol.png", "sobol")
    for name in ("morris.png", "sobol.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["morris.png", "sobol.png"]  # no temporary left


def test_markdown_table_names_the_top_factors_in_order(morris_linear, sobol_ishigami):
    U, _, out = morris_linear
    table = markdown_table(morris_indices(UNIT4, U, out), "morris")
    lines = table.strip().splitlines()
    assert len(lines) == 3 and lines[0].startswith("| output |")
    row = lines[2]
    assert row.startswith("| y | 20 complete trajectories, 20-20 effects per factor |")
    assert row.index("`x1` 10 (mu*)") < row.index("`x2` 3 (mu*)") < row.index("`x3` 0.1 (mu*)")
    assert "`x4`" not in row  # top 3 only
    U, _, out = sobol_ishigami
    row = markdown_table(sobol_indices(ISHIGAMI, U, out), "sobol", top=2).strip().splitlines()[2]
    assert row.index("`x1`") < row.index("`x2`") and "`x3`" not in row and "(ST)" in row
