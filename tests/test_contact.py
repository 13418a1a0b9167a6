"""Penalty contact with the rigid plate: force balance, closed-form compression, Coulomb sliding;
the nearest-segment search against a search over every segment."""

import numpy as np
import pytest

from conftest import SCENES, Harness, fd_gradient, solid_part
from test_elements import mooney_rivlin_P11
from tisim.kernels import diag as D
from tisim.kernels import params as P
from tisim.enums import FLAG_MEMBRANE, FLAG_SKIN
from tisim.kernels.contact import SEARCH_BOX
from block_mesh import block_boundary, block_mesh
from tisim.model import assemble, build_model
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
    """The relaxation's step kernel has no Prony terms compiled in (its `advance` variant, for
    compile time): asked to relax with them on it would silently drop them, so it refuses."""
    model, h, _ = block_on_plate()
    h.dev.set_params(VISCO_MODE=1)
    with pytest.raises(RuntimeError, match="the Prony terms are on"):
        h.solve(np.zeros((model.n_nodes, 2)))


def _nearest_segments(model, x_all, previous, radius, self_exclude):
    """Effective distances (m) of every surface segment per slave and search column, as the
    search rule defines them over all segments: distance to the segment, less the keep-margin for
    the slave's current candidate; inf where the column does not apply or the segment is too near
    along the slave's own membrane."""
    margin = 1e-3 * radius
    segs, n_skin = model.surf_seg_nodes, model.n_skin_seg
    a, b = x_all[segs[:, 0]], x_all[segs[:, 1]]
    t = b - a
    out = np.full((len(model.slave_node), 2, len(segs)), np.inf)
    for p, n in enumerate(model.slave_node):
        x = x_all[n]
        xi = np.clip(((x - a) * t).sum(1) / (t * t).sum(1), 0.0, 1.0)
        d = np.linalg.norm(x - (a + xi[:, None] * t), axis=1)
        for col, flag, cols in ((0, FLAG_SKIN, slice(0, n_skin)), (1, FLAG_MEMBRANE, slice(n_skin, len(segs)))):
            if not model.slave_flags[p] & flag:
                continue
            dc = d.copy()
            q = np.arange(len(segs))
            dc -= margin * (q == previous[p, col])
            if col == 1:
                body = model.slave_body[p]
                start, count, closed = model.body_chain[body]
                for e in (0, 1):
                    chain = np.abs((n - start) - (segs[:, e] - start))
                    if closed:
                        chain = np.minimum(chain, count - chain)
                    dc[(model.surf_seg_body == body) & (chain <= self_exclude)] = np.inf
            out[p, col, cols] = dc[cols]
    return out


def test_box_search_finds_what_a_search_over_every_segment_finds():
    """The kernel's search, which skips boxes of SEARCH_BOX segments, against the rule applied to
    every segment, on the single-bubble model with the finger pushed 1 mm into the bubble and every
    node displaced at random, from random current candidates: each slave's candidate is a nearest
    segment of its column (to round-off), -1 where none is within the search radius."""
    scene = load_scene(SCENES / "single_bubble.yaml")
    model = build_model(scene)
    assert len(model.surf_seg_nodes) > 8 * SEARCH_BOX  # enough boxes to skip
    h = Harness(model, scene)
    rng = np.random.default_rng(7)
    u = rng.normal(scale=0.2 * model.element_size, size=(model.n_nodes, 2))
    u[: model.n_finger_nodes, 1] -= 1e-3
    previous = rng.integers(-1, len(model.surf_seg_nodes), size=(len(model.slave_node), 2))
    h.dev.put("slave_candidate", previous)
    h.residual(u)  # its search runs (step counter 0)
    found = h.dev.get("slave_candidate").astype(np.int64)
    radius = h.dev.fparams[P.F_SEARCH_R]
    d = _nearest_segments(model, model.node_X + u, previous, radius, h.dev.iparams[P.I_SELF_EXCLUDE])
    n_found = 0
    for p in range(len(model.slave_node)):
        for col in (0, 1):
            best = d[p, col].min()
            if not np.isfinite(d[p, col]).any():
                assert found[p, col] == previous[p, col]  # column not searched
            elif best < radius * (1 - 1e-9):
                assert found[p, col] >= 0 and d[p, col, found[p, col]] <= best + 1e-12 * radius, (p, col)
                n_found += 1
            elif best > radius * (1 + 1e-9):
                assert found[p, col] == -1, (p, col)
    assert n_found > 50  # nontrivial: many slaves near a segment of each kind
