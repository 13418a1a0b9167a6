"""Fictitious masses of the dynamic relaxation: the solid stiffness bound is the row sum of the
exact element tangent, the masses keep the unit step stable, and the contact penalty's share
joins a node's mass only as far as the node takes part in a contact."""

import numpy as np
import pytest

from conftest import SCENES, Harness, block_model
from test_contact import H as H_PLATE
from test_contact import block_on_plate
from tisim.kernels import launch as L
from tisim.kernels import params as P
from block_mesh import block_mesh
from tisim.scene import LinearElastic, MooneyRivlin
from tisim.solver import evaluate, stiffness_bound

MR = MooneyRivlin(c10=20e3, c01=5e3, bulk_modulus=50 * 2 * 25e3)  # K / mu = 50
LE = LinearElastic(youngs_modulus=2e6, poisson_ratio=0.3)
H = 1e-3


def fd_tangent(h: Harness, u: np.ndarray, eps: float) -> np.ndarray:
    """Tangent stiffness d f_int / d u (2N x 2N, N/m per unit depth) by central differences of the residual."""
    n = u.size
    k = np.zeros((n, n))
    for j in range(n):
        up, um = u.copy().reshape(-1), u.copy().reshape(-1)
        up[j] += eps
        um[j] -= eps
        rp, _ = h.residual(up.reshape(u.shape))
        rm, _ = h.residual(um.reshape(u.shape))
        k[:, j] = -(rp - rm).reshape(-1) / (2 * eps)
    return k


def deformed(X, seed):
    """A large, non-homogeneous deformation with rotation (stretch, shear, noise)."""
    rng = np.random.default_rng(seed)
    c, s = np.cos(0.5), np.sin(0.5)
    x = X @ np.array([[1.15, 0.2], [-0.1, 0.85]]).T @ np.array([[c, -s], [s, c]]).T
    return x - X + 0.08 * H * rng.uniform(-1, 1, X.shape)


def node_bound(h: Harness, u: np.ndarray) -> np.ndarray:
    h.set_u(u)
    evaluate(h.dev)
    stiffness_bound(h.dev)
    return h.dev.get("node_stiffness")


@pytest.mark.parametrize("material", [MR, LE], ids=["mooney_rivlin", "corotational"])
def test_one_element_bound_is_the_row_sum_of_its_exact_tangent(material):
    """One element: the assembled tangent is the element tangent, so the bound must equal its
    largest absolute row sum per node (to the finite-difference accuracy of both)."""
    X, quads = block_mesh(H, H, 1, 1, distortion=0.3, seed=2)
    h = Harness(block_model(X, quads, [material], H))
    u = deformed(X, 1)
    k = fd_tangent(h, u, 1e-7 * H)
    rows = np.abs(k).sum(axis=1).reshape(-1, 2).max(axis=1)
    np.testing.assert_allclose(node_bound(h, u), rows, rtol=1e-5)


def test_masses_keep_the_unit_step_stable_with_the_bound_nearly_tight():
    """Distorted two-material block at a large deformation: with m_i = mass_safety k_i / 4 the
    largest eigenvalue of M^-1 K stays below 4 / mass_safety (the unit step is stable), and the
    bound is within the triangle inequality of the assembled row sums: no looser than 2x."""
    X, quads = block_mesh(3 * H, 2 * H, 3, 2, distortion=0.25, seed=3)
    layer = np.array([0, 1, 0, 1, 0, 1])
    h = Harness(block_model(X, quads, [MR, LE], H, layer=layer))
    u = deformed(X, 4)
    k = fd_tangent(h, u, 1e-7 * H)
    k = 0.5 * (k + k.T)
    bound = node_bound(h, u)
    rows = np.abs(k).sum(axis=1).reshape(-1, 2).max(axis=1)
    assert np.all(bound >= rows * (1 - 1e-6))
    assert np.all(bound <= 2.0 * rows)
    safety = h.scene.solver.mass_safety
    inv_m = np.repeat(4.0 / (safety * bound), 2)
    lam = np.linalg.eigvalsh(np.sqrt(inv_m)[:, None] * k * np.sqrt(inv_m)[None, :])
    assert lam[-1] <= 4.0 / safety * (1 + 1e-6)
    assert lam[-1] >= 0.5 * 4.0 / safety  # tight: the old formula bound left lam_max near 2 / mass_safety


@pytest.mark.parametrize("friction", [0.0, 0.3])
def test_contact_mass_joins_only_the_nodes_in_contact(friction):
    """Block pressed on the plate so that part of its bottom penetrates: after one step exactly the
    penetrating nodes carry mass_safety x (contact stiffness) / 4 more, the plate's penalty eps l_s
    (twice that with friction's tangential spring); with CONTACT_MASS 0 (true dynamics, whose masses
    are real) no mass changes. Without coarse modes (their coupling: tests/test_coarse.py)."""
    model, hs, sides = block_on_plate(friction=friction, coarse_spacing=0.0)
    u = np.zeros((model.n_nodes, 2))
    bottom = sides["bottom"]
    u[bottom, 1] = -np.linspace(-0.01, 0.02, len(bottom)) * H_PLATE  # left end above, right end in
    touching = np.zeros(model.n_nodes, bool)
    touching[bottom] = u[bottom, 1] < 0.0
    assert 0 < touching.sum() < len(bottom)
    safety = hs.scene.solver.mass_safety
    k = np.zeros(model.n_nodes)
    k[model.slave_node] = hs.dev.fparams[P.F_PENALTY] * model.slave_length * (2.0 if friction else 1.0)
    for contact_mass in (safety / 4.0, 0.0):
        hs.set_u(u)
        hs.relax.reset_motion()
        hs.relax.update_masses()
        hs.dev.set_params(CONTACT_MASS=contact_mass)
        before = hs.dev.get("node_inv_mass")
        L.launch_advance(hs.dev, 1)
        after = hs.dev.get("node_inv_mass")
        free = before > 0
        expect = before.copy()
        expect[free] = 1.0 / (1.0 / before[free] + contact_mass * np.repeat(k, 2).reshape(-1, 2)[free])
        np.testing.assert_allclose(after[touching], expect[touching], rtol=1e-12)
        np.testing.assert_array_equal(after[~touching], before[~touching])
        if contact_mass:
            assert np.all(after[free & touching[:, None]] < before[free & touching[:, None]])
        else:
            np.testing.assert_array_equal(after, before)


@pytest.mark.parametrize("friction", [0.0, 0.3])
def test_contact_stiffness_rows_bound_the_skin_membrane_contact_tangent(friction):
    """The coarse single bubble pressed 3 mm (skin on membrane, both surfaces slaves of each other,
    the base film on the plate): the contact stiffness row sums the step accumulates (node_contact_k)
    must bound the absolute row sums of the contact part of the real tangent, i.e. the tangent
    with the penalty on minus the tangent with it off, by finite differences over every surface dof.
    The bound leaves out the normal-rotation terms (of order f_n / l, f_n = eps l p with the
    penetration p below 1 % of l), hence the 2 % allowance; it takes the full penalty where the
    smoothed onset's slope is eps l p / delta (measured: without friction the real rows are 12-15 % of it here;
    counting the slope instead gave no fewer steps, 34,250 against 33,000 on the default scene).
    Held nodes need no mass and are left out."""
    import tisim

    coarse = ["mesh.element_size=0.8e-3", "loading.increments=5", f"contact.friction={friction}"]
    scene = tisim.load_scene(SCENES / "single_bubble.yaml", coarse)
    result = tisim.simulate(scene)
    assert result.converged
    h = Harness(result.model, scene=scene)
    u = result.frames_u[-1]
    h.residual(u)
    bound = h.dev.get("node_contact_k")
    penalty = h.dev.fparams[P.F_PENALTY]
    rows = np.zeros(u.shape)
    eps = 1e-9
    for node in np.unique(result.model.slave_node):
        for k in range(2):
            col = []
            for p in (penalty, 0.0):
                h.dev.set_params(PENALTY=p)
                up, um = u.copy(), u.copy()
                up[node, k] += eps
                um[node, k] -= eps
                col.append((h.residual(up)[0] - h.residual(um)[0]) / (2 * eps))
            h.dev.set_params(PENALTY=penalty)
            rows += np.abs(col[0] - col[1])
    moving = ~result.model.node_fixed.all(axis=1)
    rows = rows.max(axis=1)[moving]
    bound = bound[moving]
    assert (rows > 0).sum() > 10  # skin-membrane and plate contacts are active
    assert np.all(bound >= 0.98 * rows), np.max(rows / np.maximum(bound, 1e-300))
