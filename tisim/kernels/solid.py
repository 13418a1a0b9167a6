"""Four-node plane-strain quads: forces, energy and a stiffness bound.

Formulation (selective integration, "Q1P0"/mean dilatation): the isochoric
Mooney-Rivlin part and the whole corotational law are integrated at 2x2 Gauss
points; the volumetric part K/2 (Jbar - 1)^2 uses the element's mean volume
ratio Jbar = A / A0 (one constraint per element), so the element neither locks
for K/mu -> infinity nor has hourglass modes (the deviatoric part is fully
integrated). Each element writes the force it exerts on its four nodes into
`slot_force[4 e + a]`; nodes gather them (no atomics, deterministic).

Dynamics adds two rate effects. Stiffness-proportional Rayleigh damping beta K v
is applied as the internal force at u + beta v (first order in beta v, which is
far below the element size). Viscoelasticity: a Prony series on the isochoric
second Piola-Kirchhoff stress of Mooney-Rivlin elements (Simo 1987; Holzapfel,
Nonlinear Solid Mechanics, 2000, sec. 6.10): per term i and Gauss point,
    Q_i(n+1) = a_i Q_i(n) + b_i (S_iso(n+1) - S_iso(n)),
    a_i = exp(-dt / tau_i), b_i = g_i exp(-dt / (2 tau_i)),
and S = S_iso + sum_i Q_i, so g_i is the term's modulus relative to the long-term
(quasi-static) one. The in-plane block suffices in plane strain (S13 = S23 = 0).
"""

import taichi as ti
from taichi.lang import impl

from .constitutive import (
    MODEL_MOONEY_RIVLIN,
    corotational,
    inv_cbrt,
    mooney_rivlin_isochoric_at,
)
from .diag import D_BAD_ELEM, D_SE


@ti.func
def _element_displacements(e, node_u: ti.template(), elem_nodes: ti.template()):
    """Corner displacements relative to corner 0. node_u is always f64; the differences are
    formed in f64 and only then rounded to the working precision, so f32 runs keep the
    element-scale resolution (sum of gradients is zero: the shift does not change F)."""
    U = ti.Matrix.zero(float, 4, 2)
    u0 = node_u[elem_nodes[e, 0]]
    for a in ti.static(range(1, 4)):
        ua = ti.cast(node_u[elem_nodes[e, a]] - u0, float)
        U[a, 0] = ua[0]
        U[a, 1] = ua[1]
    return U


@ti.func
def _current_corners(e, U, elem_dX: ti.template()):
    """Corner positions relative to corner 0."""
    Xc = ti.Matrix.zero(float, 4, 2)
    for a in ti.static(range(4)):
        d = elem_dX[e, a]
        Xc[a, 0] = d[0] + U[a, 0]
        Xc[a, 1] = d[1] + U[a, 1]
    return Xc


@ti.func
def _area_and_gradient(Xc):
    """Shoelace area of the quad and dA/dx_a as a 4x2 matrix."""
    A = 0.0
    G = ti.Matrix.zero(float, 4, 2)
    for a in ti.static(range(4)):
        b = (a + 1) % 4
        p = (a + 3) % 4
        A += 0.5 * (Xc[a, 0] * Xc[b, 1] - Xc[b, 0] * Xc[a, 1])
        G[a, 0] = 0.5 * (Xc[b, 1] - Xc[p, 1])
        G[a, 1] = 0.5 * (Xc[p, 0] - Xc[b, 0])
    return A, G


@ti.func
def _area_change(e, U, elem_dX: ti.template()):
    """A - A0 of the quad from the reference corners and the corner displacements (exact)."""
    dA = 0.0
    for a in ti.static(range(4)):
        b = (a + 1) % 4
        X = elem_dX[e, a]
        Xb = elem_dX[e, b]
        dA += 0.5 * (
            X[0] * U[b, 1] + U[a, 0] * Xb[1] + U[a, 0] * U[b, 1] - Xb[0] * U[a, 1] - U[b, 0] * X[1] - U[b, 0] * U[a, 1]
        )
    return dA


@ti.func
def _gauss_H(e, g, U, elem_grad: ti.template()):
    """Displacement gradient du/dX at Gauss point g (F = I + H)."""
    H = ti.Matrix.zero(float, 2, 2)
    for a in ti.static(range(4)):
        gr = elem_grad[e, g, a]
        for i in ti.static(range(2)):
            for j in ti.static(range(2)):
                H[i, j] += U[a, i] * gr[j]
    return H


VISCO_OFF, VISCO_STEP, VISCO_INIT = 0, 1, 2


@ti.func
def _viscous_stress(
    e, g, F, P, n_terms, mode, elem_visc_S: ti.template(), elem_visc_Q: ti.template(), visc_coeff: ti.template()
):
    """First Piola-Kirchhoff stress of the Prony terms, F sum_i Q_i; updates the history
    (VISCO_STEP) or starts it at rest with Q = 0 (VISCO_INIT)."""
    S = F.inverse() @ P
    s = ti.Vector([S[0, 0], 0.5 * (S[0, 1] + S[1, 0]), S[1, 1]])
    ds = s - elem_visc_S[e, g]
    q_sum = ti.Vector.zero(float, 3)
    for t in range(n_terms):
        q = ti.Vector.zero(float, 3)
        if mode == VISCO_STEP:
            q = visc_coeff[t][0] * elem_visc_Q[e, g, t] + visc_coeff[t][1] * ds
        elem_visc_Q[e, g, t] = q
        q_sum += q
    elem_visc_S[e, g] = s
    Q = ti.Matrix([[q_sum[0], q_sum[1]], [q_sum[1], q_sum[2]]])
    return F @ Q


@ti.func
def _element_force(
    e,
    U,
    model,
    prm,
    elem_grad: ti.template(),
    elem_weight: ti.template(),
    elem_dX: ti.template(),
    elem_area0: ti.template(),
    visc_terms,
    visc_mode,
    elem_visc_S: ti.template(),
    elem_visc_Q: ti.template(),
    visc_coeff: ti.template(),
    viscous: ti.template(),
):
    """Internal force of element e on its corners (4x2, f_int = dW/du) for corner displacements U,
    its strain energy (J/m), the smallest Gauss-point J and the mean volume ratio Jbar. `viscous`
    (compile time) compiles the Prony terms in: the relaxation never needs them, and their four
    unrolled copies are a third of the step kernel's compile time."""
    f = ti.Matrix.zero(float, 4, 2)
    W = 0.0
    Hs = [_gauss_H(e, g, U, elem_grad) for g in ti.static(range(4))]
    Fs = [ti.Matrix.identity(float, 2) + Hs[g] for g in ti.static(range(4))]
    jv = ti.Vector([Fs[g].determinant() for g in ti.static(range(4))])
    min_j = ti.min(ti.min(jv[0], jv[1]), ti.min(jv[2], jv[3]))
    # the cube roots of the four Gauss points as one vector: four independent chains
    # (one after the other they are latency-bound, ~35 ns each)
    jm13 = inv_cbrt(ti.max(jv, 1e-3)) if model == MODEL_MOONEY_RIVLIN else ti.Vector.one(float, 4)
    for g in ti.static(range(4)):
        P = ti.Matrix.zero(float, 2, 2)
        wg = 0.0
        if jv[g] > 0.0:
            if model == MODEL_MOONEY_RIVLIN:
                P, wg = mooney_rivlin_isochoric_at(Fs[g], jv[g], jm13[g], prm[0], prm[1])
                if ti.static(viscous):
                    if visc_mode != VISCO_OFF:
                        P += _viscous_stress(
                            e, g, Fs[g], P, visc_terms, visc_mode, elem_visc_S, elem_visc_Q, visc_coeff
                        )
            else:
                P, wg = corotational(Hs[g], prm[0], prm[1])
        w = elem_weight[e, g]
        W += w * wg
        for a in ti.static(range(4)):
            gr = elem_grad[e, g, a]
            for i in ti.static(range(2)):
                f[a, i] += w * (P[i, 0] * gr[0] + P[i, 1] * gr[1])
    Xc = _current_corners(e, U, elem_dX)
    A, dA = _area_and_gradient(Xc)
    a0 = elem_area0[e]
    ev = _area_change(e, U, elem_dX) / a0  # Jbar - 1 without cancellation
    if model == MODEL_MOONEY_RIVLIN:
        k_bulk = prm[2]
        f += k_bulk * ev * dA
        W += 0.5 * a0 * k_bulk * ev * ev
    return f, W, min_j, 1.0 + ev


@ti.func
def solid_forces(
    n_elem,
    node_u: ti.template(),
    elem_nodes: ti.template(),
    elem_material: ti.template(),
    elem_grad: ti.template(),
    elem_weight: ti.template(),
    elem_dX: ti.template(),
    elem_area0: ti.template(),
    elem_J: ti.template(),
    material_model: ti.template(),
    material_params: ti.template(),
    slot_force: ti.template(),
    diag: ti.template(),
    node_v: ti.template(),
    beta,
    visc_terms,
    visc_mode,
    elem_visc_S: ti.template(),
    elem_visc_Q: ti.template(),
    visc_coeff: ti.template(),
    viscous: ti.template(),
):
    energy = 0.0  # local sum (a reduction), written to diag once
    for e in range(n_elem):
        U = _element_displacements(e, node_u, elem_nodes)
        if beta > 0.0:
            U += beta * _element_displacements(e, node_v, elem_nodes)
        m = elem_material[e]
        f, W, min_j, jbar = _element_force(
            e,
            U,
            material_model[m],
            material_params[m],
            elem_grad,
            elem_weight,
            elem_dX,
            elem_area0,
            visc_terms,
            visc_mode,
            elem_visc_S,
            elem_visc_Q,
            visc_coeff,
            viscous,
        )
        elem_J[e] = jbar
        if ti.min(min_j, jbar) <= 0.0:
            diag[D_BAD_ELEM] = e + 1
        energy += W
        for a in ti.static(range(4)):
            slot_force[4 * e + a] = -ti.Vector([f[a, 0], f[a, 1]])
    diag[D_SE] += energy


@ti.func
def solid_stiffness_bound(
    n_elem,
    node_u: ti.template(),
    elem_nodes: ti.template(),
    elem_material: ti.template(),
    elem_grad: ti.template(),
    elem_weight: ti.template(),
    elem_dX: ti.template(),
    elem_area0: ti.template(),
    material_model: ti.template(),
    material_params: ti.template(),
    elem_visc_S: ti.template(),
    elem_visc_Q: ti.template(),
    visc_coeff: ti.template(),
    node_stiffness: ti.template(),
    elem_tangent: ti.template(),
):
    """Gershgorin bound of each node's stiffness row sum (N/m per unit depth): the absolute row
    sums of every element's tangent K_e = d f_e / d u_e at the current state, added over the
    elements (>= the row sums of the assembled tangent, by the triangle inequality). K_e is
    formed column by column from central differences of the element force (step 1e-6 of the
    element size in f64, 1e-3 in f32: truncation and round-off both far below the 1 % that
    matters for masses), so it is exact for every law the element force implements. K_e itself
    goes to elem_tangent[e, 2a + i, 2b + j] (for the coarse modes' masses, `tisim.coarse`)."""
    rel = ti.static(1e-3 if impl.get_runtime().default_fp == ti.f32 else 1e-6)
    ti.loop_config(serialize=True)
    for e in range(n_elem):
        U = _element_displacements(e, node_u, elem_nodes)
        m = elem_material[e]
        model = material_model[m]
        prm = material_params[m]
        h = rel * ti.sqrt(ti.abs(elem_area0[e]))
        row = ti.Matrix.zero(float, 4, 2)
        for c in range(8):
            # one column of K_e: (f(U + h e_c) - f(U - h e_c)) / 2h, the two evaluations in one
            # loop so that the element force is compiled once
            col = ti.Matrix.zero(float, 4, 2)
            for side in range(2):
                sign = 1.0 - 2.0 * side
                dU = ti.Matrix.zero(float, 4, 2)
                for a in ti.static(range(4)):
                    for i in ti.static(range(2)):
                        if c == 2 * a + i:
                            dU[a, i] = sign * h
                f, _w, _j, _jb = _element_force(
                    e,
                    U + dU,
                    model,
                    prm,
                    elem_grad,
                    elem_weight,
                    elem_dX,
                    elem_area0,
                    0,
                    VISCO_OFF,
                    elem_visc_S,
                    elem_visc_Q,
                    visc_coeff,
                    False,
                )
                col += sign * f
            col /= 2.0 * h
            row += ti.abs(col)
            for a in ti.static(range(4)):
                for i in ti.static(range(2)):
                    elem_tangent[e, 2 * a + i, c] = col[a, i]
        for a in ti.static(range(4)):
            node_stiffness[elem_nodes[e, a]] += ti.max(row[a, 0], row[a, 1])
