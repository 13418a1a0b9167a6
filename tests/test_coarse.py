"""Coarse modes of the dynamic relaxation (`tisim.coarse`): the hats, the augmented stiffness rows
their masses come from, the stability of the unit step with them, their contact share, and that
they change how fast the relaxation converges but not where it ends."""

import numpy as np
import pytest

from conftest import SCENES, Harness, block_model
from test_contact import H as H_PLATE
from test_contact import block_on_plate
from test_masses import LE, MR, deformed, fd_tangent, node_bound
from tisim.coarse import hat_modes
from tisim.device import node_mode_tables
from tisim.kernels import launch as L
from tisim.kernels import relaxation as R
from tisim.kernels import update as U
from tisim.kernels import params as P
from block_mesh import block_mesh
from tisim.model import build_model
from tisim.scene import load_scene

H = 1e-3


def layered_block(spacing: float, nx: int = 8, ny: int = 6):
    """A soft block (pulp-like Mooney-Rivlin) under a stiff top layer (skin-like, 30x the shear
    modulus) held at its bottom: its smooth modes are the slow ones of the fingertip."""
    X, quads = block_mesh(nx * H, ny * H, nx, ny, distortion=0.2, seed=5)
    layer = np.where(np.arange(len(quads)) // nx == ny - 1, 1, 0)
    fixed = np.zeros((len(X), 2), bool)
    fixed[X[:, 1] < 1e-9] = True
    scene = load_scene({"fingertip": None, "mesh": {"element_size": H}, "solver": {"coarse_spacing": spacing}})
    return Harness(block_model(X, quads, [MR, LE], H, layer=layer, fixed=fixed), scene=scene), X


def test_hats_are_a_partition_of_unity_on_the_free_fingertip_dofs():
    """Default scene: every free fingertip dof is moved by hats whose weights sum to 1 (bilinear
    interpolation of a constant), held dofs and bubble nodes by none."""
    m = build_model(load_scene(SCENES / "single_bubble.yaml"))
    modes = hat_modes(m, 4e-3)
    phi = modes.matrix(m.n_nodes)
    total = phi.sum(axis=1).reshape(-1, 2)
    free = ~m.node_fixed
    finger = np.arange(m.n_nodes) < m.n_finger_nodes
    assert np.all(phi >= 0.0)
    np.testing.assert_allclose(total[free & finger[:, None]], 1.0, atol=1e-12)
    assert np.all(total[~free] == 0.0) and np.all(total[~finger] == 0.0)
    assert 30 < modes.n_modes < 100  # 16 x 14 mm section on a 4 mm grid, x and y


def test_the_step_kernels_mode_tables_hold_the_same_phi_node_major_and_by_group():
    """`device.node_mode_tables`, what the step kernel reads: node-major (u += Phi dq, a gather per
    node, parallel without atomics) with each dof's modes ascending, so that it adds them in the
    order a scatter mode by mode would; by mode group (Phi^T r): every moved dof in exactly one
    group, ascending there, the group's modes those of its dofs, and each dof's group. A dof in
    more than NODE_MODES modes is refused."""
    m = build_model(load_scene(SCENES / "single_bubble.yaml"))
    modes = hat_modes(m, 4e-3)
    t = node_mode_tables(m.n_nodes, modes.entry_start, modes.entry_dof, modes.entry_weight)
    width = U.NODE_MODES
    node_mode = t["node_mode"].reshape(2 * m.n_nodes, width)
    node_weight = t["node_mode_weight"].reshape(2 * m.n_nodes, width)
    phi = np.zeros((2 * m.n_nodes, modes.n_modes))
    for s in range(width):
        has = node_mode[:, s] >= 0
        phi[np.flatnonzero(has), node_mode[has, s]] += node_weight[has, s]
    np.testing.assert_array_equal(phi, modes.matrix(m.n_nodes))
    used = node_mode >= 0
    assert np.all(used[:, :-1] | ~used[:, 1:])  # unused slots only after the used ones
    assert np.all((np.diff(node_mode, axis=1) > 0) | ~used[:, 1:])  # modes ascending
    assert used.sum(axis=1).max() == width  # the default grid fills the table somewhere
    group, group_dof = t["mode_group"], t["mode_group_dof"]
    assert group[0, 0] == 0 and group[-1, 0] == len(group_dof) and np.all(np.diff(group[:, 0]) > 0)
    np.testing.assert_array_equal(np.sort(group_dof), np.flatnonzero(used[:, 0]))  # each moved dof once
    phi_by_group = np.zeros_like(phi)
    for g in range(len(group) - 1):
        dofs = group_dof[group[g, 0] : group[g + 1, 0]]
        assert np.all(np.diff(dofs) > 0)
        np.testing.assert_array_equal(node_mode[dofs], np.broadcast_to(group[g, 1:], (len(dofs), width)))
        for s in np.flatnonzero(group[g, 1:] >= 0):
            phi_by_group[dofs, group[g, 1 + s]] += node_weight[dofs, s]
    np.testing.assert_array_equal(phi_by_group, phi)
    assert len(group) - 1 < 4 * modes.n_modes  # a few groups: the kernel's group loop is serial
    # each dof's group, through which the node update reads its modes' steps: the group that
    # lists the dof, -1 for a dof no mode moves; an unused slot has weight 0 (it adds 0)
    dof_group = t["node_mode_group"]
    expected = -np.ones(2 * m.n_nodes, np.int64)
    for g in range(len(group) - 1):
        expected[group_dof[group[g, 0] : group[g + 1, 0]]] = g
    np.testing.assert_array_equal(dof_group, expected)
    assert np.all(node_weight[~used] == 0.0)
    with pytest.raises(ValueError, match=f"node 0 component 1 is in more than {width} modes"):
        node_mode_tables(1, np.arange(width + 2), np.ones(width + 1, int), np.ones(width + 1))


def test_k_phi_is_the_directional_derivative_of_the_residual():
    """At a large deformation, K Phi assembled from the element tangents equals the central
    difference of the residual along each mode: the scatter to dofs, the dof order of K_e
    and the zeroed held rows are right."""
    h, X = layered_block(3 * H)
    u = deformed(X, 2) * 0.5
    node_bound(h, u)  # forms elem_tangent at u
    k_phi = h.relax.coarse.k_phi(h.dev.get("elem_tangent"))
    phi = h.relax.coarse.phi
    free = ~h.model.node_fixed.reshape(-1)
    eps = 1e-7 * H
    for j in range(phi.shape[1]):
        step = phi[:, j].reshape(-1, 2) * eps
        rp, _ = h.residual(u + step)
        rm, _ = h.residual(u - step)
        fd = -(rp - rm).reshape(-1) / (2 * eps) * free
        np.testing.assert_allclose(k_phi[:, j], fd, atol=1e-6 * np.abs(fd).max())


def test_augmented_masses_keep_the_unit_step_stable_and_lift_the_slow_modes():
    """Coarse single bubble pressed 1.8 mm (skin on membrane, base film on the plate): the
    augmented system [I Phi]^T K [I Phi], K the real tangent by finite differences (contact
    included), with the masses the solver sets (fine: bound + rows of K Phi + the contact rows
    of the augmented system; modes: their rows + their contact share), has lambda_max(M^-1 K) <= 4 / mass_safety,
    so the unit step stays stable; its lowest positive eigenvalue, the slowest motion the
    relaxation must remove, is raised at least 20x over the fine masses alone (measured 45x)."""
    import tisim

    coarse = ["mesh.element_size=0.8e-3", "loading.increments=5", "loading.max_displacement=1.8e-3"]
    scene = tisim.load_scene(SCENES / "single_bubble.yaml", coarse + ["solver.coarse_spacing=4e-3"])
    result = tisim.simulate(scene)
    assert result.converged
    h = Harness(result.model, scene=scene)
    u = result.frames_u[-1]
    free = ~h.model.node_fixed.reshape(-1)
    k = fd_tangent(h, u, 1e-9)
    k = 0.5 * (k + k.T)[np.ix_(free, free)]
    bound = node_bound(h, u)
    h.relax.update_masses()  # switches the modes on (MODES)
    n_modes = h.dev.iparams[P.I_MODES]
    assert n_modes == h.relax.coarse.phi.shape[1]
    h.dev.set_params(MODES=0)
    h.residual(u)
    c_fine = h.dev.get("node_contact_k")  # the contact rows without modes
    h.dev.set_params(MODES=n_modes)
    h.residual(u)
    c = h.dev.get("node_contact_k")  # and of the augmented system
    assert (c > 0).sum() > 10 and np.all(c >= c_fine) and np.any(c > c_fine)
    extra, mode_row = h.relax.coarse.rows(h.dev.get("elem_tangent"))
    safety = h.scene.solver.mass_safety
    phi = h.relax.coarse.phi
    mode_row = mode_row + np.abs(phi).T @ np.repeat(c, 2)
    phi = phi[free]

    def spectrum(inv_m, kk):
        s = np.sqrt(inv_m)
        lam = np.linalg.eigvalsh(s[:, None] * kk * s[None, :])
        return lam[-1], lam[lam > 1e-9 * lam[-1]][0]

    fine_max, fine_min = spectrum(np.repeat(4.0 / (safety * (bound + c_fine)), 2)[free], k)
    k_aug = np.block([[k, k @ phi], [phi.T @ k, phi.T @ k @ phi]])
    fine_aug = np.repeat(4.0 / (safety * (bound + extra + c)), 2)[free]
    aug_max, aug_min = spectrum(np.concatenate([fine_aug, 4.0 / (safety * mode_row)]), k_aug)
    assert fine_max <= 4.0 / safety and aug_max <= 4.0 / safety
    assert aug_min >= 20.0 * fine_min, (aug_min, fine_min)


def test_contact_share_joins_the_modes_that_move_contact_nodes():
    """Block pressed on the plate with modes on: each penetrating node's contact row in the
    augmented system is twice the plate's penalty eps l_s (its own row plus the coupling through
    the hats, which sum to 1 there); after one step every mode carries mass_safety / 4
    sum_i |Phi_ij| c_i more and each fine node in contact mass_safety / 4 c_i; before the step
    the masses are those of the augmented rows; the modes' residuals are Phi^T r."""
    model, _, sides = block_on_plate()
    scene = load_scene(
        {"fingertip": None, "mesh": {"element_size": H_PLATE}, "solver": {"coarse_spacing": 3 * H_PLATE}}
    )
    h = Harness(model, scene=scene)
    u = np.zeros((model.n_nodes, 2))
    bottom = sides["bottom"]
    u[bottom, 1] = -np.linspace(-0.01, 0.02, len(bottom)) * H_PLATE
    X = model.node_X
    u[:, 0] = 0.01 * H_PLATE * np.sin(X[:, 0] / H_PLATE + 2.0 * X[:, 1] / H_PLATE)  # a residual at every node
    h.set_u(u)
    h.relax.reset_motion()
    h.relax.update_masses()
    before = h.dev.get("mode_state")[:, R.MODE_INV_MASS]
    fine_before = h.dev.get("node_inv_mass")
    # the masses the solver set: fine nodes from the bound plus the rows of K Phi, modes from their rows
    extra, mode_row = h.relax.coarse.rows(h.dev.get("elem_tangent"))
    safety = scene.solver.mass_safety
    k = h.dev.get("node_stiffness") + extra
    np.testing.assert_allclose(fine_before, ~model.node_fixed * (4.0 / (safety * k))[:, None], rtol=1e-12)
    np.testing.assert_allclose(before, 4.0 / (safety * mode_row), rtol=1e-12)
    L.launch_advance(h.dev, 1)
    c = h.dev.get("node_contact_k")
    touching = np.zeros(model.n_nodes, bool)
    touching[bottom] = u[bottom, 1] < 0.0
    assert 2 < touching.sum() < len(bottom)
    slave_k = np.zeros(model.n_nodes)
    slave_k[model.slave_node] = h.dev.fparams[P.F_PENALTY] * model.slave_length
    np.testing.assert_allclose(c[touching], 2.0 * slave_k[touching], rtol=1e-12)
    assert np.all(c[~touching] == 0.0)
    contact_mass = safety / 4.0
    assert h.dev.fparams[P.F_CONTACT_MASS] == pytest.approx(contact_mass)
    phi = h.relax.coarse.phi
    need = contact_mass * (np.abs(phi).T @ np.repeat(c, 2))
    state = h.dev.get("mode_state")
    r = h.dev.get("node_r").ravel()
    np.testing.assert_allclose(
        state[:, R.MODE_G], phi.T @ r, rtol=1e-12, atol=1e-12 * (np.abs(phi.T) @ np.abs(r)).max()
    )
    np.testing.assert_allclose(state[:, R.MODE_C], np.abs(phi).T @ np.repeat(c, 2), rtol=1e-12)
    after = state[:, R.MODE_INV_MASS]
    np.testing.assert_allclose(1.0 / after, 1.0 / before + need, rtol=1e-12)
    assert np.any(need > 0) and np.any(need == 0)
    fine_after = h.dev.get("node_inv_mass")
    free = fine_before > 0
    expect = fine_before.copy()
    expect[free] = 1.0 / (1.0 / fine_before[free] + np.repeat(contact_mass * c, 2).reshape(-1, 2)[free])
    np.testing.assert_allclose(fine_after, expect, rtol=1e-12)


@pytest.mark.parametrize("friction", [0.0, 0.3])
def test_modes_change_the_pace_not_the_equilibrium(friction):
    """Coarse single bubble pressed 3 mm with and without modes: the same curve to the
    relaxation tolerance (2e-3 relative; measured below 1e-3), in fewer steps with modes."""
    import tisim

    base = ["mesh.element_size=0.8e-3", "loading.increments=5", f"contact.friction={friction}"]
    runs = {}
    for spacing in (0.0, 4e-3):
        scene = tisim.load_scene(SCENES / "single_bubble.yaml", base + [f"solver.coarse_spacing={spacing}"])
        runs[spacing] = tisim.simulate(scene)
        assert runs[spacing].converged
    f0, f1 = runs[0.0].force[1:], runs[4e-3].force[1:]
    np.testing.assert_allclose(f1, f0, rtol=2e-3)
    assert runs[4e-3].summary["total_steps"] < runs[0.0].summary["total_steps"]
