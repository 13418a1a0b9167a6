"""Solid elements: forces are energy gradients, rigid motions are force free, homogeneous
states are exact (patch test), no spurious zero-energy modes, no volumetric locking."""

from pathlib import Path

import numpy as np
import pytest

from conftest import Harness, block_model, fd_gradient
from tisim.device import lane_layout
from tisim.kernels import diag as D
from tisim.kernels.solid import LANES
from block_mesh import annulus_sector_mesh, block_boundary, block_mesh

from tisim.materials import Ogden
from tisim.scene import LinearElastic, MooneyRivlin, load_scene

MR = MooneyRivlin(c10=20e3, c01=5e3, bulk_modulus=50 * 2 * 25e3)  # K / mu = 50
MR_STIFF_BULK = MooneyRivlin(c10=4e3, c01=1e3, bulk_modulus=500 * 10e3)  # K / mu = 500
LE = LinearElastic(youngs_modulus=2e6, poisson_ratio=0.3)
OG = Ogden(mu=50e3, alpha=7.0, bulk_modulus=50 * 50e3)  # K / mu = 50, a soft-tissue exponent
MATERIALS = {"mooney_rivlin": MR, "corotational": LE, "ogden": OG}
H = 1e-3


def tight_scene(h=H, **solver):
    return load_scene(
        {
            "fingertip": None,
            "mesh": {"element_size": h},
            "solver": {"tolerance": 1e-9, "kinetic_tolerance": 1e-14, "max_steps": 400000, **solver},
        }
    )


def rotation(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("name", MATERIALS)
def test_force_is_minus_energy_gradient(name):
    """Central differences of the element energy against the kernel forces, at a large,
    non-homogeneous deformation with rotation, on distorted elements."""
    X, quads = block_mesh(2 * H, 2 * H, 2, 2, distortion=0.25, seed=3)
    h = Harness(block_model(X, quads, [MATERIALS[name]], H))
    rng = np.random.default_rng(1)
    x = X @ rotation(0.6).T * 1.0
    u = x - X + 0.15 * H * rng.uniform(-1, 1, X.shape) + X @ np.array([[0.2, 0.1], [-0.05, -0.15]]).T
    r, _ = h.residual(u)
    dofs = [(i, k) for i in range(len(X)) for k in range(2)]
    g = fd_gradient(h, u, dofs, eps=1e-7 * H)
    r_flat = np.array([r[i, k] for i, k in dofs])
    scale = np.abs(g).max()
    assert scale > 1.0  # the state is genuinely loaded
    np.testing.assert_allclose(r_flat, -g, atol=2e-6 * scale)


@pytest.mark.parametrize("name", MATERIALS)
def test_rigid_motions_give_zero_force(name):
    X, quads = block_mesh(3 * H, 2 * H, 3, 2, distortion=0.2, seed=5)
    h = Harness(block_model(X, quads, [MATERIALS[name]], H))
    scale = MATERIALS[name].shear_modulus * H  # force of a unit strain on one element, N/m
    for theta, t in [(0.0, (1e-3, -2e-3)), (0.7, (0.0, 0.0)), (2.5, (3e-3, 1e-3))]:
        u = X @ rotation(theta).T + np.array(t) - X
        r, dg = h.residual(u)
        assert np.abs(r).max() < 1e-9 * scale
        assert abs(dg[D.D_SE]) < 1e-12 * scale * H


@pytest.mark.parametrize("name", MATERIALS)
def test_forces_rotate_with_the_body(name):
    """Objectivity: a superposed rotation Q turns every nodal force by Q."""
    X, quads = block_mesh(2 * H, H, 2, 1, distortion=0.2, seed=7)
    h = Harness(block_model(X, quads, [MATERIALS[name]], H))
    u = X @ np.array([[0.1, 0.05], [0.02, -0.12]]).T
    r1, _ = h.residual(u)
    Q = rotation(1.1)
    r2, _ = h.residual((X + u) @ Q.T - X)
    np.testing.assert_allclose(r2, r1 @ Q.T, atol=1e-9 * np.abs(r1).max())


def mooney_rivlin_P11(c10, c01, k, l1, l2):
    """Closed form dW/d lambda_1 for W(l1, l2, l3 = 1) of the compressible isochoric-split model."""
    J = l1 * l2
    i1, i2 = l1**2 + l2**2 + 1, (l1 * l2) ** 2 + l1**2 + l2**2
    di1 = J ** (-2 / 3) * (2 * l1 - 2 / 3 * i1 / l1)
    di2 = J ** (-4 / 3) * (2 * l1 * l2**2 + 2 * l1 - 4 / 3 * i2 / l1)
    return c10 * di1 + c01 * di2 + k * (J - 1) * l2


@pytest.mark.parametrize("l1,l2", [(1.3, 1.0), (0.7, 1.1), (1.5, 0.6), (1.0, 1.0)])
def test_mooney_rivlin_homogeneous_stretch_matches_closed_form(l1, l2):
    X, quads = block_mesh(H, H, 1, 1)
    h = Harness(block_model(X, quads, [MR], H))
    u = X * np.array([l1 - 1, l2 - 1])
    r, _ = h.residual(u)
    right = block_boundary(1, 1)["right"]
    P11 = -r[right, 0].sum() / H  # internal force on the right face per unit reference length
    expected = mooney_rivlin_P11(MR.c10, MR.c01, MR.bulk, l1, l2)
    assert P11 == pytest.approx(expected, rel=1e-10, abs=1e-9 * MR.shear_modulus)


@pytest.mark.parametrize("name", MATERIALS)
@pytest.mark.parametrize("distortion", [0.0, 0.3])
def test_no_zero_energy_modes(name, distortion):
    """The tangent stiffness of one element (finite differences of the forces) has exactly
    three zero eigenvalues, the rigid motions: no hourglass modes."""
    X, quads = block_mesh(H, H, 1, 1)
    if distortion:
        X = X + distortion * H * np.array([[0, 0], [0.3, 0.1], [-0.2, 0.4], [0.1, -0.3]])
    h = Harness(block_model(X, quads, [MATERIALS[name]], H))
    eps = 1e-8 * H
    K = np.zeros((8, 8))
    for j in range(8):
        up, um = np.zeros((4, 2)), np.zeros((4, 2))
        up.flat[j], um.flat[j] = eps, -eps
        K[:, j] = -(h.residual(up)[0] - h.residual(um)[0]).ravel() / (2 * eps)
    ev = np.linalg.eigvalsh(0.5 * (K + K.T))
    zero = np.abs(ev) < 1e-6 * ev.max()
    assert zero.sum() == 3
    assert ev[~zero].min() > 1e-3 * MATERIALS[name].shear_modulus  # hourglass modes carry ~mu stiffness


def _patch(cells: str):
    """Distorted 3x3 patch as quads, or as two triangles per quad run as collapsed quads
    (a, b, c, c), the way imported meshes carry triangles."""
    X, quads = block_mesh(3 * H, 3 * H, 3, 3, distortion=0.3, seed=11)
    if cells == "triangles":
        quads = np.concatenate([quads[:, [0, 1, 2, 2]], quads[:, [0, 2, 3, 3]]])
    return X, quads


@pytest.mark.parametrize("cells", ["quads", "triangles"])
@pytest.mark.parametrize("name", MATERIALS)
def test_patch_test_uniform_strain_is_exact(name, cells):
    """Boundary nodes on a homogeneous finite deformation: the interior nodes must relax onto
    the same homogeneous field (uniform strain exactly represented)."""
    X, quads = _patch(cells)
    bnd = block_boundary(3, 3)["outline"]
    fixed = np.zeros((len(X), 2), bool)
    fixed[bnd] = True
    A = np.array([[0.08, 0.03], [-0.02, -0.05]])
    exact = X @ A.T
    h = Harness(block_model(X, quads, [MATERIALS[name]], H, fixed=fixed), scene=tight_scene())
    start = np.where(fixed, exact, 0.0)
    stats, u = h.solve(start)
    assert stats.converged
    interior = np.setdiff1d(np.arange(len(X)), bnd)
    np.testing.assert_allclose(u[interior], exact[interior], atol=1e-6 * H)
    J = h.dev.get("elem_J")
    np.testing.assert_allclose(J, np.linalg.det(np.eye(2) + A), rtol=1e-6)


@pytest.mark.parametrize("name", MATERIALS)
def test_collapsed_quad_triangles_are_force_free_in_rigid_motion_and_conservative(name):
    """Triangles as collapsed quads: rigid motion force free, forces the energy gradient."""
    X, tris = _patch("triangles")
    free = Harness(block_model(X, tris, [MATERIALS[name]], H), scene=tight_scene())
    R = rotation(0.7)
    r, _ = free.residual(X @ R.T - X + np.array([2e-4, -1e-4]))
    assert np.abs(r).max() < 1e-9 * MATERIALS[name].shear_modulus * H
    u0 = (
        X @ (R @ np.array([[1.2, 0.1], [-0.05, 0.85]])).T
        - X
        + 0.1 * H * np.random.default_rng(3).uniform(-1, 1, X.shape)
    )
    dofs = [(i, k) for i in range(len(X)) for k in range(2)]
    g = fd_gradient(free, u0, dofs, eps=1e-7 * H)
    r, _ = free.residual(u0)
    np.testing.assert_allclose([r[i, k] for i, k in dofs], -g, atol=2e-6 * np.abs(g).max())


def lame_inner_reaction(a, b, mu, lam, ua):
    """Plane-strain Lame cylinder, inner radius displaced by ua, outer surface free:
    total radial force the inner support exerts on a quarter ring (N/m), and u(b)."""
    B = ua / (1 / a + mu * a / ((lam + mu) * b * b))
    A = mu * B / ((lam + mu) * b * b)
    sigma_a = 2 * mu * B * (1 / b**2 - 1 / a**2)
    return -sigma_a * a * np.pi / 2, A * b + B / b


def test_no_volumetric_locking_thick_cylinder_k_over_mu_500():
    """Quarter ring, K/mu = 500, coarse 4 x 8 mesh, small inner expansion: the radial reaction
    of the inner support and the outer displacement match the Lame solution within 2 % (a
    locking element is too stiff by a factor of several here; checked by integrating the
    volumetric term at the Gauss points)."""
    a, b = 5e-3, 10e-3
    X, quads, sets = annulus_sector_mesh(a, b, 4, 8)
    n = len(X)
    fixed = np.zeros((n, 2), bool)
    group = np.zeros(n, int)
    fixed[sets["start"], 1] = True  # y = 0: symmetry
    fixed[sets["end"], 0] = True  # x = 0: symmetry
    fixed[sets["inner"]] = True
    group[sets["inner"]] = D.GROUP_BONE
    ua = 1e-3 * a
    start = np.zeros((n, 2))
    xin = X[sets["inner"]]
    start[sets["inner"]] = ua * xin / np.linalg.norm(xin, axis=1, keepdims=True)
    mat = MR_STIFF_BULK
    model = block_model(X, quads, [mat], 1.25e-3, fixed=fixed, group=group)
    h = Harness(model, scene=tight_scene(h=1.25e-3))
    stats, u = h.solve(start)
    assert stats.converged
    mu, lam = mat.shear_modulus, mat.bulk - 2 * mat.shear_modulus / 3
    rx_exact, ub_exact = lame_inner_reaction(a, b, mu, lam, ua)
    e_r = xin / np.linalg.norm(xin, axis=1, keepdims=True)
    radial = -np.sum(h.dev.get("node_r")[sets["inner"]] * e_r)  # reaction = -residual at held dofs
    ub = np.linalg.norm(u[sets["outer"]], axis=1).mean()
    assert radial == pytest.approx(rx_exact, rel=0.02)
    assert ub == pytest.approx(ub_exact, rel=0.02)


def test_lane_blocks_hold_each_element_once_by_law_and_give_the_numpy_reference():
    """The kernels take LANES elements of one law at a time (`device.lane_layout`). On a 3 x 3
    block with a corotational top row (3 elements) over Mooney-Rivlin (6): every element is in
    exactly one real lane, of a block of its law; the spare lanes (2 + 1) repeat an element of
    their block; and at a large deformation the residual and energy equal the vectorised NumPy
    element of tools/numpy_step.py, element by element (a lane paired with another element's
    nodes, or a spare lane that wrote or counted, would show)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
    from numpy_step import NumpyStep

    X, quads = block_mesh(3 * H, 3 * H, 3, 3, distortion=0.25, seed=3)
    layer = np.where(np.arange(len(quads)) // 3 == 2, 1, 0)
    model = block_model(X, quads, [MR, LE], H, layer=layer)
    t = lane_layout(model)
    lane = t["lane_elem"]
    assert lane.shape[1] == LANES
    assert sorted(lane[lane >= 0]) == list(range(len(quads)))
    law = model.material_model[model.elem_material]
    blocks = np.where(lane >= 0, lane, -1 - lane)
    assert np.all(law[blocks] == t["block_model"][:, None])
    assert (lane < 0).sum() == 3
    for b, ln in zip(*np.nonzero(lane < 0)):
        assert -1 - lane[b, ln] in lane[b][lane[b] >= 0]  # a spare repeats a real lane of its block
    rng = np.random.default_rng(1)
    u = X @ rotation(0.6).T - X + 0.15 * H * rng.uniform(-1, 1, X.shape) + X @ np.array([[0.2, 0.1], [-0.05, -0.15]]).T
    r, dg = Harness(model).residual(u)
    r_ref = np.zeros_like(u)
    energy = NumpyStep(model, 0.0, 0.0, 0.0, 0.0, 1.4).solids(u, r_ref)
    scale = np.abs(r_ref).max()
    assert scale > 1.0
    np.testing.assert_allclose(r, r_ref, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(dg[D.D_SE], energy, rtol=1e-12)


@pytest.mark.parametrize("inverted", [[0], [3], [5], [1, 2], [4, 7]])
def test_an_inverted_element_is_reported_by_index(inverted):
    """D_BAD_ELEM names an element with J <= 0: of several in one lane block, the last. A 4 x 2
    block of 8 elements, two lane blocks of 4: element e is turned inside out by moving its
    corner 2 (opposite corner 0) past corner 0."""
    X, quads = block_mesh(4 * H, 2 * H, 4, 2)
    h = Harness(block_model(X, quads, [MR], H))
    u = np.zeros_like(X)
    for e in inverted:
        a, c = quads[e][0], quads[e][2]
        u[c] = 1.5 * (X[a] - X[c])
    _, dg = h.residual(u)
    assert dg[D.D_BAD_ELEM] == max(inverted) + 1
