"""The damped central-difference update of the nodes, shared by both integrators.

Per free dof, with mass-proportional damping c, step dt and residual r = f_ext - f_int:
    v(n+1/2) = [(2 - c dt) v(n-1/2) + 2 dt r(n) / m] / (2 + c dt),   u(n+1) = u(n) + dt v(n+1/2)
(half a step first from rest: `start` 0.5). Held dofs (1/m = 0) do not move, or move with the
plate (seams) or the rigid bone vertically; their residual is the support reaction. The
relaxation's masses grow with the contact stiffness the nodes feel (node_contact_k) so the
step stays stable; its coarse modes add u += Phi dq.
"""

import taichi as ti

from . import diag as D
from ..enums import GROUP_BONE, GROUP_SUPPORT
from .params import F_CONTACT_MASS, F_DT, I_MODES

# modes per dof in the node-major tables, entry (2 i + c) NODE_MODES + s for component c of node i:
# the four hats of the dof's grid cell, one level (`device.node_mode_tables` checks it); a power
# of two, so that the kernels take the entry apart with shifts
NODE_MODES_LOG2 = 2
NODE_MODES = 1 << NODE_MODES_LOG2
# mode_group_state columns, NODE_MODES each (slot s: the group's s-th mode, `device.node_mode_tables`):
# the group's dofs' shares of Phi^T r and of the contact rows (`relaxation._mode_group_sums`), and the
# modes' coordinate change MODE_DU of the latest step (0 in an unused slot) for the node update
GROUP_G, GROUP_C, GROUP_DU = 0, NODE_MODES, 2 * NODE_MODES
N_GROUP_STATE = 3 * NODE_MODES


@ti.func
def nonfinite(x):
    """Whether x is inf or NaN: all its exponent bits set, a bit test (fast math may fold x != x)."""
    return ((ti.bit_cast(ti.cast(x, ti.f64), ti.u64) >> 52) & 0x7FF) == 0x7FF


@ti.func
def central_difference(
    node_lo,
    node_hi,
    part,
    start,
    plate_v,
    bone_v,
    model: ti.template(),
    state: ti.template(),
    work: ti.template(),
    ctl: ti.template(),
    moving_supports: ti.template(),
    modes: ti.template(),
):
    """The update of nodes node_lo..node_hi - 1 with the damping of this step (D_DAMP); their
    residual, kinetic and reaction sums into the partials at diag[part + P_*]. Compile time:
    `moving_supports` (dynamics) moves the held seams with the plate at plate_v and the bone at
    bone_v; `modes` (relaxation) adds the coarse modes' step."""
    diag = ti.static(ctl.diag)
    n_mode = ctl.iparams[I_MODES]
    dt = ctl.fparams[F_DT]
    contact_mass = ctl.fparams[F_CONTACT_MASS]
    cd = diag[D.D_DAMP] * dt
    inv_2_cd = 1.0 / (2.0 + cd)
    res2 = 0.0
    ke = 0.0
    ke_mid = 0.0
    ref2 = 0.0
    for i in range(node_lo, node_hi):
        im = state.node_inv_mass[i]
        need = contact_mass * work.node_contact_k[i]
        if need > state.node_contact_mass[i]:
            # relaxation: the node's mass takes its share of the contact stiffness it now feels
            # (masses only grow within an increment, so the step stays stable)
            for k in ti.static(range(2)):
                if im[k] > 0.0:
                    im[k] = 1.0 / (1.0 / im[k] + need - state.node_contact_mass[i])
            state.node_inv_mass[i] = im
            state.node_contact_mass[i] = need
        r = work.node_r[i]
        v = state.node_v[i]
        grp = model.node_group[i]
        for k in ti.static(range(2)):
            if im[k] > 0.0:
                v_old = v[k]
                v[k] = ((2.0 - cd) * v[k] + 2.0 * start * dt * r[k] * im[k]) * inv_2_cd
                res2 += r[k] * r[k]
                half_mv = 0.5 * v[k] / im[k]  # one division (their latency dominated the loop)
                ke += half_mv * v[k]
                ke_mid += half_mv * v_old
            else:
                v[k] = 0.0  # held, or moving with the plate (seams) or the rigid bone, vertically
                if ti.static(moving_supports and k == 1):
                    v[k] = ti.select(grp == GROUP_SUPPORT, plate_v, ti.select(grp == GROUP_BONE, bone_v, 0.0))
                diag[part + D.P_REACT + 2 * grp + k] += -r[k]
                ref2 += r[k] * r[k]
        u = state.node_u[i] + dt * v
        if ti.static(modes):
            if n_mode > 0:
                # u += Phi dq as a gather over the dof's modes, its group's (ascending: the sums a
                # scatter mode by mode would form, without atomics; an unused slot adds 0); a
                # runtime loop over them, one copy in Taichi's IR per component (compile time)
                for k in ti.static(range(2)):
                    grp_k = model.node_mode_group[2 * i + k]
                    if grp_k >= 0:
                        for s in range(NODE_MODES):
                            du = work.mode_group_state[grp_k, GROUP_DU + s]
                            u[k] += du * model.node_mode_weight[(2 * i + k) * NODE_MODES + s]
        # one test of the sum: a non-finite term makes it inf or NaN (finite terms do not overflow)
        if not nonfinite(u[0] + u[1] + ti.cast(r[0], ti.f64) + ti.cast(r[1], ti.f64)):
            state.node_v[i] = v
            state.node_u[i] = u
        elif diag[part + D.P_NONFINITE] == 0.0:
            diag[part + D.P_NONFINITE] = i + 1
        state.node_r_prev[i] = r
    diag[part + D.P_RES2] += res2
    diag[part + D.P_KE] += ke
    diag[part + D.P_KE_MID] += ke_mid
    diag[part + D.P_REF2] += ref2
