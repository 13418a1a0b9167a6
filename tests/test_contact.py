"""Penalty contact with the rigid plate: force balance, closed-form compression, Coulomb sliding."""

import numpy as np
import pytest

from conftest import Harness, fd_gradient, solid_part
from test_elements import mooney_rivlin_P11
from tisim.kernels import diag as D
from tisim.mesh.block import block_boundary, block_mesh
from tisim.model import assemble
from tisim.scene import MooneyRivlin, load_scene

MAT = MooneyRivlin(c10=8e3, c01=2e3, bulk_modulus=50 * 20e3)
W, HT, NX, NY = 4e-3, 2e-3, 8, 4
H = W / NX


def block_on_plate(friction=0.0, hold_x="one", coarse_spacing=None):
    """Block resting on the plate (bottom at y = 0); its top carries the prescribed motion."""
    X, quads = block_mesh(W, HT, NX, NY)
    sides = block_boundary(NX, NY)
    n = len(X)
    fixed = np.zeros((n, 2), bool)
    group = np.zeros(n, int)
    fixed[sides["top"], 1] = True
    if hold_x == "one":
        fixed[sides["top"][NX // 2], 0] = True
    else:
        fixed[sides["top"], 0] = True
    group[sides["top"]] = D.GROUP_BONE
    part = solid_part(X, quads, [MAT], fixed=fixed, group=group, surface=sides["outline"])
    model = assemble(part, [], element_size=H)
    scene = load_scene(
        {
            "fingertip": None,
            "mesh": {"element_size": H},
            "contact": {"friction": friction},
            "solver": {"tolerance": 1e-7, "kinetic_tolerance": 1e-12, "max_steps": 400000}
            | ({} if coarse_spacing is None else {"coarse_spacing": coarse_spacing}),
        }
    )
    return model, Harness(model, scene=scene), sides


def p22_uniaxial(l2):
    """Nominal stress of frictionless plane-strain compression: lambda_1 from P11 = 0."""
    lo, hi = 1.0, 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mooney_rivlin_P11(MAT.c10, MAT.c01, MAT.bulk, mid, l2) < 0 else (lo, mid)
    l1 = 0.5 * (lo + hi)
    return mooney_rivlin_P11(MAT.c10, MAT.c01, MAT.bulk, l2, l1), l1


def test_block_pressed_on_plate_balances_and_matches_closed_form():
    model, hs, sides = block_on_plate()
    delta = 0.1 * HT
    u0 = np.zeros((model.n_nodes, 2))
    u0[sides["top"], 1] = -delta
    stats, u = hs.solve(u0)
    assert stats.converged
    dg = stats.diag
    reaction = -dg[D.D_REACT + 2 * D.GROUP_BONE + 1]  # force pushing the block down
    contact = dg[D.D_PLATE_FY]  # force the plate pushes up
    assert contact == pytest.approx(reaction, rel=1e-5)  # global balance, to the relaxation tolerance
    pen = dg[D.D_PENETRATION]
    assert pen < 0.02 * H  # the documented contact criterion: penetration below 2 % of the element size
    # homogeneous compression of the block by (delta - penetration): nominal stress times width
    l2 = 1.0 - (delta - pen) / HT
    p22, l1 = p22_uniaxial(l2)
    assert reaction == pytest.approx(-p22 * W, rel=5e-3)
    # nearly homogeneous: the penalty layer (penetration / h ~ 1.4 %) perturbs J near the plate by a
    # few percent of the volume change, no more
    assert np.ptp(hs.dev.get("elem_J")) < 0.05 * abs(1 - l1 * l2)


def test_coulomb_friction_limits_the_tangential_force():
    """Press, then drag the top sideways far enough to slide: tangential / normal = mu."""
    mu = 0.3
    model, hs, sides = block_on_plate(friction=mu, hold_x="all")
    u = np.zeros((model.n_nodes, 2))
    u[sides["top"], 1] = -0.1 * HT
    stats, u = hs.solve(u)
    assert stats.converged
    u[sides["top"], 0] += 0.5 * W
    stats, u = hs.solve(u)
    assert stats.converged
    dg = stats.diag
    rx, ry = dg[D.D_REACT + 2 * D.GROUP_BONE], dg[D.D_REACT + 2 * D.GROUP_BONE + 1]
    assert abs(rx) == pytest.approx(mu * abs(ry), rel=1e-3)
    assert rx > 0  # the support drags the block forward against the friction at the plate


def test_plate_contact_force_is_energy_gradient():
    model, hs, sides = block_on_plate()
    rng = np.random.default_rng(4)
    u = 0.02 * H * rng.uniform(-1, 1, (model.n_nodes, 2))
    u[sides["bottom"], 1] -= np.linspace(0.0, 0.03 * H, len(sides["bottom"]))  # some nodes in, some deep
    dofs = [(i, k) for i in sides["bottom"] for k in range(2)]
    r, dg = hs.residual(u)
    assert dg[D.D_CONTACT_E] > 0
    g = fd_gradient(hs, u, dofs, eps=1e-7 * H)
    np.testing.assert_allclose([r[i, k] for i, k in dofs], -g, atol=1e-6 * np.abs(g).max())


def test_relaxation_refuses_to_run_with_the_prony_terms_on():
    """The relaxation's step kernel has no Prony terms compiled in (advance(viscous=False), for
    compile time): asked to relax with them on it would silently drop them, so it refuses."""
    model, h, _ = block_on_plate()
    h.dev.set_params(VISCO_MODE=1)
    with pytest.raises(RuntimeError, match="the Prony terms are on"):
        h.solve(np.zeros((model.n_nodes, 2)))
