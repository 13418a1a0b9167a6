"""Whole runs of the shipped scenes on a coarse mesh (0.8 mm, five increments to 3 mm):
force balance, symmetry, precision and thread independence, the fixed gas amount."""

import numpy as np
import pytest

import tisim
from conftest import SCENES
from tisim.runtime import init_taichi

# under pytest-xdist all of the module on one worker: the module's single-bubble and bare-finger runs, computed once
pytestmark = pytest.mark.xdist_group("quasistatic")

COARSE = ["mesh.element_size=0.8e-3", "loading.increments=5"]


def run(name, *overrides, repeat=1):
    scene = tisim.load_scene(SCENES / f"{name}.yaml", COARSE + list(overrides))
    results = [tisim.simulate(scene) for _ in range(repeat)]
    init_taichi("cpu", "f64", 2)  # leave the test suite's default runtime in place
    return results[0] if repeat == 1 else results


@pytest.fixture(scope="module")
def single():
    return run("single_bubble")


@pytest.fixture(scope="module")
def bare():
    return run("bare_finger")


def test_single_bubble_converges_with_a_stiffening_curve(single):
    h = single.history
    assert single.converged, single.failure
    assert len(h["displacement_m"]) == 6
    assert np.all(np.diff(h["force_N_per_m"]) > 0)
    assert np.all(np.diff(np.diff(h["force_N_per_m"])) > 0)  # contact stiffens with indentation


@pytest.mark.parametrize("fixture", ["single", "bare"])
def test_force_balance_bone_contact_and_plate(fixture, request):
    """At every converged increment the bone reaction, the contact force on the finger and
    the force carried by the plate (contact plus seam reactions) agree."""
    h = request.getfixturevalue(fixture).history
    f, c, p = h["force_N_per_m"][1:], h["contact_force_N_per_m"][1:], h["plate_force_N_per_m"][1:]
    np.testing.assert_allclose(c, f, rtol=2e-3)  # relaxation tolerance 1e-4 of the reference load
    np.testing.assert_allclose(p, f, rtol=2e-3)


@pytest.mark.parametrize("fixture", ["single", "bare"])
def test_touching_state_carries_no_force_and_penetration_stays_small(fixture, request):
    r = request.getfixturevalue(fixture)
    assert abs(r.history["force_N_per_m"][0]) < 0.1  # the study: < 0.1 N/m
    assert r.summary["max_penetration_over_element_size"] < 0.02


def test_gas_amount_is_fixed_after_inflation(single):
    s = single.scene
    h = single.history
    p = h["pressure_Pa_0"] + s.gas.atmospheric_pressure
    A = h["area_m2_0"]
    cell = single.summary["cells"][0]
    p0 = s.gas.atmospheric_pressure * (1 + s.gas.initial_pressure_ratio)
    np.testing.assert_allclose(p * A**s.gas.gamma, p0 * cell["inflated_area_m2"] ** s.gas.gamma, rtol=1e-6)
    assert cell["inflated_area_m2"] > cell["initial_area_m2"]  # inflation raises the volume
    assert np.all(np.diff(p) > 0)  # pressing compresses the gas


def test_half_model_matches_full_model_within_2_percent(single):
    half = run("single_bubble", "symmetry=half")
    assert half.converged, half.failure
    np.testing.assert_allclose(half.force[1:], single.force[1:], rtol=0.02)
    np.testing.assert_allclose(half.history["area_m2_0"], single.history["area_m2_0"], rtol=0.02)


@pytest.mark.taichi_reinit
def test_f32_matches_f64_within_1_percent(single):
    lo = run("single_bubble", "solver.precision=f32", "solver.max_steps=100000")
    assert lo.converged, lo.failure
    np.testing.assert_allclose(lo.force[1:], single.force[1:], rtol=0.01)


@pytest.mark.taichi_reinit
def test_runs_are_deterministic_across_repeats_and_threads(single):
    """For a given thread count a run is bitwise reproducible: nodal forces are gathered, not
    atomically added, and the step kernel's threads add their partial sums in thread order.
    One and two kernel threads differ in the round-off of those sums only (measured at the
    default mesh: forces 2.9e-11 N/m, u 9.9e-14 m apart, the same steps); the test allows 1e-9
    relative. `single` has threads: 2 on a mesh below the `parallel: auto` threshold: one
    kernel thread, as with threads: 1."""
    one, again = run("single_bubble", "solver.threads=1", repeat=2)  # one re-initialisation for both
    two, two_again = run("single_bubble", "solver.parallel=parallel", repeat=2)
    assert single.summary["solver"]["kernel_threads"] == one.summary["solver"]["kernel_threads"] == 1
    assert two.summary["solver"]["kernel_threads"] == 2
    np.testing.assert_array_equal(again.force, one.force)
    np.testing.assert_array_equal(again.frames_u, one.frames_u)
    np.testing.assert_array_equal(single.force, one.force)  # one kernel thread, whatever the pool
    np.testing.assert_array_equal(two_again.force, two.force)
    np.testing.assert_array_equal(two_again.frames_u, two.frames_u)
    assert two.summary["total_steps"] == one.summary["total_steps"]
    np.testing.assert_allclose(two.force[1:], one.force[1:], rtol=1e-9)
    np.testing.assert_allclose(two.frames_u, one.frames_u, rtol=0, atol=1e-9 * np.abs(one.frames_u).max())


def test_double_bubble_half_model_runs():
    r = run("double_bubble")
    assert r.converged, r.failure
    assert abs(r.force[0]) < 0.1
    assert r.force[-1] > 0
    np.testing.assert_allclose(r.history["plate_force_N_per_m"][1:], r.force[1:], rtol=2e-3)


def inject_failure(monkeypatch, fails) -> list:
    """Make the relaxation raise NumericalFailure (with the state corrupted) for every solve
    whose context label satisfies `fails`; returns the list of labels solved."""
    from tisim.solver import NumericalFailure, Relaxation

    labels = []
    original = Relaxation.solve

    def flaky(self, context):
        labels.append(context)
        if fails(context):
            self.dev.put("node_u", np.full((self.model.n_nodes, 2), np.nan))
            raise NumericalFailure("injected")
        return original(self, context)

    monkeypatch.setattr(Relaxation, "solve", flaky)
    return labels


def test_failed_increment_is_restored_and_retried_in_halves(single, monkeypatch):
    """Inject a numerical failure into the first attempt of one increment: the run restores
    the last converged state, takes that step in two halves and ends on the same curve."""
    labels = inject_failure(monkeypatch, lambda c: c.startswith("increment 3/") and "sub-step" not in c)
    r = run("single_bubble")
    assert r.converged, r.failure
    assert any("increment 3/5" in c and "sub-step 1" in c for c in labels)
    np.testing.assert_allclose(r.force, single.force, rtol=2e-3)


def test_increment_that_does_not_converge_is_restored_and_retried_in_halves(single, monkeypatch):
    """An increment whose relaxation runs out of steps (here: its state scrambled and
    reported not converged) is restored and taken in two halves, as a numerical failure is;
    the curve is the same. Without a cut left it stays a failure naming max_steps."""
    import dataclasses

    from tisim.solver import Relaxation

    labels = []
    original = Relaxation.solve

    def stalls(self, context):
        labels.append(context)
        stats = original(self, context)
        if context.startswith("increment 3/") and "sub-step" not in context:
            self.dev.put("node_u", self.dev.get("node_u") * 1.5)  # where a chattering run may end
            return dataclasses.replace(stats, converged=False)
        return stats

    monkeypatch.setattr(Relaxation, "solve", stalls)
    r = run("single_bubble")
    assert r.converged, r.failure
    assert [c for c in labels if c.startswith("increment 3/")][1:] == [
        "increment 3/5 (d = 1.8 mm), sub-step 1",
        "increment 3/5 (d = 1.8 mm), sub-step 1",
    ]
    np.testing.assert_allclose(r.force, single.force, rtol=2e-3)
    monkeypatch.setattr("tisim.quasistatic.MAX_CUTS", 0)
    r = run("single_bubble")
    assert not r.converged and "increment 3/5 (d = 1.8 mm) did not converge within solver.max_steps" in r.failure


def test_failed_inflation_is_ramped_in_pressure_steps(single, monkeypatch):
    """Inject a numerical failure into the one-shot inflation: the run restores the
    uninflated state, ramps the pressure in two steps and ends on the same curve."""
    labels = inject_failure(monkeypatch, lambda c: c == "inflation")
    r = run("single_bubble")
    assert r.converged, r.failure
    assert labels[:3] == ["inflation", "inflation, pressure step 1/2", "inflation, pressure step 2/2"]
    area, area_single = (x.summary["cells"][0]["inflated_area_m2"] for x in (r, single))
    np.testing.assert_allclose(area, area_single, rtol=1e-5)  # within the relaxation tolerance
    np.testing.assert_allclose(r.force, single.force, rtol=2e-3)


def test_lagrange_start_guess_is_exact_for_polynomial_paths():
    """The start guess through the last converged states reproduces any path of its order
    exactly (here u(d) quadratic, uneven spacing as after a halved increment); its weights
    sum to 1, so rigid translations are kept."""
    from tisim.quasistatic import _lagrange_weight

    rng = np.random.default_rng(3)
    a, b, c = rng.normal(size=(3, 7, 2))
    path = lambda d: a + b * d + c * d * d  # noqa: E731
    states = [(d, path(d)) for d in (0.6e-3, 0.5e-3, 0.2e-3)]  # newest first
    for t in (0.8e-3, 0.7e-3, 1.1e-3):
        w = [_lagrange_weight(states, i, t) for i in range(3)]
        guess = sum(wi * ui for wi, (_, ui) in zip(w, states))
        np.testing.assert_allclose(guess, path(t), rtol=1e-10, atol=1e-12)
        assert sum(w) == pytest.approx(1.0, abs=1e-12)
    linear = states[:2]
    w = [_lagrange_weight(linear, i, 0.8e-3) for i in range(2)]
    assert w == pytest.approx([3.0, -2.0])  # u0 + (u0 - u1) * step / (d0 - d1)


def test_quadratic_start_guess_keeps_the_curve_and_saves_steps(single):
    """solver.extrapolation_order 2 (the default) against 1: the same curve within the
    relaxation tolerance (2e-3, as the balance tests), fewer relaxation steps on this coarse
    mesh (measured: see docs/performance.md for the full-resolution figures)."""
    linear = run("single_bubble", "solver.extrapolation_order=1")
    assert linear.converged and single.converged
    np.testing.assert_allclose(single.force[1:], linear.force[1:], rtol=2e-3)
    assert single.summary["total_steps"] < linear.summary["total_steps"]


@pytest.mark.taichi_reinit
def test_unoptimised_kernels_give_the_same_curve(single):
    """solver.kernel_optimization false (Taichi's IR passes off, LLVM still on; compiles ~7x
    faster): the same coarse curve, to the relaxation tolerance."""
    import taichi as ti

    fast = tisim.simulate(
        tisim.load_scene(SCENES / "single_bubble.yaml", COARSE + ["solver.kernel_optimization=false"])
    )
    assert ti.lang.impl.current_cfg().advanced_optimization is False  # the option reached ti.init
    init_taichi("cpu", "f64", 2)
    assert ti.lang.impl.current_cfg().advanced_optimization is True
    assert fast.converged, fast.failure
    np.testing.assert_allclose(fast.force[1:], single.force[1:], rtol=2e-3)


def test_frictionless_end_state_does_not_depend_on_the_increments():
    """What lets the stiffness search (`minimize_stiffness(increments=...)`) take fewer, larger
    increments: without friction the materials and the gas are path independent, so 2 and 6
    increments to 3 mm end in the same state to the relaxation tolerance (measured: force
    1.9e-4 apart, displacements 3.3e-7 m of 2.9e-3 m), here at dp0 = 0, the slowest case.
    With friction 0.3 the end state follows the path (measured: 2.5e-3 and 1.7e-5 m), which is
    why the search refuses `increments` there."""
    base = ("symmetry=half", "gas.initial_pressure_ratio=0")
    end = {}
    for n in (6, 2):
        for mu in (0.0, 0.3):
            r = run("single_bubble", *base, f"loading.increments={n}", f"contact.friction={mu}")
            assert r.converged, r.failure
            end[n, mu] = (r.summary["force_at_max_displacement_N_per_m"], r.frames_u[-1])
    gap = {}
    for mu in (0.0, 0.3):
        (f6, u6), (f2, u2) = end[6, mu], end[2, mu]
        gap[mu] = (abs(f2 / f6 - 1), float(np.abs(u2 - u6).max()))
    assert gap[0.0][0] <= 1e-3 and gap[0.0][1] <= 2e-6
    assert gap[0.3][1] >= 10 * gap[0.0][1]  # friction: the test would see a path dependence


def test_without_ir_optimisation_switches_them_off_and_restores_the_setting(single):
    """The stiffness bound compiles inside `without_ir_optimisation` (cold-start time); the
    global setting (solver.kernel_optimization) must come back, even after an error."""
    import taichi as ti

    from tisim.runtime import without_ir_optimisation

    cfg = ti.lang.impl.current_cfg()
    before = cfg.advanced_optimization
    with pytest.raises(RuntimeError, match="inside"):
        with without_ir_optimisation():
            assert cfg.advanced_optimization is False
            raise RuntimeError("inside")
    assert cfg.advanced_optimization == before
