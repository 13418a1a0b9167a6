"""The explicit step of tisim written as vectorised NumPy: the baseline a Python user would
otherwise write, used by tools/bench.py.

Same physics as `tisim.kernels.entry.advance` (f64, frictionless, no probe, no dynamics):
selective-integration Q4 solids (Mooney-Rivlin isochoric at 2x2 Gauss points plus mean
dilatation; corotational linear elasticity), membrane segments with the gas pressure load,
bending hinges with the symmetry ghosts, isentropic gas cells, penalty contact (plate,
symmetry wall, node-to-segment with smoothed normals) and the damped central-difference
update with the adaptive (Rayleigh-quotient) damping. Forces are scattered with
np.bincount. The contact candidates are searched every `search_interval` steps by a
brute-force distance matrix (without the kernel's hysteresis margin and membrane
self-contact); `forces` can
also take the kernel's candidates, which is how the benchmark checks that both give the
same residual.
"""

from __future__ import annotations

import numpy as np

from tisim.enums import FLAG_MEMBRANE, FLAG_PLATE, FLAG_SKIN, FLAG_WALL, GAS_ISENTROPIC, MIRROR_FIRST, MIRROR_LAST
from tisim.materials import LAWS


class NumpyStep:
    def __init__(self, model, penalty_delta: float, depth_max: float, search_radius: float, p_at: float, gamma: float):
        m = model
        self.m = m
        self.delta, self.depth_max, self.radius = penalty_delta, depth_max, search_radius
        self.p_at, self.gamma = p_at, gamma
        self.n = m.n_nodes
        self.law = m.material_model[m.elem_material]
        self.prm = m.material_params[m.elem_material]
        self.split = np.array([LAWS[k].SPLIT for k in self.law], bool)
        self.search_interval = 10
        self.candidate = -np.ones((len(m.slave_node), 2), np.int64)
        self.steps = 0
        self.omega2 = 0.0
        self.omega2_min = 0.0

    # ------------------------------------------------------------------ forces
    def _scatter(self, idx: np.ndarray, f: np.ndarray, r: np.ndarray) -> None:
        idx = idx.ravel()
        r[:, 0] += np.bincount(idx, f[..., 0].ravel(), self.n)
        r[:, 1] += np.bincount(idx, f[..., 1].ravel(), self.n)

    def solids(self, u: np.ndarray, r: np.ndarray) -> float:
        m = self.m
        en = m.elem_nodes
        U = u[en] - u[en[:, :1]]  # (E, 4, 2)
        H = np.einsum("eai,egaj->egij", U, m.elem_grad)  # (E, 4, 2, 2)
        F = H + np.eye(2)
        P = np.empty_like(F)
        W = np.empty(F.shape[:2])
        for i, law in enumerate(LAWS):
            sel = self.law == i
            if sel.any():
                P[sel], W[sel], _ = law.stress(H[sel], self.prm[sel, None, :])
        f = np.einsum("eg,egij,egaj->eai", m.elem_weight, P, m.elem_grad)
        energy = float(np.sum(m.elem_weight * W))
        # mean dilatation
        Xc = m.elem_dX + U
        nxt, prv = np.roll(np.arange(4), -1), np.roll(np.arange(4), 1)
        A = 0.5 * np.sum(Xc[:, :, 0] * Xc[:, nxt, 1] - Xc[:, nxt, 0] * Xc[:, :, 1], axis=1)
        dA = 0.5 * np.stack([Xc[:, nxt, 1] - Xc[:, prv, 1], Xc[:, prv, 0] - Xc[:, nxt, 0]], -1)
        ev = A / m.elem_area0 - 1.0
        kv = np.where(self.split, self.prm[:, 2], 0.0)
        f += (kv * ev)[:, None, None] * dA
        energy += float(np.sum(0.5 * m.elem_area0 * kv * ev * ev))
        self._scatter(en, -f, r)
        return energy

    def gas(self, x: np.ndarray, group_params: np.ndarray) -> np.ndarray:
        m = self.m
        p = np.zeros(m.n_cells)
        area = np.zeros(m.n_cells)
        for c, (s0, s1) in enumerate(m.cell_seg_range):
            xi = x[m.seg_nodes[s0:s1, 0]] - m.cell_origin[c]
            xj = x[m.seg_nodes[s0:s1, 1]] - m.cell_origin[c]
            area[c] = 0.5 * np.sum(xi[:, 0] * xj[:, 1] - xj[:, 0] * xi[:, 1])
        for c in range(m.n_cells):
            g = m.cell_group[c]
            prm = group_params[g]
            A = area[m.cell_group == g].sum()
            p[c] = prm[1] * (prm[2] / A) ** self.gamma - self.p_at if prm[0] == GAS_ISENTROPIC else prm[3]
        return p

    def membranes(self, x: np.ndarray, u: np.ndarray, pressure: np.ndarray, r: np.ndarray) -> float:
        m = self.m
        i, j = m.seg_nodes[:, 0], m.seg_nodes[:, 1]
        d = x[j] - x[i]
        length = np.linalg.norm(d, axis=1)
        l0, kt = m.seg_rest_length, m.seg_tension_coeff
        lam = length / l0
        tension = kt * (lam - lam**-3)
        e = d / length[:, None]
        dp = pressure[m.seg_cell]
        fp = 0.5 * dp[:, None] * np.stack([d[:, 1], -d[:, 0]], 1)
        f = np.stack([tension[:, None] * e + fp, -tension[:, None] * e + fp], 1)
        self._scatter(m.seg_nodes, f, r)
        energy = float(np.sum(0.5 * l0 * kt * (lam * lam + lam**-2 - 2.0)))
        if len(m.hinge_nodes):
            hn = m.hinge_nodes
            xa, xb, xc = x[hn[:, 0]].copy(), x[hn[:, 1]], x[hn[:, 2]].copy()
            first, last = m.hinge_mirror == MIRROR_FIRST, m.hinge_mirror == MIRROR_LAST
            xa[first] = xc[first] * [-1.0, 1.0]
            xc[last] = xa[last] * [-1.0, 1.0]
            e1, e2 = xb - xa, xc - xb
            theta = np.arctan2(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0], np.sum(e1 * e2, 1))
            ga = np.stack([-e1[:, 1], e1[:, 0]], 1) / np.sum(e1 * e1, 1)[:, None]
            gc = np.stack([-e2[:, 1], e2[:, 0]], 1) / np.sum(e2 * e2, 1)[:, None]
            kb = m.hinge_stiffness / m.hinge_rest[:, 1]
            moment = kb * (theta - m.hinge_rest[:, 0])
            fa, fc = -moment[:, None] * ga, -moment[:, None] * gc
            fb = -(fa + fc)
            fa[first] *= [-1.0, 1.0]
            fc[last] *= [-1.0, 1.0]
            self._scatter(hn, np.stack([fa, fb, fc], 1), r)
            energy += float(np.sum(0.5 * kb * (theta - m.hinge_rest[:, 0]) ** 2))
        return energy

    def _normal_force(self, k, depth):
        d = self.delta
        return np.where(depth < d, k * depth * depth / (2.0 * d), k * (depth - 0.5 * d))

    def search(self, x: np.ndarray) -> None:
        """Nearest skin segment (column 0) and membrane segment (column 1) within the radius."""
        m = self.m
        xs = x[m.slave_node]
        a, b = x[m.surf_seg_nodes[:, 0]], x[m.surf_seg_nodes[:, 1]]
        t = b - a
        rel = xs[:, None, :] - a[None]
        xi = np.clip(np.einsum("pqi,qi->pq", rel, t) / np.sum(t * t, 1), 0.0, 1.0)
        dist = np.linalg.norm(rel - xi[..., None] * t[None], axis=2)
        dist[m.slave_body[:, None] == m.surf_seg_body[None, :]] = np.inf  # no self-contact in this reference
        for col, (q0, q1, flag) in enumerate(((0, m.n_skin_seg, FLAG_SKIN), (m.n_skin_seg, len(a), FLAG_MEMBRANE))):
            if q1 <= q0:
                continue
            dd = dist[:, q0:q1]
            best = np.argmin(dd, 1)
            ok = (dd[np.arange(len(dd)), best] < self.radius) & ((m.slave_flags & flag) != 0)
            self.candidate[:, col] = np.where(ok, q0 + best, -1)

    def contact(self, x: np.ndarray, penalty: float, r: np.ndarray, candidate: np.ndarray) -> float:
        m = self.m
        k = penalty * m.slave_length
        off = m.slave_offset
        xs = x[m.slave_node]
        energy = 0.0
        d = self.delta
        for flag, gap, axis in ((FLAG_PLATE, xs[:, 1] - off, 1), (FLAG_WALL, xs[:, 0] - off, 0)):
            on = ((m.slave_flags & flag) != 0) & (gap < 0.0)
            depth = -gap[on]
            fn = self._normal_force(k[on], depth)
            r[m.slave_node[on], axis] += fn
            energy += float(
                np.sum(
                    np.where(
                        depth < d,
                        k[on] * depth**3 / (6 * d),
                        k[on] * (0.5 * depth**2 - 0.5 * d * depth + d * d / 6),
                    )
                )
            )
        # surface normals from the chain neighbours
        nb = m.slave_neighbors
        t = x[nb[:, 1]] - x[nb[:, 0]]
        normal = np.zeros((self.n, 2))
        normal[m.slave_node] = np.stack([t[:, 1], -t[:, 0]], 1) / np.linalg.norm(t, axis=1)[:, None]
        for col in range(2):
            q = candidate[:, col]
            use = q >= 0
            p_idx = np.flatnonzero(use)
            qq = q[use]
            sa, sb = m.surf_seg_nodes[qq, 0], m.surf_seg_nodes[qq, 1]
            xa, xb, xp = x[sa], x[sb], xs[use]
            tt = xb - xa
            xi = np.clip(np.sum((xp - xa) * tt, 1) / np.sum(tt * tt, 1), 0.0, 1.0)
            c = xa + xi[:, None] * tt
            nrm = (1.0 - xi)[:, None] * normal[sa] + xi[:, None] * normal[sb]
            nrm /= np.linalg.norm(nrm, axis=1)[:, None]
            self_c = m.surf_seg_body[qq] == m.slave_body[use]
            nrm[self_c] *= -1.0
            g = np.sum((xp - c) * nrm, 1) - off[use] - m.surf_seg_offset[qq]
            on = (g < 0.0) & (g > -self.depth_max)
            depth = -g[on]
            fn = self._normal_force(k[p_idx[on]], depth)
            f = fn[:, None] * nrm[on]
            w = xi[on][:, None]
            self._scatter(m.slave_node[p_idx[on]], f, r)
            self._scatter(sa[on], -(1.0 - w) * f, r)
            self._scatter(sb[on], -w * f, r)
        return energy

    def forces(self, u: np.ndarray, group_params: np.ndarray, penalty: float, candidate=None):
        """Residual r = f_ext - f_int (N, 2) and the strain energy."""
        x = self.m.node_X + u
        r = np.zeros((self.n, 2))
        e = self.solids(u, r)
        p = self.gas(x, group_params)
        e += self.membranes(x, u, p, r)
        self.contact(x, penalty, r, self.candidate if candidate is None else candidate)
        return r, e

    # ------------------------------------------------------------------ one step
    def step(self, u, v, r_prev, inv_mass, group_params, penalty, damp_max=1.9):
        """One damped central-difference step with dt = 1 (the relaxation's fictitious time)."""
        if self.steps % self.search_interval == 0:
            self.search(self.m.node_X + u)
        r, _ = self.forces(u, group_params, penalty)
        free = inv_mass > 0.0
        num = -np.sum(((r - r_prev) * v)[free])
        den = np.sum((v * v)[free] / inv_mass[free])
        if num > 0.0 and den > 0.0:
            est = num / den
            if self.omega2 <= 0.0:
                self.omega2 = self.omega2_min = est
            else:
                self.omega2 = min(self.omega2 * (est / self.omega2) ** 0.05, 4.0 * self.omega2_min)
                self.omega2_min = min(self.omega2_min, self.omega2)
        c = min(2.0 * np.sqrt(max(self.omega2, 0.0)), damp_max)
        start = 0.5 if self.steps == 0 else 1.0
        v_new = np.where(free, ((2.0 - c) * v + 2.0 * start * r * inv_mass) / (2.0 + c), 0.0)
        self.steps += 1
        return u + v_new, v_new, r
