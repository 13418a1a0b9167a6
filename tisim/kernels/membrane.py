"""Bubble walls: hyperelastic line segments, bending hinges and the gas cavities.

Segment law (incompressible plane-strain Mooney-Rivlin, stretches lambda, 1/lambda, 1):
tension per unit depth T = k_T (lambda - lambda^-3) with k_T = 2 (c10 + c01) t0,
energy L0 k_T/2 (lambda^2 + lambda^-2 - 2). The wall is a solid in the study, so
the law is kept in compression too, and bending is carried by hinges with
E = D (theta - theta0)^2 / (2 lbar), D = E t0^3 / 12 (1 - nu^2) = mu t0^3 / 3.

Gas: the cell area is the shoelace sum over its segments (the outward-normal
reading of the study's Eq. 2, A = closed integral of x dy); the gauge pressure
dp acts on each segment as dp * (dy, -dx) split to its two nodes, which is
exactly dp * dA/dx, so the follower load is conservative and uses the area of
the same step (no lag).
"""

import taichi as ti

from ..enums import MIRROR_FIRST, MIRROR_LAST
from .diag import D_BAD_CELL, D_GAS_E, D_REF2, D_SE
from .nodes import node_x


@ti.func
def cell_areas(
    n_cell,
    model: ti.template(),
    state: ti.template(),
    work: ti.template(),
    ctl: ti.template(),
):
    for c in range(n_cell):
        o = ti.cast(model.cell_origin[c], ti.f64)
        s2 = ti.cast(0.0, ti.f64)
        for s in range(model.cell_seg_range[c, 0], model.cell_seg_range[c, 1]):
            xi = node_x(model, state, model.seg_nodes[s, 0]) - o
            xj = node_x(model, state, model.seg_nodes[s, 1]) - o
            s2 += xi[0] * xj[1] - xj[0] * xi[1]
        work.cell_area[c] = 0.5 * s2
        if s2 <= 0.0:
            ctl.diag[D_BAD_CELL] = c + 1


@ti.func
def gas_pressures(
    n_cell,
    model: ti.template(),
    work: ti.template(),
    ctl: ti.template(),
    p_at,
    gamma,
):
    """Gauge pressure of every cell from its group's total area (connected cells share it)."""
    for c in range(n_cell):
        g = model.cell_group[c]
        A = 0.0
        for k in range(n_cell):
            if model.cell_group[k] == g:
                A += work.cell_area[k]
        prm = model.group_params[g]
        dp = prm[3]
        if prm[0] > 0.5 and A > 0.0:
            dp = prm[1] * ti.pow(prm[2] / A, gamma) - p_at
        work.cell_pressure[c] = dp
        if model.cell_group[c] == c:  # group energy counted once, by its first cell
            e_gas = -dp * A
            if prm[0] > 0.5 and A > 0.0:
                # -int_{A_ref}^{A} (p - p_at) dA'
                e_gas = -(
                    prm[1]
                    * ti.pow(prm[2], gamma)
                    * (ti.pow(A, 1.0 - gamma) - ti.pow(prm[2], 1.0 - gamma))
                    / (1.0 - gamma)
                    - p_at * (A - prm[2])
                )
            ctl.diag[D_GAS_E] += e_gas


@ti.func
def _segment_stretch(model: ti.template(), state: ti.template(), i, j, l0):
    """Current segment vector, its length and lambda - 1, the last from the exact length change
    (L^2 - L0^2 = 2 d0.du + du.du): the wall is so stiff that rounding L itself to f32 would
    leave ~1e-3 N/m of force noise per node."""
    d0 = ti.cast(model.node_X[j] - model.node_X[i], float)
    du = ti.cast(state.node_u[j] - state.node_u[i], float)
    d = d0 + du
    length = d.norm()
    return d, length, (2.0 * d0.dot(du) + du.dot(du)) / ((length + l0) * l0)


@ti.func
def membrane_forces(
    n_seg,
    model: ti.template(),
    state: ti.template(),
    work: ti.template(),
    ctl: ti.template(),
    slot_base,
):
    for s in range(n_seg):
        i = model.seg_nodes[s, 0]
        j = model.seg_nodes[s, 1]
        d, length, lm1 = _segment_stretch(model, state, i, j, model.seg_rest_length[s])
        l0 = model.seg_rest_length[s]
        kt = model.seg_tension_coeff[s]
        lam = 1.0 + lm1
        tension = kt * lm1 * (lam + 1.0) * (lam * lam + 1.0) / (lam * lam * lam)  # k_T (lam - lam^-3)
        e = d / length
        dp = work.cell_pressure[model.seg_cell[s]]
        fp = 0.5 * dp * ti.Vector([d[1], -d[0]])
        work.slot_force[slot_base + 2 * s] = tension * e + fp
        work.slot_force[slot_base + 2 * s + 1] = -tension * e + fp
        ctl.diag[D_SE] += 0.5 * l0 * kt * (lam * lam + 1.0 / (lam * lam) - 2.0)
        ctl.diag[D_REF2] += 0.5 * (dp * length) ** 2


@ti.func
def _mirror(x):
    return ti.Vector([-x[0], x[1]])


@ti.func
def bending_forces(
    n_hinge,
    model: ti.template(),
    state: ti.template(),
    work: ti.template(),
    ctl: ti.template(),
    slot_base,
):
    """Discrete curvature energy at each hinge (a, b, c); with MIRROR_FIRST the first
    node is the mirror image of c across x = 0 (symmetry), with MIRROR_LAST the last
    is the mirror image of a; the ghost's force is mirrored back onto its source."""
    for h in range(n_hinge):
        xa = node_x(model, state, model.hinge_nodes[h, 0])
        xb = node_x(model, state, model.hinge_nodes[h, 1])
        xc = node_x(model, state, model.hinge_nodes[h, 2])
        mir = model.hinge_mirror[h]
        if mir == MIRROR_FIRST:
            xa = _mirror(xc)
        elif mir == MIRROR_LAST:
            xc = _mirror(xa)
        e1w = xb - xa  # f64: the bending moment is a small difference of angles
        e2w = xc - xb
        theta = ti.atan2(e1w[0] * e2w[1] - e1w[1] * e2w[0], e1w.dot(e2w))
        e1 = ti.cast(e1w, float)
        e2 = ti.cast(e2w, float)
        ga = ti.Vector([-e1[1], e1[0]]) / e1.norm_sqr()
        gc = ti.Vector([-e2[1], e2[0]]) / e2.norm_sqr()
        rest = model.hinge_rest[h]
        kb = model.hinge_stiffness[h] / rest[1]
        moment = ti.cast(kb * (theta - rest[0]), float)
        fa = -moment * ga
        fc = -moment * gc
        fb = -(fa + fc)
        if mir == MIRROR_FIRST:
            fa = _mirror(fa)
        elif mir == MIRROR_LAST:
            fc = _mirror(fc)
        work.slot_force[slot_base + 3 * h] = fa
        work.slot_force[slot_base + 3 * h + 1] = fb
        work.slot_force[slot_base + 3 * h + 2] = fc
        ctl.diag[D_SE] += 0.5 * kb * (theta - ti.cast(rest[0], ti.f64)) ** 2


@ti.func
def membrane_stiffness_bound(
    n_seg,
    n_hinge,
    model: ti.template(),
    state: ti.template(),
    work: ti.template(),
    p_at,
    gamma,
):
    ti.loop_config(serialize=True)
    for s in range(n_seg):
        i = model.seg_nodes[s, 0]
        j = model.seg_nodes[s, 1]
        d, length, lm1 = _segment_stretch(model, state, i, j, model.seg_rest_length[s])
        lam = 1.0 + lm1
        kt = model.seg_tension_coeff[s]
        axial = kt * (1.0 + 3.0 / lam**4) / model.seg_rest_length[s]
        geometric = ti.abs(kt * (lam - 1.0 / lam**3)) / length
        c = model.seg_cell[s]
        p_abs = work.cell_pressure[c] + p_at
        gas = gamma * ti.abs(p_abs) / ti.max(work.cell_area[c], 1e-30) * length * model.cell_perimeter[c] * 2.0
        k = 2.5 * (axial + geometric) + gas
        work.node_stiffness[i] += k
        work.node_stiffness[j] += k
    ti.loop_config(serialize=True)
    for h in range(n_hinge):
        # |dtheta/dx| is 1/l at the ends and 2/l in the middle (l ~ lbar near rest)
        lbar = model.hinge_rest[h][1]
        kb = model.hinge_stiffness[h] / lbar
        total = 8.0 / lbar
        work.node_stiffness[model.hinge_nodes[h, 0]] += kb / lbar * total
        work.node_stiffness[model.hinge_nodes[h, 1]] += 2.0 * kb / lbar * total
        work.node_stiffness[model.hinge_nodes[h, 2]] += kb / lbar * total
