"""Numerical guard rails, each provoked once through `tisim run` (in process): exit 3, a one-line
diagnostic naming what failed, where and a hint, the history up to the last converged
increment kept and the summary saying `converged: false` with the reason."""

import csv
import json

import numpy as np
import pytest

from conftest import SCENES, tisim_cli

COARSE = ["mesh.element_size=0.8e-3", "loading.increments=5"]

RAILS = {  # name: (scene, overrides, phrase in the diagnostic, converged increments at least)
    # masses 10x too light: the values overflow within a few steps. (The bare finger: with a bubble,
    # too-light masses break the inflation first, before any increment has converged.)
    "non-finite": ("bare_finger", ["solver.mass_safety=0.1"], "non-finite displacement or force at node", 1),
    # masses just too light (the bound's limit is 1): the motion grows over a few checks. A thicker outer
    # skin, because in the 0.1 mm skin the growing mode inverts an element before the energy check sees it.
    # Without coarse modes: with them the unstable motion spreads over the section, its strain energy grows
    # as fast as its kinetic energy, and the run stops on the non-finite rail instead (measured at
    # mass_safety 0.75 and 0.8, step 66 and 170; that rail is the case above).
    "instability": (
        "bare_finger",
        [
            "solver.mass_safety=0.7",
            "solver.check_interval=5",
            "fingertip.layers.outer_skin.thickness=0.4e-3",
            "solver.coarse_spacing=0",
        ],
        "explicit instability during increment 1/5",
        1,
    ),
    "inverted element": (
        "bare_finger",
        ["mesh.element_size=1.0e-3", "loading.increments=3", "loading.max_displacement=7e-3"],
        "inverted element",
        2,
    ),
    "penetration": ("bare_finger", ["contact.penalty_scale=0.01"], "x mesh.element_size, limit contact.max_pen", 4),
    "no convergence": ("single_bubble", ["solver.max_steps=300"], "did not converge within solver.max_steps", 1),
}


@pytest.mark.parametrize("rail", RAILS)
def test_guard_rail_stops_with_exit_3_and_keeps_the_converged_history(tmp_path, rail):
    scene, sets, phrase, kept = RAILS[rail]
    out = tmp_path / "out"
    args = [a for s in COARSE + sets for a in ("--set", s)]
    p = tisim_cli("run", SCENES / f"{scene}.yaml", "-o", out, "-q", *args)
    assert p.returncode == 3, p.stdout + p.stderr
    err = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and phrase in err[0] and "hint:" in err[0], p.stderr
    assert "Traceback" not in p.stderr
    print(f"{rail}: {err[0]}")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["converged"] is False and summary["complete"] is True
    assert summary["failure"] in err[0]
    with open(out / "history.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) >= kept and len(rows) == summary["increments_converged"] + 1


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_the_step_flags_a_non_finite_node_and_keeps_its_state(bad):
    """The node update's bit test of u + r catches NaN and either infinity: a poisoned
    displacement is reported (D_NONFINITE = 1 + the node, or a neighbour whose force it
    spoiled and which comes first) and the node's u is not overwritten."""
    from test_contact import block_on_plate

    from tisim.kernels import diag as D
    from tisim.kernels import launch as L

    model, h, sides = block_on_plate()
    node = int(sides["bottom"][2])  # a free node
    u = np.zeros((model.n_nodes, 2))
    h.set_u(u)
    h.relax.reset_motion()
    h.relax.update_masses()
    h.dev.set_params(MODES=0)  # no coarse modes: they would carry the NaN to every node they move
    L.launch_advance(h.dev, 1)
    assert h.dev.get("diag")[D.D_NONFINITE] == 0.0  # a clean step first
    u = h.dev.get("node_u")
    u[node, 1] = bad
    h.set_u(u)
    L.launch_advance(h.dev, 1)
    flagged = int(h.dev.get("diag")[D.D_NONFINITE]) - 1
    near = set(model.elem_nodes[(model.elem_nodes == node).any(1)].ravel())
    assert flagged in near
    np.testing.assert_array_equal(h.dev.get("node_u")[node], u[node])


def test_the_non_finite_bit_test_separates_inf_and_nan_from_every_finite_double(taichi_cpu):
    import taichi as ti

    from tisim.kernels.update import nonfinite

    @ti.kernel
    def flags(x: ti.types.ndarray(), out: ti.types.ndarray()):
        for i in range(x.shape[0]):
            out[i] = int(nonfinite(x[i]))

    finite = [0.0, -0.0, 1.0, -2.5, 5e-324, -2.2e-308, 1e308, -np.finfo(float).max, np.finfo(float).max]
    x = np.array(finite + [np.inf, -np.inf, np.nan, -np.nan])
    out = np.zeros(len(x), np.int32)
    flags(x, out)
    np.testing.assert_array_equal(out, [0] * len(finite) + [1] * 4)


def test_every_json_writer_goes_through_the_strict_writer():
    """NaN and inf become null, NumPy values plain numbers, and no module of the package writes
    JSON files around `result.write_json` (which refuses any value strict JSON cannot hold)."""
    import json
    import math
    from pathlib import Path

    import numpy as np

    from tisim.result import json_text

    data = {"a": float("nan"), "b": np.array([1.0, np.inf, 2.0]), "c": [np.float32(0.5), {"d": -math.inf}], "e": True}
    assert json.loads(json_text(data)) == {"a": None, "b": [1.0, None, 2.0], "c": [0.5, {"d": None}], "e": True}
    import re

    root = Path(__file__).resolve().parents[1]
    for path in [*(root / "tisim").rglob("*.py"), root / "tools" / "sensitivity.py"]:
        text = path.read_text()
        assert not re.search(r"atomic_write_text\([^\n]*\.json", text), f"{path}: JSON written around write_json"
        assert "json.dump(" not in text, path


def test_a_reused_case_reads_an_undefined_quantity_back_as_nan(tmp_path):
    """A sweep that reuses a finished case reads its strict summary.json: null -> NaN again at the
    top level, as the fresh run's summary had it (the scene block keeps its nulls)."""
    import math

    from tisim.result import write_json
    from tisim.sweep import _read_summary

    write_json(tmp_path / "summary.json", {"secant_stiffness_N_per_m2": float("nan"), "scene_parameters": {"x": None}})
    s = _read_summary(tmp_path)
    assert math.isnan(s["secant_stiffness_N_per_m2"]) and s["scene_parameters"] == {"x": None}


WEAK_CIRCLE = {
    "fingertip": None,
    "bubbles": [
        {
            "shape": "circle",
            "radius": 5e-3,
            "center": [0.0, 10e-3],
            "membrane": {"thickness": 0.3e-3, "material": {"model": "mooney_rivlin", "c10": 0.2e6, "c01": 0.0}},
        }
    ],
}


def test_a_pressure_beyond_a_circular_walls_limit_is_refused_up_front():
    """A plane-strain ring holds at most dp = 2 (c10 + c01) t0 / R0 (0.238 p_at here): a higher
    inflation pressure is bad input, named with the limit; just below it the scene is valid."""
    from tisim.scene import SceneError, load_scene, wall_pressure_limit

    scene = load_scene({**WEAK_CIRCLE, "gas": {"initial_pressure_ratio": 0.1}})
    limit = wall_pressure_limit(scene.bubbles[0])
    assert limit == pytest.approx(2 * 0.2e6 * 0.3e-3 / 5e-3)
    with pytest.raises(
        SceneError, match=r"gas\.initial_pressure_ratio: bubbles\[0\] .* holds at most .* = 0\.238 p_at"
    ):
        load_scene({**WEAK_CIRCLE, "gas": {"initial_pressure_ratio": 0.5}})
    load_scene({**WEAK_CIRCLE, "gas": {"initial_pressure_ratio": 0.95 * limit / 1.01e5}})


def test_a_wall_that_gives_way_during_inflation_is_named_as_such(taichi_cpu):
    """A dome whose wall cannot hold the pressure (no closed form: the check runs on the failed
    inflation) stops with the wall named, not with a hint about masses or the mesh."""
    from tisim.quasistatic import simulate

    res = simulate(
        {
            "fingertip": None,
            "mesh": {"element_size": 1e-3},
            "solver": {"max_steps": 20000},
            "bubbles": [
                {
                    "shape": "dome",
                    "membrane": {
                        "thickness": 0.3e-3,
                        "material": {"model": "mooney_rivlin", "c10": 0.02e6, "c01": 0.0},
                        "bending": False,
                    },
                }
            ],
            "gas": {"initial_pressure_ratio": 0.3},
            "loading": {"max_displacement": 1e-3, "increments": 1},
        }
    )
    assert not res.converged
    assert "bubbles[0]: the wall cannot hold dp0" in res.failure and "mass_safety" not in res.failure
