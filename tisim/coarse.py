"""Coarse modes of the dynamic relaxation: a two-level additive preconditioner.

Diagonal (Gershgorin) masses make smooth motions slow: a motion spread over many elements
has a Rayleigh quotient ~(h / L)^2 of the largest one, and the relaxation needs ~1 / omega
steps per e-fold of it. The slow motions left in the fingertip are smooth (the pulp's shear
around the bone, `tools/slow_mode.py`). So the relaxation also moves coarse coordinates q:

    u = u_fine + Phi q,   Phi: bilinear hats on a square grid of spacing H over the fingertip,
                          one mode per hat and direction.

Both sets of coordinates take the same damped central-difference step on the augmented
system, whose stiffness is K_aug = [[K, K Phi], [Phi^T K, Phi^T K Phi]] and whose masses are
mass_safety / 4 times the absolute row sums of K_aug (Gershgorin, so the unit step stays
stable). Its nonzero eigenvalues are those of P K with P = M^-1 + Phi M_q^-1 Phi^T, the
additive two-level preconditioner: a smooth motion now has a Rayleigh quotient of order
one on the coarse grid, while the fine masses grow only by the rows of K Phi (the hats'
kinks). The equilibrium is unchanged: q only reparametrises the same displacements.

The hats cover every free fingertip dof, skin and nail included: the slow motions carry the
stiff shells along, and those are what the diagonal masses make heavy. Held dofs and the
bubbles have none. K Phi comes from the element tangents K_e that the stiffness bound already
forms (solids: membrane, bending and gas terms act on bubble dofs only). The contact penalty
couples to a mode through its surface nodes: `contact_forces` accumulates each node's contact
row of the augmented system, eps l_s |g_a| (|g|_1 + |g|_sigma) with |g|_sigma the part of g on
fingertip nodes (the hats sum to 1 at a dof: one level only), and the step kernel grows the
fine masses to mass_safety / 4 c_i and mode j's to mass_safety / 4 sum_i |Phi_ij| c_i as the
contacts act.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import Model

MIN_MODE_NODES = 4  # a hat over fewer free nodes is no coarser than the fine dofs themselves


@dataclass(frozen=True)
class CoarseModes:
    """Coarse modes as CSR entries: mode j moves dof entry_dof[k] (2 node + component) by
    entry_weight[k] for k in [entry_start[j], entry_start[j + 1])."""

    entry_start: np.ndarray  # (n_modes + 1,) int
    entry_dof: np.ndarray  # (n_entries,) int: 2 node + component (0 x, 1 y)
    entry_weight: np.ndarray  # (n_entries,) dimensionless hat value

    @property
    def n_modes(self) -> int:
        return len(self.entry_start) - 1

    def matrix(self, n_nodes: int) -> np.ndarray:
        """Phi as a dense (2 n_nodes, n_modes) array."""
        phi = np.zeros((2 * n_nodes, self.n_modes))
        mode = np.repeat(np.arange(self.n_modes), np.diff(self.entry_start))
        phi[self.entry_dof, mode] = self.entry_weight
        return phi


def hat_modes(model: Model, spacing: float) -> CoarseModes:
    """Bilinear hats of grid spacing `spacing` (m) over the fingertip's free dofs, one mode per
    hat and direction; hats over fewer than MIN_MODE_NODES nodes are left out."""
    n = model.n_finger_nodes
    X = model.node_X[:n]
    origin = X.min(axis=0)
    cells = np.floor((X - origin) / spacing).astype(np.int64)
    n_grid = cells.max(axis=0) + 2
    starts, dofs, weights = [0], [], []
    for gx in range(n_grid[0]):
        for gy in range(n_grid[1]):
            d = np.abs(X - (origin + spacing * np.array([gx, gy]))) / spacing
            w = np.clip(1.0 - d[:, 0], 0.0, None) * np.clip(1.0 - d[:, 1], 0.0, None)
            for comp in range(2):
                idx = np.flatnonzero((w > 0.0) & ~model.node_fixed[:n, comp])
                if len(idx) < MIN_MODE_NODES:
                    continue
                dofs.append(2 * idx + comp)
                weights.append(w[idx])
                starts.append(starts[-1] + len(idx))
    cat = (lambda a, dt: np.concatenate(a).astype(dt)) if dofs else (lambda a, dt: np.zeros(0, dt))
    return CoarseModes(np.array(starts, np.int64), cat(dofs, np.int64), cat(weights, float))


class CoarseMassBound:
    """Gershgorin rows of the augmented stiffness for one model and its modes, from the
    element tangents: `rows(elem_tangent)` gives (extra row sum per node, N/m: the max over
    its two dofs of sum_j |(K Phi)_ij|, row sum per mode, N/m: sum_i |(K Phi)_ij| +
    sum_k |(Phi^T K Phi)_jk|). Held dofs count in neither."""

    def __init__(self, model: Model, modes: CoarseModes):
        self.n_nodes = model.n_nodes
        self.n_modes = modes.n_modes
        self.modes = modes
        self.phi = modes.matrix(model.n_nodes)
        dofs = (2 * model.elem_nodes[:, :, None] + np.arange(2)).reshape(-1, 8)  # K_e index 2a + i
        self.elem_dofs = dofs
        # elements that touch a mode, and the scatter of their rows to dofs (sorted once)
        touched = np.flatnonzero(np.abs(self.phi[dofs]).sum(axis=(1, 2)) > 0.0)
        self.touched = touched
        flat = dofs[touched].ravel()
        self.order = np.argsort(flat, kind="stable")
        self.dof_sorted, self.dof_start = np.unique(flat[self.order], return_index=True)
        self.free = ~model.node_fixed.ravel()

    def k_phi(self, elem_tangent: np.ndarray) -> np.ndarray:
        """K Phi (2 n_nodes, n_modes), N/m per unit depth, from the element tangents (E, 8, 8);
        rows of held dofs zero."""
        phi = self.phi
        ke = elem_tangent[self.touched]
        k_phi_e = np.einsum("eij,ejm->eim", ke, phi[self.elem_dofs[self.touched]]).reshape(-1, phi.shape[1])
        k_phi = np.zeros_like(phi)
        k_phi[self.dof_sorted] = np.add.reduceat(k_phi_e[self.order], self.dof_start, axis=0)
        k_phi[~self.free] = 0.0
        return k_phi

    def rows(self, elem_tangent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k_phi = self.k_phi(elem_tangent)
        abs_k_phi = np.abs(k_phi)
        node_extra = abs_k_phi.sum(axis=1).reshape(self.n_nodes, 2).max(axis=1)
        # Phi^T K Phi over the modes' entries, not as a BLAS product: its result bits would
        # depend on the BLAS thread count, and so would the masses and the run (sweeps on
        # workers with other settings must give the same numbers)
        m = self.modes
        if self.n_modes == 0:
            return node_extra, np.zeros(0)
        phi_k_phi = np.add.reduceat(m.entry_weight[:, None] * k_phi[m.entry_dof], m.entry_start[:-1], axis=0)
        mode_row = abs_k_phi.sum(axis=0) + np.abs(phi_k_phi).sum(axis=1)
        return node_extra, mode_row
