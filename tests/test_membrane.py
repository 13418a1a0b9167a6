"""Bubble walls and gas: energy gradients, exact polygon area, circular loops against the
closed-form equilibrium dp * lambda * R0 = T(lambda), the isentropic law, shared pressure."""

import numpy as np
import pytest

from conftest import Harness, fd_gradient
from tisim.kernels import diag as D
from tisim.enums import GAS_ISENTROPIC, GAS_PRESCRIBED
from tisim.mesh.bubble import build_bubble_geometry
from tisim.model import assemble
from tisim.scene import load_scene

P_AT = 1.01e5
C10, C01, T0 = 0.1e6, 3.8e6, 0.3e-3
K_T = 2 * (C10 + C01) * T0  # tension coefficient N/m


def bubble(**kw):
    return load_scene({"fingertip": None, "bubbles": [kw]}).bubbles[0]


def loose_model(bubbles, h, half=False, connected=False):
    geoms = [(build_bubble_geometry(b, h, half), b) for b in bubbles]
    return assemble(None, geoms, element_size=h, half=half, gas_connected=connected)


def tight(h, **extra):
    return load_scene(
        {
            "fingertip": None,
            "mesh": {"element_size": h},
            "solver": {"tolerance": 1e-9, "kinetic_tolerance": 1e-14, "max_steps": 400000},
            **extra,
        }
    )


def set_gas(hs, mode, dp=0.0, p_ref=0.0, a_ref=0.0):
    n = hs.model.n_cells
    g = np.zeros((n, 4))
    g[:, 0], g[:, 1], g[:, 2], g[:, 3] = mode, p_ref, a_ref, dp
    hs.dev.put("group_params", g)


@pytest.mark.parametrize("half", [False, True])
@pytest.mark.parametrize("mode", [GAS_PRESCRIBED, GAS_ISENTROPIC])
def test_membrane_bending_and_gas_forces_are_energy_gradients(half, mode):
    """Dome with bending hinges (mirrored hinges on the symmetry line in the half model),
    randomly deformed; gas either at fixed pressure or isentropic. In the half model the chain
    ends stay on x = 0 (their x is held by symmetry), as in every admissible state."""
    h = 1e-3
    b = bubble(shape="dome", width=8e-3, height=3e-3, center_x=0.0)
    model = loose_model([b], h, half=half)
    hs = Harness(model)
    rng = np.random.default_rng(2)
    u = 0.08 * h * rng.uniform(-1, 1, model.node_X.shape)
    u[model.node_fixed] = 0.0
    set_gas(hs, mode, dp=0.3 * P_AT, p_ref=1.3 * P_AT, a_ref=1.1e-5)
    r, dg = hs.residual(u)
    assert dg[D.D_SE] > 0 and (dg[D.D_GAS_E] != 0.0)
    dofs = [(i, k) for i in range(model.n_nodes) for k in range(2) if not model.node_fixed[i, k]]
    g = fd_gradient(hs, u, dofs, eps=1e-6 * h)
    r_flat = np.array([r[i, k] for i, k in dofs])
    np.testing.assert_allclose(r_flat, -g, atol=1e-6 * np.abs(g).max())


def test_polygon_area_is_exact():
    """The kernel's cell area equals the shoelace area of a known polygon, also after a rigid motion."""
    pts = [[1e-3, 0.15e-3], [5e-3, 0.15e-3], [5e-3, 3.15e-3], [3e-3, 5.15e-3], [1e-3, 3.15e-3]]
    b = bubble(shape="polyline", points=pts, base="free")
    model = loose_model([b], 0.5e-3)
    hs = Harness(model)
    exact = 4e-3 * 3e-3 + 0.5 * 4e-3 * 2e-3
    hs.residual(np.zeros((model.n_nodes, 2)))
    assert hs.dev.get("cell_area")[0] == pytest.approx(exact, rel=1e-12)
    th = 0.8
    Q = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    x = model.node_X @ Q.T + [2e-3, -1e-3]
    hs.residual(x - model.node_X)
    assert hs.dev.get("cell_area")[0] == pytest.approx(exact, rel=1e-10)


def circle_stretch(dp_of_lambda, r0, n=None):
    """Solve dp(lambda) * lambda * R0 = k_T (lambda - lambda^-3) by bisection on [1, 3].
    With n given, the exact relation of a regular n-gon: the pressure load on a node acts on
    the apothem, dp * lambda * R0 * cos(pi / n) = T(lambda)."""
    c = np.cos(np.pi / n) if n else 1.0
    lo, hi = 1.0 + 1e-12, 3.0

    def f(lam):
        return dp_of_lambda(lam) * lam * r0 * c - K_T * (lam - lam**-3)

    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def relaxed_circle(r0, dp, h, half=False):
    b = bubble(shape="circle", radius=r0, center=[0.0, 20e-3], membrane={"bending": False})
    model = loose_model([b], h, half=half)
    hs = Harness(model, scene=tight(h))
    set_gas(hs, GAS_PRESCRIBED, dp=dp)
    stats, u = hs.solve(np.zeros((model.n_nodes, 2)))
    assert stats.converged
    R = np.linalg.norm(model.node_X + u - [0.0, 20e-3], axis=1)
    n = len(model.seg_nodes) * (2 if half else 1)
    return R / r0, n


@pytest.mark.parametrize("half", [False, True])
def test_free_circle_under_fixed_pressure(half):
    """Regular polygon loop: the stretch matches the n-gon's exact equilibrium to round-off, and
    the continuum relation dp * lambda * R0 = T(lambda) with the O((pi/n)^2) polygon error:
    below 1e-4 at n = 64 and falling fourfold when n doubles."""
    r0, dp = 5e-3, 0.5 * P_AT
    lam_exact = circle_stretch(lambda lam: dp, r0)
    errors = []
    for h in (1e-3, 0.5e-3):
        lam, n = relaxed_circle(r0, dp, h, half)
        np.testing.assert_allclose(lam, circle_stretch(lambda lam: dp, r0, n), rtol=1e-9)
        errors.append(abs(lam.mean() / lam_exact - 1))
    assert errors[1] < 1e-4
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.05)


def test_free_circle_under_the_isentropic_gas_law():
    """Gas charged to p_ref = 1.6 p_at in the undeformed area: the loop grows until
    p = p_ref (A_ref / A)^gamma balances the wall tension."""
    r0, gamma = 5e-3, 1.4
    b = bubble(shape="circle", radius=r0, center=[0.0, 20e-3], membrane={"bending": False})
    model = loose_model([b], 0.5e-3)
    hs = Harness(model, scene=tight(0.5e-3))
    hs.residual(np.zeros((model.n_nodes, 2)))
    a0 = hs.dev.get("cell_area")[0]
    set_gas(hs, GAS_ISENTROPIC, p_ref=1.6 * P_AT, a_ref=a0)
    stats, u = hs.solve(np.zeros((model.n_nodes, 2)))
    assert stats.converged
    n = len(model.seg_nodes)
    lam = circle_stretch(lambda lam: 1.6 * P_AT * lam ** (-2 * gamma) - P_AT, r0, n)  # polygon area A0 lambda^2
    R = np.linalg.norm(model.node_X + u - [0.0, 20e-3], axis=1)
    np.testing.assert_allclose(R / r0, lam, rtol=1e-9)
    p = hs.dev.get("cell_pressure")[0] + P_AT
    A = hs.dev.get("cell_area")[0]
    assert p * A**gamma == pytest.approx(1.6 * P_AT * a0**gamma, rel=1e-12)


def test_connected_cells_share_one_pressure():
    """Two loops of different size joined by a channel: one pressure, each loop in equilibrium with it."""
    radii = (5e-3, 3e-3)
    bs = [
        bubble(shape="circle", radius=r, center=[x, 20e-3], membrane={"bending": False})
        for r, x in zip(radii, (0.0, 12e-3))
    ]
    model = loose_model(bs, 0.5e-3, connected=True)
    hs = Harness(model, scene=tight(0.5e-3))
    hs.residual(np.zeros((model.n_nodes, 2)))
    a_total = hs.dev.get("cell_area").sum()
    set_gas(hs, GAS_ISENTROPIC, p_ref=1.6 * P_AT, a_ref=a_total)
    stats, u = hs.solve(np.zeros((model.n_nodes, 2)))
    assert stats.converged
    dp = hs.dev.get("cell_pressure")
    assert dp[0] == dp[1]
    for i, (r0, x0) in enumerate(zip(radii, (0.0, 12e-3))):
        nodes = model.bubble_nodes(i)
        R = np.linalg.norm(model.node_X[nodes] + u[nodes] - [x0, 20e-3], axis=1)
        np.testing.assert_allclose(R / r0, circle_stretch(lambda lam: dp[0], r0, len(nodes)), rtol=1e-9)


@pytest.mark.parametrize("half", [False, True])
def test_bending_energy_of_an_oval_mode_matches_the_ring_closed_form(half):
    """Bending stiffness in absolute terms (the energy-gradient test above cannot see a common
    factor): a circle of radius R0 deformed by the inextensible oval mode w = eps R0 cos 2 phi
    (radial), v = -eps R0 sin(2 phi) / 2 (tangential) changes its curvature by 3 eps cos(2 phi) / R0,
    so its bending energy is E_b = (D / 2) int dkappa^2 ds = 9 pi D eps^2 / (2 R0), with the wall's
    D = mu t0^3 / 3 (plane strain, incompressible; mu = 2 (c10 + c01)) computed here from the
    material. E_b is the difference of the elastic energies with and without hinges at the same
    displacement (stretch cancels). Measured: 0.1 % below at 0.2 mm segments (tolerance 0.5 %); the half
    model holds half the energy (its hinges on the symmetry line carry half the stiffness)."""
    r0, h, eps = 5e-3, 0.2e-3, 1e-3
    d_wall = 2 * (C10 + C01) * T0**3 / 3
    energies = []
    for bending in (True, False):
        b = bubble(shape="circle", radius=r0, center=[0.0, 20e-3], membrane={"bending": bending})
        model = loose_model([b], h, half=half)
        hs = Harness(model)
        set_gas(hs, GAS_PRESCRIBED)
        rel = model.node_X - [0.0, 20e-3]
        phi = np.arctan2(rel[:, 1], rel[:, 0])
        radial = np.stack([np.cos(phi), np.sin(phi)], 1)
        tangent = np.stack([-np.sin(phi), np.cos(phi)], 1)
        u = eps * r0 * (np.cos(2 * phi)[:, None] * radial - 0.5 * np.sin(2 * phi)[:, None] * tangent)
        energies.append(hs.residual(u)[1][D.D_SE])
    exact = 9 * np.pi * d_wall * eps**2 / (2 * r0) * (0.5 if half else 1.0)
    assert energies[0] - energies[1] == pytest.approx(exact, rel=0.005)


def ring_modes(h: float):
    """The inflated free ring (R0 5 mm, wall 0.3 mm, gas charged to 1.6 p_at in the undeformed
    area): relaxed, its tangent by central differences of the force evaluation (column by
    column, as the harmonic path's colouring would give), the lumped masses; returns (omega^2
    sorted, shapes, relaxed positions, stretch, overpressure)."""
    import scipy.linalg as sla

    from tisim.dynamics import lumped_masses

    r0 = 5e-3
    centre = np.array([0.0, 20e-3])
    b = bubble(shape="circle", radius=r0, center=list(centre), membrane={"bending": False})
    model = loose_model([b], h)
    hs = Harness(model, scene=tight(h))
    hs.residual(np.zeros((model.n_nodes, 2)))
    set_gas(hs, GAS_ISENTROPIC, p_ref=1.6 * P_AT, a_ref=hs.dev.get("cell_area")[0])
    stats, u = hs.solve(np.zeros((model.n_nodes, 2)))
    assert stats.converged
    n2, eps = 2 * model.n_nodes, 1e-9
    K = np.zeros((n2, n2))
    for j in range(n2):
        du = np.zeros(n2)
        du[j] = eps
        rp, _ = hs.residual(u + du.reshape(-1, 2))
        rm, _ = hs.residual(u - du.reshape(-1, 2))
        K[:, j] = -(rp - rm).ravel() / (2 * eps)
    assert np.abs(K - K.T).max() < 1e-6 * np.abs(K).max()  # conservative: gas and wall have a potential
    mass = np.repeat(lumped_masses(model), 2)
    w2, shapes = sla.eigh(0.5 * (K + K.T), np.diag(mass))
    x = model.node_X + u - centre
    lam = np.linalg.norm(x, axis=1).mean() / r0
    hs.residual(u)
    return w2, shapes, x, lam, hs.dev.get("cell_pressure")[0]


def test_inflated_free_ring_modes_match_their_closed_form():
    """Small vibrations of a gas-filled membrane ring (plane strain, no bending) about its
    inflated state, R = lambda R0, tension T = k_T (lambda - lambda^-3) = p R, T' = dT/dlambda,
    mass per unit angle m = rho t0 R0. With w = a cos n theta, v = b sin n theta the second
    variation of the wall's and the gas's energy is (pi / 2) [(T / R)(n^2 - 1) a^2 + (T' / R0)
    (a + n b)^2] for n >= 1, and 2 pi [2 gamma p_abs - p + T' / R0] a^2 / 2 for the breathing
    mode n = 0 (the only one that changes the area); so
        n = 0:  omega^2 = (2 gamma p_abs - p + T' / R0) / m,
        n >= 2: m omega^2 = [alpha + (1 + n^2) beta -+ sqrt((alpha + (1 + n^2) beta)^2 - 4 n^2 alpha beta)] / 2,
    alpha = T (n^2 - 1) / R, beta = T' / R0 (n = 1: 0 and a rigid translation). Checked: three
    rigid-body modes at zero, the lower roots of n = 2 and 3 (each a pair) and the breathing
    mode within 0.5 % on the 0.5 mm mesh (63 segments), the error falling about fourfold when
    the element size halves (polygon and lumped mass, O(h^2))."""
    r0, t0, rho, gamma = 5e-3, T0, 1200.0, 1.4
    m = rho * t0 * r0
    errors = []
    for h in (1.0e-3, 0.5e-3):
        w2, shapes, x, lam, p = ring_modes(h)
        R, T, Tl = lam * r0, K_T * (lam - lam**-3), K_T * (1 + 3 * lam**-4)
        beta = Tl / r0

        def lower(n, T=T, R=R, beta=beta):
            a = T * (n * n - 1) / R
            s = a + (1 + n * n) * beta
            return (s - np.sqrt(s * s - 4 * n * n * a * beta)) / (2 * m)

        breathing = (2 * gamma * (p + P_AT) - p + beta) / m
        scale = np.abs(w2).max()
        assert np.all(np.abs(w2[:3]) < 1e-9 * scale) and w2[3] > 1e-6 * scale  # two translations, one rotation
        # the breathing mode: the one whose shape is most nearly a uniform radial motion
        radial = x / np.linalg.norm(x, axis=1, keepdims=True)
        uniform = np.abs(radial.ravel() @ shapes) / np.linalg.norm(shapes, axis=0) / np.sqrt(len(x))
        k0 = int(np.argmax(uniform))
        got = {"n=2": w2[3:5], "n=3": w2[5:7], "n=0": w2[k0 : k0 + 1]}
        want = {"n=2": lower(2), "n=3": lower(3), "n=0": breathing}
        err = {k: float(np.max(np.abs(np.sqrt(got[k] / want[k]) - 1))) for k in want}
        errors.append(err)
    print(f"free ring, relative frequency errors at h = 1 and 0.5 mm: {errors}")  # shown with pytest -s
    for k in errors[1]:
        assert errors[1][k] < 0.005, (k, errors)
        assert errors[0][k] / errors[1][k] > 3.0, (k, errors)
