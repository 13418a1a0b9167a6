"""Four-node plane-strain quads, LANES elements at a time: forces, energy and a stiffness bound.

Formulation (selective integration, "Q1P0"/mean dilatation): the laws of `tisim.materials`
are integrated at 2x2 Gauss points (the isochoric part of a split law, e.g. Mooney-Rivlin, or
the whole law, e.g. corotational); a split law's volumetric part K/2 (Jbar - 1)^2 uses the element's mean volume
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

Lanes: Taichi does not vectorise across loop iterations (docs/performance_tried.md), so the kernels
take LANES elements of one law at a time and every quantity is a LANES-vector, one element
per lane: independent work in every operation, which LLVM packs into SIMD instructions and
the CPU overlaps (the element costs 56 instead of 93 ns at 32,096 elements, one thread).
`device.lane_layout` groups the elements by law into blocks: lane_grad[b, g, a, j][ln] is
dN_a/dX_j at Gauss point g of the element in lane ln of block b, and so on. A block's spare
lanes repeat one of its elements (lane_elem = -1 - e): computed, never written.
"""

import taichi as ti
from taichi.lang import impl

from ..enums import VISCO_OFF, VISCO_STEP
from ..materials import LAWS
from .diag import P_BAD_ELEM, P_SE
from .params import I_ELEMS

LANES = 4

# each law's Gauss-point stress (H00, H01, H10, H11, J, p0, p1) -> P00, P01, P10, P11, W, by law id
LAW_STRESS = tuple(law.kernel() for law in LAWS)


def law_mask(law_ids) -> int:
    """The `laws` template argument of the solid kernels: bit k set for each law id k present
    (only their code is compiled in)."""
    mask = 0
    for k in law_ids:
        mask |= 1 << int(k)
    return mask


@ti.func
def _is_split(law, laws: ti.template()):
    """Whether law id `law` has the isochoric split (mean-dilatation volumetric part)."""
    split = False
    for k in ti.static(range(len(LAWS))):
        if ti.static((laws >> k) & 1 and LAWS[k].SPLIT):
            if law == k:
                split = True
    return split


@ti.func
def _splat(x):
    """x in every lane (the working precision: a vector type made at import would fix f32)."""
    return ti.Vector([x for _ in ti.static(range(LANES))], dt=float)


@ti.func
def n_solid_blocks(model: ti.template(), ctl: ti.template()):
    """Blocks of solid elements, none while the solids are switched off (iparams[I_ELEMS] 0)."""
    return ti.select(ctl.iparams[I_ELEMS] > 0, model.lane_elem.shape[0], 0)


@ti.func
def _lane_elements(b, lane_elem: ti.template()):
    """The element in each lane of block b (a spare lane's too), and whether the lane is real."""
    raw = [lane_elem[b, ln] for ln in ti.static(range(LANES))]
    return [ti.select(raw[ln] >= 0, raw[ln], -1 - raw[ln]) for ln in ti.static(range(LANES))], [
        raw[ln] >= 0 for ln in ti.static(range(LANES))
    ]


@ti.func
def _deltas(nodes: ti.template(), node_a: ti.template()):
    """node_a (f64 2-vectors) at corners 1..3 of one element less at corner 0, each node read once."""
    x0 = node_a[nodes[0]]
    return [node_a[nodes[a]] - x0 for a in ti.static(range(1, 4))]


@ti.func
def _lanes(deltas: ti.template(), a: ti.template(), i: ti.template()):
    """Component i of corner a's delta (`_deltas`) per lane, rounded to the working precision only
    now: node_u is always f64 and the difference is formed in f64, so f32 runs keep the
    element-scale resolution (sum of gradients is zero: the shift does not change F)."""
    return ti.Vector([ti.cast(deltas[ln][a - 1][i], float) for ln in ti.static(range(LANES))])


@ti.func
def _corners(
    elems: ti.template(),
    node_u: ti.template(),
    node_v: ti.template(),
    elem_nodes: ti.template(),
    beta,
    rayleigh: ti.template(),
):
    """Corner displacements U[a][i] relative to corner 0 (U[0] = 0), per lane, at u + beta v
    (`rayleigh`, compile time: the dynamic kernel variant; else beta = 0)."""
    nodes = [[elem_nodes[elems[ln], a] for a in ti.static(range(4))] for ln in ti.static(range(LANES))]
    du = [_deltas(nodes[ln], node_u) for ln in ti.static(range(LANES))]
    return [[_splat(0.0), _splat(0.0)]] + [
        [_corner_at(nodes, du, a, i, node_v, beta, rayleigh) for i in ti.static(range(2))]
        for a in ti.static(range(1, 4))
    ]


@ti.func
def _corner_at(
    nodes: ti.template(),
    du: ti.template(),
    a: ti.template(),
    i: ti.template(),
    node_v: ti.template(),
    beta,
    rayleigh: ti.template(),
):
    """U[a][i] per lane from the displacement deltas du, plus beta times the velocity's."""
    d = _lanes(du, a, i)
    if ti.static(rayleigh):
        if beta > 0.0:
            d += beta * _lanes([_deltas(nodes[ln], node_v) for ln in ti.static(range(LANES))], a, i)
    return d


@ti.func
def _viscous_stress(
    b, g, F: ti.template(), P: ti.template(), n_terms, mode, model: ti.template(), state: ti.template()
):
    """First Piola-Kirchhoff stress of the Prony terms, F sum_i Q_i (components 00, 01, 10, 11),
    for block b's lanes at Gauss point g; updates the history (VISCO_STEP) or starts it at rest
    with Q = 0 (VISCO_INIT). The history is in the lane layout (a LANES-vector per component), so
    it moves as whole vectors; a spare lane keeps a copy of its block's element."""
    inv_j = 1.0 / (F[0] * F[3] - F[1] * F[2])  # F^-1 = [[F11, -F01], [-F10, F00]] / J
    S00 = inv_j * (F[3] * P[0] - F[1] * P[2])
    S01 = inv_j * (F[3] * P[1] - F[1] * P[3])
    S10 = inv_j * (F[0] * P[2] - F[2] * P[0])
    S11 = inv_j * (F[0] * P[3] - F[2] * P[1])
    s = [S00, 0.5 * (S01 + S10), S11]
    ds = [s[k] - state.lane_visc_S[b, g, k] for k in ti.static(range(3))]
    q = [_splat(0.0), _splat(0.0), _splat(0.0)]
    for t in range(n_terms):
        a_t, b_t = model.visc_coeff[t][0], model.visc_coeff[t][1]
        for k in ti.static(range(3)):
            qk = _splat(0.0)
            if mode == VISCO_STEP:
                qk = a_t * state.lane_visc_Q[b, g, t, k] + b_t * ds[k]
            state.lane_visc_Q[b, g, t, k] = qk
            q[k] += qk
    for k in ti.static(range(3)):
        state.lane_visc_S[b, g, k] = s[k]
    return F[0] * q[0] + F[1] * q[1], F[0] * q[1] + F[1] * q[2], F[2] * q[0] + F[3] * q[1], F[2] * q[1] + F[3] * q[2]


@ti.func
def _law_stress(
    k: ti.template(),
    H: ti.template(),
    F: ti.template(),
    J,
    p0,
    p1,
    b,
    g,
    visc_terms,
    visc_mode,
    model: ti.template(),
    state: ti.template(),
    viscous: ti.template(),
):
    """Law k's Gauss-point stress P00, P01, P10, P11 and energy density W, with the Prony terms on a
    split law's isochoric stress when `viscous` is compiled in."""
    P00, P01, P10, P11, wg = LAW_STRESS[k](H[0][0], H[0][1], H[1][0], H[1][1], J, p0, p1)
    if ti.static(viscous and LAWS[k].SPLIT):
        if visc_mode != VISCO_OFF:
            v00, v01, v10, v11 = _viscous_stress(b, g, F, [P00, P01, P10, P11], visc_terms, visc_mode, model, state)
            P00 += v00
            P01 += v01
            P10 += v10
            P11 += v11
    return P00, P01, P10, P11, wg


@ti.func
def _gauss_point(
    b,
    g,
    U: ti.template(),
    f: ti.template(),
    law,
    p0,
    p1,
    model: ti.template(),
    state: ti.template(),
    visc_terms,
    visc_mode,
    viscous: ti.template(),
    laws: ti.template(),
):
    """Gauss point g of block b's elements: adds its internal force (a split law's isochoric
    part, another law's whole) to f[a][i]; returns its weighted energy and J. `laws` (compile time,
    `law_mask`): the laws whose code is compiled in."""
    grad = [[model.lane_grad[b, g, a, 0], model.lane_grad[b, g, a, 1]] for a in ti.static(range(4))]
    H = [[_splat(0.0), _splat(0.0)], [_splat(0.0), _splat(0.0)]]
    for a in ti.static(range(4)):
        for i in ti.static(range(2)):
            for j in ti.static(range(2)):
                H[i][j] += U[a][i] * grad[a][j]
    F = [1.0 + H[0][0], H[0][1], H[1][0], 1.0 + H[1][1]]
    J = F[0] * F[3] - F[1] * F[2]
    P00 = _splat(0.0)
    P01 = _splat(0.0)
    P10 = _splat(0.0)
    P11 = _splat(0.0)
    wg = _splat(0.0)
    single = ti.static(bin(laws).count("1") == 1)  # one law: no branch on the block's law
    for k in ti.static(range(len(LAWS))):
        if ti.static((laws >> k) & 1):
            if ti.static(single):
                P00, P01, P10, P11, wg = _law_stress(
                    k,
                    H,
                    F,
                    J,
                    p0,
                    p1,
                    b,
                    g,
                    visc_terms,
                    visc_mode,
                    model,
                    state,
                    viscous,
                )
            else:
                if law == k:
                    P00, P01, P10, P11, wg = _law_stress(
                        k, H, F, J, p0, p1, b, g, visc_terms, visc_mode, model, state,
                        viscous,
                    )  # fmt: skip
    # a Gauss point turned inside out contributes nothing (the element is reported bad)
    w = ti.select(J > 0.0, model.lane_weight[b, g], 0.0)
    for a in ti.static(range(4)):
        f[a][0] += w * (P00 * grad[a][0] + P01 * grad[a][1])
        f[a][1] += w * (P10 * grad[a][0] + P11 * grad[a][1])
    return w * wg, J


@ti.func
def _element_forces(
    b,
    U: ti.template(),
    f: ti.template(),
    law,
    model: ti.template(),
    state: ti.template(),
    visc_terms,
    visc_mode,
    viscous: ti.template(),
    laws: ti.template(),
):
    """Adds the internal force of block b's elements on their corners (f_int = dW/du) for corner
    displacements U to f[a][i]; returns their strain energy (J/m), smallest Gauss-point J and
    Jbar - 1. `viscous` (compile time) compiles the Prony terms in: the relaxation never needs
    them, and they are a third of the step kernel's compile time."""
    p0 = model.lane_params[b, 0]
    p1 = model.lane_params[b, 1]
    W = _splat(0.0)
    min_j = _splat(1e30)
    # the four Gauss points as a runtime loop over two unrolled pairs: two copies of the laws
    # in Taichi's IR instead of four (its optimisation passes grow faster than the code: kernel
    # compile time), and still two independent chains side by side for the CPU to overlap
    for pair in range(2):
        for half in ti.static(range(2)):
            wg, J = _gauss_point(
                b,
                2 * pair + half,
                U,
                f,
                law,
                p0,
                p1,
                model,
                state,
                visc_terms,
                visc_mode,
                viscous,
                laws,
            )
            W += wg
            min_j = ti.min(min_j, J)
    # mean dilatation: A - A0 exactly from the reference corners and U, dA/dx_a from the
    # current corners (shoelace)
    X = [[model.lane_dX[b, a, 0], model.lane_dX[b, a, 1]] for a in ti.static(range(4))]
    dA = _splat(0.0)
    for a in ti.static(range(4)):
        n = ti.static((a + 1) % 4)
        dA += 0.5 * (
            X[a][0] * U[n][1]
            + U[a][0] * X[n][1]
            + U[a][0] * U[n][1]
            - X[n][0] * U[a][1]
            - U[n][0] * X[a][1]
            - U[n][0] * U[a][1]
        )
    a0 = model.lane_area0[b]
    ev = dA / a0  # Jbar - 1 without cancellation
    if _is_split(law, laws):
        kev = model.lane_params[b, 2] * ev
        for a in ti.static(range(4)):
            n = ti.static((a + 1) % 4)
            p = ti.static((a + 3) % 4)
            f[a][0] += kev * 0.5 * ((X[n][1] + U[n][1]) - (X[p][1] + U[p][1]))
            f[a][1] += kev * 0.5 * ((X[p][0] + U[p][0]) - (X[n][0] + U[n][0]))
        W += 0.5 * a0 * kev * ev
    return W, min_j, ev


@ti.func
def solid_forces(
    block_lo,
    block_hi,
    part,
    model: ti.template(),
    state: ti.template(),
    work: ti.template(),
    ctl: ti.template(),
    beta,
    visc_terms,
    visc_mode,
    viscous: ti.template(),
    rayleigh: ti.template(),
    laws: ti.template(),
):
    """Internal forces of blocks block_lo..block_hi - 1 into their slots; their strain energy and
    an inverted element into the partial sums at ctl.diag[part + P_*] (the calling thread's).
    `viscous` and `rayleigh` (compile time) compile the Prony terms and the stiffness-
    proportional damping beta in (the dynamic kernel variants)."""
    energy = 0.0  # local sum, written to ctl.diag once
    for b in range(block_lo, block_hi):
        elems, real = _lane_elements(b, model.lane_elem)
        U = _corners(elems, state.node_u, state.node_v, model.elem_nodes, beta, rayleigh)
        f = [[_splat(0.0), _splat(0.0)] for _a in ti.static(range(4))]
        W, min_j, ev = _element_forces(
            b,
            U,
            f,
            model.block_model[b],
            model,
            state,
            visc_terms,
            visc_mode,
            viscous,
            laws,
        )
        jbar = 1.0 + ev
        bad = ti.min(min_j, jbar) <= 0.0
        bad_elem = 0  # the last bad lane's element + 1: lanes hold ascending elements
        for ln in ti.static(range(LANES)):
            # a spare lane computes its block's element again: writing it again changes nothing,
            # and the stores stay free of branches
            e = elems[ln]
            work.elem_J[e] = jbar[ln]
            bad_elem = ti.max(bad_elem, ti.select(bad[ln], e + 1, 0))
            energy += ti.select(real[ln], W[ln], 0.0)
            for a in ti.static(range(4)):
                work.slot_force[4 * e + a] = -ti.Vector([f[a][0][ln], f[a][1][ln]])
        if bad_elem > 0:
            ctl.diag[part + P_BAD_ELEM] = bad_elem
    ctl.diag[part + P_SE] += energy


@ti.func
def solid_stiffness_bound(
    n_block,
    model: ti.template(),
    state: ti.template(),
    work: ti.template(),
    laws: ti.template(),
):
    """Gershgorin bound of each node's stiffness row sum (N/m per unit depth): the absolute row
    sums of every element's tangent K_e = d f_e / d u_e at the current state, added over the
    elements (>= the row sums of the assembled tangent, by the triangle inequality). K_e is
    formed column by column from central differences of the element force (step 1e-6 of the
    element size in f64, 1e-3 in f32: truncation and round-off both far below the 1 % that
    matters for masses), so it is exact for every law the element force implements. K_e itself
    goes to work.elem_tangent[e, 2a + i, 2b + j] (for the coarse modes' masses, `tisim.coarse`)."""
    rel = ti.static(1e-3 if impl.get_runtime().default_fp == ti.f32 else 1e-6)
    ti.loop_config(serialize=True)
    for b in range(n_block):
        elems, real = _lane_elements(b, model.lane_elem)
        U = _corners(elems, state.node_u, state.node_u, model.elem_nodes, 0.0, False)
        h = rel * ti.sqrt(ti.abs(model.lane_area0[b]))
        row = ti.Matrix.zero(float, 8, LANES)  # row sums of |K_e|, row 2a + i
        for c in range(8):
            # one column of K_e: (f(U + h e_c) - f(U - h e_c)) / 2h, the two evaluations in one
            # loop so that the element force is compiled once
            col = ti.Matrix.zero(float, 8, LANES)
            for side in range(2):
                step = (1.0 - 2.0 * side) * h
                Up = [
                    [U[a][i] + ti.cast(c == 2 * a + i, float) * step for i in ti.static(range(2))]
                    for a in ti.static(range(4))
                ]
                f = [[_splat(0.0), _splat(0.0)] for _a in ti.static(range(4))]
                _element_forces(
                    b,
                    Up,
                    f,
                    model.block_model[b],
                    model,
                    state,
                    0,
                    VISCO_OFF,
                    False,
                    laws,
                )
                for a in ti.static(range(4)):
                    for i in ti.static(range(2)):
                        for ln in ti.static(range(LANES)):
                            col[2 * a + i, ln] += (1.0 - 2.0 * side) * f[a][i][ln]
            for r in ti.static(range(8)):
                for ln in ti.static(range(LANES)):
                    k = col[r, ln] / (2.0 * h[ln])
                    row[r, ln] += ti.abs(k)
                    if real[ln]:
                        work.elem_tangent[elems[ln], r, c] = k
        for ln in ti.static(range(LANES)):
            if real[ln]:
                for a in ti.static(range(4)):
                    work.node_stiffness[model.elem_nodes[elems[ln], a]] += ti.max(row[2 * a, ln], row[2 * a + 1, ln])
