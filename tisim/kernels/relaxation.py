"""Dynamic relaxation: the integrator that takes a state to the quasi-static equilibrium.

The central-difference update (`update.central_difference`) with dt = 1 and fictitious masses
(the Gershgorin bound of the stiffness, grown with the contact stiffness as contacts act, so the
step stays stable) and, with adaptive damping (iparams[I_DAMPING] = DAMP_ADAPTIVE), c = 2 omega
with omega^2 the smoothed Rayleigh quotient of the current motion:
    r(n) - r(n-1) = -K v(n-1/2) dt,  so  omega^2 = -sum (dr . v) / (dt sum m v^2),
Underwood's choice that damps the slowest mode left critically. The coarse modes (`tisim.coarse`,
iparams[I_MODES] > 0) move with the same update in their coordinates q (residual Phi^T r, mass
from Phi^T M Phi), and the node update adds Phi dq to u.
"""

import taichi as ti

from . import diag as D
from .parallel import barrier, span
from .params import (
    DAMP_ADAPTIVE,
    DAMP_NONE,
    F_CONTACT_MASS,
    F_DAMP_FIXED,
    F_DAMP_MAX,
    F_DT,
    I_DAMPING,
    I_MODES,
    I_THREADS,
)
from .update import GROUP_C, GROUP_DU, GROUP_G, NODE_MODES, central_difference, nonfinite

# mode_state columns (coarse modes of the relaxation, `tisim.coarse`); MODE_DU: the mode's
# coordinate change dt q' of the latest step (0 where it did not move)
# MODE_C: the mode's contact row sum_i |Phi_ij| c_i of the latest step
MODE_V, MODE_R, MODE_G, MODE_INV_MASS, MODE_CONTACT_MASS, MODE_DU, MODE_C = 0, 1, 2, 3, 4, 5, 6
N_MODE_STATE = 7


@ti.func
def _n_mode_groups(n_mode, mode_group: ti.template()):
    return ti.select(n_mode > 0, mode_group.shape[0] - 1, 0)


@ti.func
def _mode_group_sums(grp_lo, grp_hi, model: ti.template(), work: ti.template()):
    """Mode groups grp_lo..grp_hi - 1 (`device.node_mode_tables`): each group's dofs summed into
    the shares of its four modes in Phi^T r (mode_group_state[grp, GROUP_G + s]) and in the contact
    rows (mode_group_state[grp, GROUP_C + s]). Each dof is read once and feeds its group's modes in
    registers; a mode-major pass read every dof once per mode, jumping between the nodes of each
    hat (18 against ~3 ns per element-step at 32k elements)."""
    for grp in range(grp_lo, grp_hi):
        g = ti.Vector.zero(float, NODE_MODES)
        c = ti.Vector.zero(float, NODE_MODES)
        for k in range(model.mode_group[grp, 0], model.mode_group[grp + 1, 0]):
            dof = model.mode_group_dof[k]
            r = work.node_r[dof >> 1][dof & 1]
            ck = work.node_contact_k[dof >> 1]
            for s in ti.static(range(NODE_MODES)):
                w = model.node_mode_weight[dof * NODE_MODES + s]
                g[s] += w * r
                c[s] += ti.abs(w) * ck
        for s in ti.static(range(NODE_MODES)):
            work.mode_group_state[grp, GROUP_G + s] = g[s]
            work.mode_group_state[grp, GROUP_C + s] = c[s]


@ti.func
def _mode_residuals(n_mode, model: ti.template(), state: ti.template(), work: ti.template(), contact_mass):
    """Thread 0, after `_mode_group_sums`: each coarse mode's residual Phi_j . r into MODE_G, the
    groups added in order (the same sums with any thread count), and its mass grown, as the fine
    masses are, to its share of the contact stiffness: the Gershgorin row of Phi_j^T K_c [I Phi]
    is at most sum_i |Phi_ij| c_i (MODE_C), with c_i the contact rows of node i in the augmented
    system that `contact_forces` accumulates (`contact_mass` holds mass_safety / 4)."""
    mode_state = ti.static(state.mode_state)
    for j in range(n_mode):
        mode_state[j][MODE_G] = 0.0
        mode_state[j][MODE_C] = 0.0
    for grp in range(_n_mode_groups(n_mode, model.mode_group)):
        for s in ti.static(range(NODE_MODES)):
            m = model.mode_group[grp, 1 + s]
            if m >= 0:
                mode_state[m][MODE_G] += work.mode_group_state[grp, GROUP_G + s]
                mode_state[m][MODE_C] += work.mode_group_state[grp, GROUP_C + s]
    for j in range(n_mode):
        st = mode_state[j]
        need = contact_mass * st[MODE_C]
        if need > st[MODE_CONTACT_MASS] and st[MODE_INV_MASS] > 0.0:
            st[MODE_INV_MASS] = 1.0 / (1.0 / st[MODE_INV_MASS] + need - st[MODE_CONTACT_MASS])
            st[MODE_CONTACT_MASS] = need
        mode_state[j] = st


@ti.func
def _mode_node(j, model: ti.template()):
    """A node that mode j moves (for the diagnostic of a non-finite mode coordinate)."""
    node = 0
    for grp in range(model.mode_group.shape[0] - 1):
        for s in ti.static(range(NODE_MODES)):
            if model.mode_group[grp, 1 + s] == j:
                node = model.mode_group_dof[model.mode_group[grp, 0]] >> 1
    return node


@ti.func
def _rayleigh_sums(node_lo, node_hi, part, state: ti.template(), work: ti.template(), ctl: ti.template()):
    """The nodes' share of the Rayleigh quotient (adaptive damping), nodes node_lo..node_hi - 1,
    into the partial sums at diag[part + P_RQ_*]."""
    dt = ctl.fparams[F_DT]
    if ctl.iparams[I_DAMPING] == DAMP_ADAPTIVE:
        rq_num = 0.0  # local sums, written to diag once
        rq_den = 0.0
        for i in range(node_lo, node_hi):
            im = state.node_inv_mass[i]
            dr = work.node_r[i] - state.node_r_prev[i]
            v = state.node_v[i]
            for k in ti.static(range(2)):
                if im[k] > 0.0:
                    rq_num += -dr[k] * v[k] / dt
                    rq_den += v[k] * v[k] / im[k]
        ctl.diag[part + D.P_RQ_NUM] = rq_num
        ctl.diag[part + D.P_RQ_DEN] = rq_den


@ti.func
def _damping_and_modes(start, model: ti.template(), state: ti.template(), work: ti.template(), ctl: ti.template()):
    """Thread 0: the damping coefficient (into D_DAMP) and the coarse modes' update (their kinetic
    sums into thread 0's partials, their coordinate changes by group into
    mode_group_state[:, GROUP_DU:]), from the partial sums of every thread."""
    diag = ti.static(ctl.diag)
    mode_state = ti.static(state.mode_state)
    n_thread = ctl.iparams[I_THREADS]
    n_mode = ctl.iparams[I_MODES]
    dt = ctl.fparams[F_DT]
    mode = ctl.iparams[I_DAMPING]
    if mode == DAMP_ADAPTIVE:
        # the Rayleigh quotient of the current motion; the motion left late in an increment is
        # the slowest mode, so c = 2 omega damps it critically (Underwood's idea, without
        # dividing by small per-dof velocities)
        rq_num = 0.0
        rq_den = 0.0
        for s in range(n_thread):
            rq_num += diag[D.DIAG_HEAD + s * D.N_PART + D.P_RQ_NUM]
            rq_den += diag[D.DIAG_HEAD + s * D.N_PART + D.P_RQ_DEN]
        for j in range(n_mode):
            # the coarse modes' share: the sum stays the quadratic form of the physical
            # velocity v + Phi q' (their residual is Phi^T r)
            st = mode_state[j]
            if st[MODE_INV_MASS] > 0.0:
                rq_num += -(st[MODE_G] - st[MODE_R]) * st[MODE_V] / dt
                rq_den += st[MODE_V] * st[MODE_V] / st[MODE_INV_MASS]
        diag[D.D_RQ_NUM] = rq_num
        diag[D.D_RQ_DEN] = rq_den
    c = ctl.fparams[F_DAMP_FIXED]
    if mode == DAMP_NONE:
        c = 0.0
    if mode == DAMP_ADAPTIVE:
        # The estimates are noisy (contact on/off; round-off, whose share grows like 1/|v| as the
        # motion dies out) while the lowest mode changes slowly: smooth them geometrically,
        # omega2 <- omega2 (est / omega2)^0.05, and within an increment never let omega2 rise
        # above 4x its lowest value so far (a new contact stiffens the slowest mode modestly;
        # noise alone would keep raising it and overdamp the slow mode).
        num = diag[D.D_RQ_NUM]
        den = diag[D.D_RQ_DEN]
        w2 = diag[D.D_OMEGA2]
        if num > 0.0 and den > 0.0:
            est = num / den
            if w2 <= 0.0:
                w2 = est
                diag[D.D_OMEGA2_MIN] = est
            else:
                w2 = ti.min(w2 * ti.pow(est / w2, 0.05), 4.0 * diag[D.D_OMEGA2_MIN])
                diag[D.D_OMEGA2_MIN] = ti.min(diag[D.D_OMEGA2_MIN], w2)
        diag[D.D_OMEGA2] = w2
        c = ti.min(2.0 * ti.sqrt(ti.max(w2, 0.0)), ctl.fparams[F_DAMP_MAX])
    diag[D.D_DAMP] = c
    cd = c * dt
    ke = 0.0
    ke_mid = 0.0
    for j in range(n_mode):
        # the same update for q; the node update adds Phi dq to u
        st = mode_state[j]
        st[MODE_DU] = 0.0
        im = st[MODE_INV_MASS]
        if im > 0.0:
            g = st[MODE_G]
            q_old = st[MODE_V]
            q = ((2.0 - cd) * q_old + 2.0 * start * dt * g * im) / (2.0 + cd)
            if nonfinite(q):
                diag[D.D_NONFINITE] = _mode_node(j, model) + 1
            else:
                ke += 0.5 * q * q / im
                ke_mid += 0.5 * q_old * q / im
                st[MODE_V] = q
                st[MODE_R] = g
                st[MODE_DU] = dt * q
        mode_state[j] = st
    for grp in range(_n_mode_groups(n_mode, model.mode_group)):
        for s in ti.static(range(NODE_MODES)):
            m = model.mode_group[grp, 1 + s]
            du = ti.select(m >= 0, mode_state[ti.max(m, 0)][MODE_DU], 0.0)
            work.mode_group_state[grp, GROUP_DU + s] = du
    diag[D.DIAG_HEAD + D.P_KE] += ke
    diag[D.DIAG_HEAD + D.P_KE_MID] += ke_mid


@ti.func
def update(
    t,
    n_thread,
    part,
    node_lo,
    node_hi,
    start,
    model: ti.template(),
    state: ti.template(),
    work: ti.template(),
    ctl: ti.template(),
):
    """Thread t's share of a relaxation step after the force evaluation: the coarse modes' sums
    and the Rayleigh quotient, then (thread 0) the damping and the modes' update, then the nodes."""
    grp_lo, grp_hi = span(_n_mode_groups(ctl.iparams[I_MODES], model.mode_group), t, n_thread)
    _mode_group_sums(grp_lo, grp_hi, model, work)
    _rayleigh_sums(node_lo, node_hi, part, state, work, ctl)
    barrier(n_thread, ctl.iparams, ctl.diag)
    if t == 0:
        _mode_residuals(ctl.iparams[I_MODES], model, state, work, ctl.fparams[F_CONTACT_MASS])
        _damping_and_modes(start, model, state, work, ctl)
    barrier(n_thread, ctl.iparams, ctl.diag)
    central_difference(node_lo, node_hi, part, start, 0.0, 0.0, model, state, work, ctl, False, True)
