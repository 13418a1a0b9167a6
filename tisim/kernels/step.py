"""The explicit step: forces of every part, gather to nodes, damped central-difference update.

Update (mass-proportional damping c, step dt, per free dof):
    v(n+1/2) = [(2 - c dt) v(n-1/2) + 2 dt r(n) / m] / (2 + c dt),   u(n+1) = u(n) + dt v(n+1/2)
with r = f_ext - f_int. In dynamic relaxation dt = 1 and m are fictitious
(Gershgorin bound of the stiffness, so the step is stable); c = 2 omega with
omega^2 the smoothed Rayleigh quotient of the current motion (see _update), the
adaptive choice of Underwood's dynamic relaxation. Fixed dofs have 1/m = 0;
their residual is the support reaction.

Dynamics (iparams[I_DYNAMIC] = 1): dt and m are real, c is the Rayleigh alpha,
the plate and the seams held on it follow the displacement table plate_motion
(entry k = steps - iparams[I_TABLE_START] is the plate position at the step's
time), and with I_BONE_RIGID the bone nodes move as one rigid body of inverse
mass F_BONE_INV_MASS pushed down by F_BONE_PUSH (both for the modelled part).

`advance` runs n_steps inside one kernel launch (launch overhead dominates small meshes)
on iparams[I_THREADS] CPU threads: each thread takes a slice of the element blocks, slaves
and nodes, and the threads meet at barriers between the phases of a step (`_step`). Sums
over elements and nodes are formed per thread and added in thread order, so a run is
bitwise reproducible for a given thread count (and differs from another count in the
round-off only). With iparams[I_MOVE] = 0 it only evaluates the residual, energies and
contact sums at the current state. `variant` (`kernels.variant`) says which code is compiled
in: friction, the probe, dynamics (else the coarse modes and the adaptive damping of the
relaxation), the Prony terms; `launch_advance` picks it from the parameter arrays.
"""

import numpy as np
import taichi as ti

from . import diag as D
from . import variant as V
from .parallel import THREAD_STRIDE, barrier, combine_partials, leave, span
from .params import (
    F_BETA,
    F_BONE_INV_MASS,
    F_BONE_PUSH,
    F_CONTACT_MASS,
    F_CONTACT_SMOOTH,
    F_DAMP_FIXED,
    F_DAMP_MAX,
    F_DEPTH_MAX,
    F_DT,
    F_GAMMA,
    F_MU,
    F_PENALTY,
    F_PROBE_R,
    F_PROBE_X,
    F_PROBE_Y,
    F_P_AT,
    F_SEARCH_R,
    I_BONE_RIGID,
    I_CELLS,
    I_DAMPING,
    I_DYNAMIC,
    I_ELEMS,
    I_FINGER_NODES,
    I_HINGES,
    I_MODES,
    I_MOVE,
    I_NODES,
    I_PROBE,
    I_SEARCH_INTERVAL,
    I_SEGMENT_NORMALS,
    I_SEGS,
    I_SELF_EXCLUDE,
    I_SKIN_SEGS,
    I_SLAVES,
    I_SLOT_HINGE,
    I_SLOT_SEG,
    I_SURF_SEGS,
    I_TABLE_START,
    I_THREADS,
    I_VISCO_MODE,
    I_VISCO_TERMS,
)
from .contact import contact_forces, contact_search, n_search_boxes, node_normals, search_boxes
from .membrane import bending_forces, cell_areas, gas_pressures, membrane_forces, membrane_stiffness_bound
from ..enums import GROUP_BONE, GROUP_SUPPORT, VISCO_INIT, VISCO_OFF
from .solid import solid_forces, solid_stiffness_bound

nd = ti.types.ndarray()

DAMP_NONE, DAMP_ADAPTIVE, DAMP_FIXED = 0, 1, 2
# mode_state columns (coarse modes of the relaxation, `tisim.coarse`); MODE_DU: the mode's
# coordinate change dt q' of the latest step (0 where it did not move)
# MODE_C: the mode's contact row sum_i |Phi_ij| c_i of the latest step
MODE_V, MODE_R, MODE_G, MODE_INV_MASS, MODE_CONTACT_MASS, MODE_DU, MODE_C = 0, 1, 2, 3, 4, 5, 6
N_MODE_STATE = 7
# modes per dof in the node-major tables, entry (2 i + c) NODE_MODES + s for component c of node i:
# the four hats of the dof's grid cell, one level (`device.node_mode_tables` checks it); a power
# of two, so that the kernels take the entry apart with shifts
NODE_MODES_LOG2 = 2
NODE_MODES = 1 << NODE_MODES_LOG2
# mode_group_state columns, NODE_MODES each (slot s: the group's s-th mode, `device.node_mode_tables`):
# the group's dofs' shares of Phi^T r and of the contact rows (`_mode_group_sums`), and the
# modes' coordinate change MODE_DU of the latest step (0 in an unused slot) for the node update
GROUP_G, GROUP_C, GROUP_DU = 0, NODE_MODES, 2 * NODE_MODES
N_GROUP_STATE = 3 * NODE_MODES


@ti.func
def _n_blocks(iparams: ti.template(), lane_elem: ti.template()):
    """Blocks of solid elements (`kernels.solid`), none while the solids are switched off (ELEMS 0)."""
    return ti.select(iparams[I_ELEMS] > 0, lane_elem.shape[0], 0)


@ti.func
def _nonfinite(x):
    """Whether x is inf or NaN: all its exponent bits set, a bit test (fast math may fold x != x)."""
    return ((ti.bit_cast(ti.cast(x, ti.f64), ti.u64) >> 52) & 0x7FF) == 0x7FF


@ti.func
def _reset_step_diag(diag: ti.template()):
    for k in range(D.DIAG_SIZE):
        keep = False
        for p in ti.static(D.PERSISTENT):
            if k == p:
                keep = True
        if not keep:
            diag[k] = 0.0


@ti.func
def _gather(
    node_lo,
    node_hi,
    node_slot_start: ti.template(),
    node_slot_index: ti.template(),
    slot_force: ti.template(),
    node_r: ti.template(),
    node_contact_k: ti.template(),
):
    for i in range(node_lo, node_hi):
        f = ti.Vector.zero(float, 2)
        for k in range(node_slot_start[i], node_slot_start[i + 1]):
            f += slot_force[node_slot_index[k]]
        node_r[i] = f
        node_contact_k[i] = 0.0  # the contact loop, which follows, adds this step's contact stiffness


@ti.func
def _n_mode_groups(n_mode, mode_group: ti.template()):
    return ti.select(n_mode > 0, mode_group.shape[0] - 1, 0)


@ti.func
def _mode_group_sums(
    grp_lo,
    grp_hi,
    mode_group: ti.template(),
    mode_group_dof: ti.template(),
    mode_group_state: ti.template(),
    node_mode_weight: ti.template(),
    node_r: ti.template(),
    node_contact_k: ti.template(),
):
    """Mode groups grp_lo..grp_hi - 1 (`device.node_mode_tables`): each group's dofs summed into
    the shares of its four modes in Phi^T r (mode_group_state[grp, GROUP_G + s]) and in the contact
    rows (mode_group_state[grp, GROUP_C + s]). Each dof is read once and feeds its group's modes in
    registers; a mode-major pass read every dof once per mode, jumping between the nodes of each
    hat (18 against ~3 ns per element-step at 32k elements)."""
    for grp in range(grp_lo, grp_hi):
        g = ti.Vector.zero(float, NODE_MODES)
        c = ti.Vector.zero(float, NODE_MODES)
        for k in range(mode_group[grp, 0], mode_group[grp + 1, 0]):
            dof = mode_group_dof[k]
            r = node_r[dof >> 1][dof & 1]
            ck = node_contact_k[dof >> 1]
            for s in ti.static(range(NODE_MODES)):
                w = node_mode_weight[dof * NODE_MODES + s]
                g[s] += w * r
                c[s] += ti.abs(w) * ck
        for s in ti.static(range(NODE_MODES)):
            mode_group_state[grp, GROUP_G + s] = g[s]
            mode_group_state[grp, GROUP_C + s] = c[s]


@ti.func
def _mode_residuals(
    n_mode,
    mode_group: ti.template(),
    mode_group_state: ti.template(),
    mode_state: ti.template(),
    contact_mass,
):
    """Thread 0, after `_mode_group_sums`: each coarse mode's residual Phi_j . r into MODE_G, the
    groups added in order (the same sums with any thread count), and its mass grown, as the fine
    masses are, to its share of the contact stiffness: the Gershgorin row of Phi_j^T K_c [I Phi]
    is at most sum_i |Phi_ij| c_i (MODE_C), with c_i the contact rows of node i in the augmented
    system that `contact_forces` accumulates (`contact_mass` holds mass_safety / 4)."""
    for j in range(n_mode):
        mode_state[j][MODE_G] = 0.0
        mode_state[j][MODE_C] = 0.0
    for grp in range(_n_mode_groups(n_mode, mode_group)):
        for s in ti.static(range(NODE_MODES)):
            m = mode_group[grp, 1 + s]
            if m >= 0:
                mode_state[m][MODE_G] += mode_group_state[grp, GROUP_G + s]
                mode_state[m][MODE_C] += mode_group_state[grp, GROUP_C + s]
    for j in range(n_mode):
        st = mode_state[j]
        need = contact_mass * st[MODE_C]
        if need > st[MODE_CONTACT_MASS] and st[MODE_INV_MASS] > 0.0:
            st[MODE_INV_MASS] = 1.0 / (1.0 / st[MODE_INV_MASS] + need - st[MODE_CONTACT_MASS])
            st[MODE_CONTACT_MASS] = need
        mode_state[j] = st


@ti.func
def _mode_node(j, mode_group: ti.template(), mode_group_dof: ti.template()):
    """A node that mode j moves (for the diagnostic of a non-finite mode coordinate)."""
    node = 0
    for grp in range(mode_group.shape[0] - 1):
        for s in ti.static(range(NODE_MODES)):
            if mode_group[grp, 1 + s] == j:
                node = mode_group_dof[mode_group[grp, 0]] >> 1
    return node


@ti.func
def _node_sums(
    node_lo,
    node_hi,
    part,
    node_v: ti.template(),
    node_r: ti.template(),
    node_r_prev: ti.template(),
    node_inv_mass: ti.template(),
    node_group: ti.template(),
    fparams: ti.template(),
    iparams: ti.template(),
    diag: ti.template(),
    dynamic: ti.template(),
):
    """The nodes' share of the Rayleigh quotient (adaptive damping, relaxation) and of the force
    on the rigid bone (dynamics), nodes node_lo..node_hi - 1, into the partial sums at
    diag[part + P_*]. r(n) - r(n-1) = -K v(n-1/2) dt, so omega^2 = -sum (dr . v) / (dt sum m v^2)."""
    dt = fparams[F_DT]
    if ti.static(not dynamic):
        if iparams[I_DAMPING] == DAMP_ADAPTIVE:
            rq_num = 0.0  # local sums, written to diag once
            rq_den = 0.0
            for i in range(node_lo, node_hi):
                im = node_inv_mass[i]
                dr = node_r[i] - node_r_prev[i]
                v = node_v[i]
                for k in ti.static(range(2)):
                    if im[k] > 0.0:
                        rq_num += -dr[k] * v[k] / dt
                        rq_den += v[k] * v[k] / im[k]
            diag[part + D.P_RQ_NUM] = rq_num
            diag[part + D.P_RQ_DEN] = rq_den
    if ti.static(dynamic):
        if iparams[I_BONE_RIGID] != 0:
            fy = 0.0
            for i in range(node_lo, node_hi):
                if node_group[i] == GROUP_BONE:
                    fy += node_r[i][1]
            diag[part + D.P_BONE_FY] = fy


@ti.func
def _damping_and_modes(
    start,
    mode_group: ti.template(),
    mode_group_dof: ti.template(),
    mode_group_state: ti.template(),
    mode_state: ti.template(),
    fparams: ti.template(),
    iparams: ti.template(),
    diag: ti.template(),
    dynamic: ti.template(),
):
    """Thread 0: the damping coefficient (into D_DAMP), the rigid bone's velocity (D_BONE_V,
    dynamics) and the coarse modes' update (relaxation; their kinetic sums into thread 0's
    partials, their coordinate changes by group into mode_group_state[:, GROUP_DU:]), from the
    partial sums of every thread."""
    n_thread = iparams[I_THREADS]
    n_mode = iparams[I_MODES]
    dt = fparams[F_DT]
    mode = iparams[I_DAMPING]
    if ti.static(not dynamic):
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
    c = fparams[F_DAMP_FIXED]
    if mode == DAMP_NONE:
        c = 0.0
    if ti.static(not dynamic):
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
            c = ti.min(2.0 * ti.sqrt(ti.max(w2, 0.0)), fparams[F_DAMP_MAX])
    diag[D.D_DAMP] = c
    cd = c * dt
    if ti.static(dynamic):
        if iparams[I_BONE_RIGID] != 0:
            # the bone's equation of motion: M a = (force of the tissue on the bone) - push
            fy = 0.0
            for s in range(n_thread):
                fy += diag[D.DIAG_HEAD + s * D.N_PART + D.P_BONE_FY]
            im_b = fparams[F_BONE_INV_MASS]
            bone_v = ((2.0 - cd) * diag[D.D_BONE_V] + 2.0 * start * dt * (fy - fparams[F_BONE_PUSH]) * im_b) / (
                2.0 + cd
            )
            diag[D.D_BONE_V] = bone_v
            diag[D.D_BONE_U] += dt * bone_v
    ke = 0.0
    ke_mid = 0.0
    if ti.static(not dynamic):
        for j in range(n_mode):
            # coarse modes (relaxation only): the same update for q; the node update adds Phi dq to u
            st = mode_state[j]
            st[MODE_DU] = 0.0
            im = st[MODE_INV_MASS]
            if im > 0.0:
                g = st[MODE_G]
                q_old = st[MODE_V]
                q = ((2.0 - cd) * q_old + 2.0 * start * dt * g * im) / (2.0 + cd)
                if _nonfinite(q):
                    diag[D.D_NONFINITE] = _mode_node(j, mode_group, mode_group_dof) + 1
                else:
                    ke += 0.5 * q * q / im
                    ke_mid += 0.5 * q_old * q / im
                    st[MODE_V] = q
                    st[MODE_R] = g
                    st[MODE_DU] = dt * q
            mode_state[j] = st
        for grp in range(_n_mode_groups(n_mode, mode_group)):
            for s in ti.static(range(NODE_MODES)):
                m = mode_group[grp, 1 + s]
                du = ti.select(m >= 0, mode_state[ti.max(m, 0)][MODE_DU], 0.0)
                mode_group_state[grp, GROUP_DU + s] = du
    diag[D.DIAG_HEAD + D.P_KE] += ke
    diag[D.DIAG_HEAD + D.P_KE_MID] += ke_mid


@ti.func
def _update_nodes(
    node_lo,
    node_hi,
    part,
    start,
    node_u: ti.template(),
    node_v: ti.template(),
    node_r: ti.template(),
    node_r_prev: ti.template(),
    node_inv_mass: ti.template(),
    node_contact_k: ti.template(),
    node_contact_mass: ti.template(),
    node_group: ti.template(),
    node_mode_group: ti.template(),
    mode_group_state: ti.template(),
    node_mode_weight: ti.template(),
    plate_motion: ti.template(),
    fparams: ti.template(),
    iparams: ti.template(),
    diag: ti.template(),
    dynamic: ti.template(),
):
    """The central-difference update of nodes node_lo..node_hi - 1 with the damping of this step
    (D_DAMP); their residual, kinetic and reaction sums into the partials at diag[part + P_*].
    `dynamic` (compile time, the kernel variant): the plate's table and the rigid bone, else
    the coarse modes."""
    n_mode = iparams[I_MODES]
    dt = fparams[F_DT]
    contact_mass = fparams[F_CONTACT_MASS]
    cd = diag[D.D_DAMP] * dt
    inv_2_cd = 1.0 / (2.0 + cd)
    plate_v = 0.0
    bone_v = 0.0
    if ti.static(dynamic):
        k_tab = int(diag[D.D_STEPS]) - iparams[I_TABLE_START]
        plate_v = (plate_motion[k_tab + 1] - plate_motion[k_tab]) / dt
        if part == D.DIAG_HEAD:  # thread 0's partials: one thread writes the plate position
            diag[D.D_PLATE_Y] = plate_motion[k_tab + 1]
        if iparams[I_BONE_RIGID] != 0:
            bone_v = diag[D.D_BONE_V]
    res2 = 0.0
    ke = 0.0
    ke_mid = 0.0
    ref2 = 0.0
    for i in range(node_lo, node_hi):
        im = node_inv_mass[i]
        need = contact_mass * node_contact_k[i]
        if need > node_contact_mass[i]:
            # relaxation: the node's mass takes its share of the contact stiffness it now feels
            # (masses only grow within an increment, so the step stays stable)
            for k in ti.static(range(2)):
                if im[k] > 0.0:
                    im[k] = 1.0 / (1.0 / im[k] + need - node_contact_mass[i])
            node_inv_mass[i] = im
            node_contact_mass[i] = need
        r = node_r[i]
        v = node_v[i]
        grp = node_group[i]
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
                if ti.static(dynamic and k == 1):
                    v[k] = ti.select(grp == GROUP_SUPPORT, plate_v, ti.select(grp == GROUP_BONE, bone_v, 0.0))
                diag[part + D.P_REACT + 2 * grp + k] += -r[k]
                ref2 += r[k] * r[k]
        u = node_u[i] + dt * v
        if ti.static(not dynamic):
            if n_mode > 0:
                # u += Phi dq as a gather over the dof's modes, its group's (ascending: the sums a
                # scatter mode by mode would form, without atomics; an unused slot adds 0); a
                # runtime loop over them, one copy in Taichi's IR per component (compile time)
                for k in ti.static(range(2)):
                    grp_k = node_mode_group[2 * i + k]
                    if grp_k >= 0:
                        for s in range(NODE_MODES):
                            du = mode_group_state[grp_k, GROUP_DU + s]
                            u[k] += du * node_mode_weight[(2 * i + k) * NODE_MODES + s]
        # one test of the sum: a non-finite term makes it inf or NaN (finite terms do not overflow)
        if not _nonfinite(u[0] + u[1] + ti.cast(r[0], ti.f64) + ti.cast(r[1], ti.f64)):
            node_v[i] = v
            node_u[i] = u
        elif diag[part + D.P_NONFINITE] == 0.0:
            diag[part + D.P_NONFINITE] = i + 1
        node_r_prev[i] = r
    diag[part + D.P_RES2] += res2
    diag[part + D.P_KE] += ke
    diag[part + D.P_KE_MID] += ke_mid
    diag[part + D.P_REF2] += ref2


@ti.func
def _step(
    t,
    do_search,
    node_X: ti.template(),
    node_u: ti.template(),
    node_v: ti.template(),
    node_r: ti.template(),
    node_r_prev: ti.template(),
    node_inv_mass: ti.template(),
    node_group: ti.template(),
    node_slot_start: ti.template(),
    node_slot_index: ti.template(),
    slot_force: ti.template(),
    elem_nodes: ti.template(),
    lane_elem: ti.template(),
    block_model: ti.template(),
    lane_grad: ti.template(),
    lane_weight: ti.template(),
    lane_dX: ti.template(),
    lane_area0: ti.template(),
    lane_params: ti.template(),
    elem_J: ti.template(),
    seg_nodes: ti.template(),
    seg_rest_length: ti.template(),
    seg_tension_coeff: ti.template(),
    seg_cell: ti.template(),
    hinge_nodes: ti.template(),
    hinge_rest: ti.template(),
    hinge_stiffness: ti.template(),
    hinge_mirror: ti.template(),
    cell_seg_range: ti.template(),
    cell_origin: ti.template(),
    cell_group: ti.template(),
    group_params: ti.template(),
    cell_area: ti.template(),
    cell_pressure: ti.template(),
    slave_node: ti.template(),
    slave_body: ti.template(),
    slave_flags: ti.template(),
    slave_geometry: ti.template(),
    slave_candidate: ti.template(),
    slave_friction: ti.template(),
    slave_friction_start: ti.template(),
    slave_slip: ti.template(),
    slave_neighbors: ti.template(),
    node_normal: ti.template(),
    node_contact_k: ti.template(),
    node_contact_mass: ti.template(),
    mode_group: ti.template(),
    mode_group_dof: ti.template(),
    mode_group_state: ti.template(),
    mode_state: ti.template(),
    node_mode_group: ti.template(),
    node_mode_weight: ti.template(),
    surf_seg_nodes: ti.template(),
    surf_seg_body: ti.template(),
    surf_seg_offset: ti.template(),
    surf_box: ti.template(),
    body_chain: ti.template(),
    plate_motion: ti.template(),
    elem_visc_S: ti.template(),
    elem_visc_Q: ti.template(),
    visc_coeff: ti.template(),
    fparams: ti.template(),
    iparams: ti.template(),
    diag: ti.template(),
    variant: ti.template(),
    laws: ti.template(),
):
    """One step, thread t's share: the contact search, solid forces, nodal gather and node
    update over its slice of slaves, element blocks and nodes (and of the search boxes and mode
    groups); the gas cells, membranes and bending on the last thread, alongside; contact forces,
    the coarse modes' sums and the damping on thread 0, between barriers (the few contacts and
    modes: parallel pieces would cost more barriers than they save). With iparams[I_MOVE] = 0
    only the forces. `variant`: the code compiled in (`kernels.variant`)."""
    dynamic = ti.static(V.has(variant, V.DYNAMIC))
    n_thread = iparams[I_THREADS]
    part = D.DIAG_HEAD + t * D.N_PART  # this thread's partial sums
    move = iparams[I_MOVE] != 0
    visc_mode = iparams[I_VISCO_MODE]
    if not move and visc_mode != VISCO_INIT:
        visc_mode = VISCO_OFF  # evaluating only: leave the viscous history alone
    plate_y = 0.0
    if ti.static(dynamic):
        plate_y = plate_motion[int(diag[D.D_STEPS]) - iparams[I_TABLE_START]]
    start = 0.5 if diag[D.D_STEPS] == 0.0 else 1.0  # central difference from rest: half a step first
    slave_lo, slave_hi = span(iparams[I_SLAVES], t, n_thread)
    node_lo, node_hi = span(iparams[I_NODES], t, n_thread)
    block_lo, block_hi = span(_n_blocks(iparams, lane_elem), t, n_thread)
    if t == 0:
        _reset_step_diag(diag)
    if do_search != 0:
        box_lo, box_hi = span(n_search_boxes(iparams[I_SKIN_SEGS], iparams[I_SURF_SEGS]), t, n_thread)
        search_boxes(
            box_lo, box_hi, iparams[I_SKIN_SEGS], iparams[I_SURF_SEGS], node_X, node_u, surf_seg_nodes, surf_box
        )
    barrier(n_thread, iparams, diag)
    contact_search(
        slave_lo,
        slave_hi,
        do_search,
        node_X,
        node_u,
        slave_node,
        slave_body,
        slave_flags,
        slave_candidate,
        surf_seg_nodes,
        surf_seg_body,
        surf_box,
        iparams[I_SKIN_SEGS],
        iparams[I_SURF_SEGS],
        body_chain,
        fparams[F_SEARCH_R],
        iparams[I_SELF_EXCLUDE],
    )
    solid_forces(
        block_lo,
        block_hi,
        part,
        node_u,
        elem_nodes,
        lane_elem,
        block_model,
        lane_grad,
        lane_weight,
        lane_dX,
        lane_area0,
        lane_params,
        elem_J,
        slot_force,
        diag,
        node_v,
        fparams[F_BETA],
        iparams[I_VISCO_TERMS],
        visc_mode,
        elem_visc_S,
        elem_visc_Q,
        visc_coeff,
        ti.static(V.has(variant, V.VISCOUS)),
        dynamic,
        laws,
    )
    if t == n_thread - 1:
        cell_areas(iparams[I_CELLS], node_X, node_u, seg_nodes, cell_seg_range, cell_origin, cell_area, diag)
        gas_pressures(
            iparams[I_CELLS],
            cell_group,
            cell_area,
            group_params,
            cell_pressure,
            fparams[F_P_AT],
            fparams[F_GAMMA],
            diag,
        )
        membrane_forces(
            iparams[I_SEGS],
            node_X,
            node_u,
            seg_nodes,
            seg_rest_length,
            seg_tension_coeff,
            seg_cell,
            cell_pressure,
            slot_force,
            iparams[I_SLOT_SEG],
            diag,
        )
        bending_forces(
            iparams[I_HINGES],
            node_X,
            node_u,
            hinge_nodes,
            hinge_rest,
            hinge_stiffness,
            hinge_mirror,
            slot_force,
            iparams[I_SLOT_HINGE],
            diag,
        )
    barrier(n_thread, iparams, diag)
    _gather(node_lo, node_hi, node_slot_start, node_slot_index, slot_force, node_r, node_contact_k)
    node_normals(slave_lo, slave_hi, node_X, node_u, slave_node, slave_neighbors, node_normal)
    barrier(n_thread, iparams, diag)
    if t == 0:
        contact_forces(
            iparams[I_SLAVES],
            node_X,
            node_u,
            node_v,
            node_r,
            slave_node,
            slave_body,
            slave_flags,
            slave_geometry,
            slave_candidate,
            slave_friction,
            slave_friction_start,
            slave_slip,
            surf_seg_nodes,
            surf_seg_body,
            surf_seg_offset,
            node_normal,
            node_contact_k,
            fparams[F_PENALTY],
            fparams[F_MU],
            fparams[F_DT],
            plate_y,
            ti.Vector([fparams[F_PROBE_X], fparams[F_PROBE_Y]]),
            fparams[F_PROBE_R],
            iparams[I_PROBE],
            fparams[F_DEPTH_MAX],
            fparams[F_CONTACT_SMOOTH],
            iparams[I_SEGMENT_NORMALS],
            iparams[I_FINGER_NODES],
            iparams[I_MODES],
            diag,
            ti.static(V.has(variant, V.FRICTION)),
            ti.static(V.has(variant, V.PROBE)),
        )
    barrier(n_thread, iparams, diag)
    if move:
        if ti.static(not dynamic):
            grp_lo, grp_hi = span(_n_mode_groups(iparams[I_MODES], mode_group), t, n_thread)
            _mode_group_sums(
                grp_lo, grp_hi, mode_group, mode_group_dof, mode_group_state, node_mode_weight, node_r, node_contact_k
            )
        _node_sums(
            node_lo,
            node_hi,
            part,
            node_v,
            node_r,
            node_r_prev,
            node_inv_mass,
            node_group,
            fparams,
            iparams,
            diag,
            dynamic,
        )
        barrier(n_thread, iparams, diag)
        if t == 0:
            if ti.static(not dynamic):
                _mode_residuals(iparams[I_MODES], mode_group, mode_group_state, mode_state, fparams[F_CONTACT_MASS])
            _damping_and_modes(
                start, mode_group, mode_group_dof, mode_group_state, mode_state, fparams, iparams, diag, dynamic
            )
        barrier(n_thread, iparams, diag)
        _update_nodes(
            node_lo,
            node_hi,
            part,
            start,
            node_u,
            node_v,
            node_r,
            node_r_prev,
            node_inv_mass,
            node_contact_k,
            node_contact_mass,
            node_group,
            node_mode_group,
            mode_group_state,
            node_mode_weight,
            plate_motion,
            fparams,
            iparams,
            diag,
            dynamic,
        )
    barrier(n_thread, iparams, diag)
    if t == 0:
        combine_partials(n_thread, diag)
        if move:
            diag[D.D_STEPS] += 1.0
    barrier(n_thread, iparams, diag)


@ti.kernel
def advance(
    node_X: nd,
    node_u: nd,
    node_v: nd,
    node_r: nd,
    node_r_prev: nd,
    node_inv_mass: nd,
    node_group: nd,
    node_slot_start: nd,
    node_slot_index: nd,
    slot_force: nd,
    elem_nodes: nd,
    lane_elem: nd,
    block_model: nd,
    lane_grad: nd,
    lane_weight: nd,
    lane_dX: nd,
    lane_area0: nd,
    lane_params: nd,
    elem_J: nd,
    seg_nodes: nd,
    seg_rest_length: nd,
    seg_tension_coeff: nd,
    seg_cell: nd,
    hinge_nodes: nd,
    hinge_rest: nd,
    hinge_stiffness: nd,
    hinge_mirror: nd,
    cell_seg_range: nd,
    cell_origin: nd,
    cell_group: nd,
    group_params: nd,
    cell_area: nd,
    cell_pressure: nd,
    slave_node: nd,
    slave_body: nd,
    slave_flags: nd,
    slave_geometry: nd,
    slave_candidate: nd,
    slave_friction: nd,
    slave_friction_start: nd,
    slave_slip: nd,
    slave_neighbors: nd,
    node_normal: nd,
    node_contact_k: nd,
    node_contact_mass: nd,
    mode_group: nd,
    mode_group_dof: nd,
    mode_group_state: nd,
    mode_state: nd,
    node_mode_group: nd,
    node_mode_weight: nd,
    surf_seg_nodes: nd,
    surf_seg_body: nd,
    surf_seg_offset: nd,
    surf_box: nd,
    body_chain: nd,
    plate_motion: nd,
    elem_visc_S: nd,
    elem_visc_Q: nd,
    visc_coeff: nd,
    fparams: nd,
    iparams: nd,
    diag: nd,
    n_steps: ti.i32,
    variant: ti.template(),
    laws: ti.template(),
):
    """n_steps steps (or, with iparams[I_MOVE] = 0, one evaluation of the forces) on
    iparams[I_THREADS] threads. The kernel's parallel loop has THREAD_STRIDE iterations per
    thread, of which only the first works: Taichi's CPU backend hands out such a loop in chunks
    of 512 iterations, so the workers land in different chunks and run at once (measured; a
    launch whose threads do not meet ends with D_THREADS_LOST instead of hanging)."""
    for k in range(iparams[I_THREADS] * THREAD_STRIDE):
        if k % THREAD_STRIDE == 0:
            t = k // THREAD_STRIDE
            for _ in range(n_steps):
                if diag[D.D_NONFINITE] == 0.0 and diag[D.D_BAD_CELL] == 0.0 and diag[D.D_THREADS_LOST] == 0.0:
                    do_search = int(diag[D.D_STEPS]) % iparams[I_SEARCH_INTERVAL] == 0
                    _step(
                        t,
                        do_search,
                        node_X,
                        node_u,
                        node_v,
                        node_r,
                        node_r_prev,
                        node_inv_mass,
                        node_group,
                        node_slot_start,
                        node_slot_index,
                        slot_force,
                        elem_nodes,
                        lane_elem,
                        block_model,
                        lane_grad,
                        lane_weight,
                        lane_dX,
                        lane_area0,
                        lane_params,
                        elem_J,
                        seg_nodes,
                        seg_rest_length,
                        seg_tension_coeff,
                        seg_cell,
                        hinge_nodes,
                        hinge_rest,
                        hinge_stiffness,
                        hinge_mirror,
                        cell_seg_range,
                        cell_origin,
                        cell_group,
                        group_params,
                        cell_area,
                        cell_pressure,
                        slave_node,
                        slave_body,
                        slave_flags,
                        slave_geometry,
                        slave_candidate,
                        slave_friction,
                        slave_friction_start,
                        slave_slip,
                        slave_neighbors,
                        node_normal,
                        node_contact_k,
                        node_contact_mass,
                        mode_group,
                        mode_group_dof,
                        mode_group_state,
                        mode_state,
                        node_mode_group,
                        node_mode_weight,
                        surf_seg_nodes,
                        surf_seg_body,
                        surf_seg_offset,
                        surf_box,
                        body_chain,
                        plate_motion,
                        elem_visc_S,
                        elem_visc_Q,
                        visc_coeff,
                        fparams,
                        iparams,
                        diag,
                        variant,
                        laws,
                    )
            leave(t, iparams, diag)


def step_variant(fparams: np.ndarray, iparams: np.ndarray, viscous: bool = False) -> int:
    """The `advance` variant (`kernels.variant` bits) that these parameter arrays need; a
    RuntimeError for a combination no variant has the code for (a caller's mistake)."""
    variant = V.VISCOUS if viscous else 0
    if fparams[F_MU] > 0.0:
        variant |= V.FRICTION
    if fparams[F_PROBE_R] > 0.0 or iparams[I_PROBE] != 0:
        variant |= V.PROBE
    if iparams[I_DYNAMIC] != 0:
        variant |= V.DYNAMIC
        if iparams[I_MODES] != 0 or iparams[I_DAMPING] == DAMP_ADAPTIVE:
            raise RuntimeError("step kernel: dynamics runs without coarse modes and adaptive damping (MODES, DAMPING)")
    elif fparams[F_BETA] != 0.0 or iparams[I_BONE_RIGID] != 0 or viscous:
        raise RuntimeError("step kernel: Rayleigh beta, the rigid bone and Prony terms need DYNAMIC set")
    return variant


def launch_advance(dev, n_steps: int, viscous: bool = False) -> None:
    """Launch `advance` for n_steps steps (with iparams[I_MOVE] = 0: one evaluation) on the
    arrays of `dev` (`device.DeviceArrays`), in the variant its parameters need; `viscous`
    compiles the Prony terms in."""
    dev.call(advance, n_steps=n_steps, variant=step_variant(dev.fparams, dev.iparams, viscous), laws=dev.laws)


@ti.kernel
def stiffness_bound(
    node_X: nd,
    node_u: nd,
    elem_nodes: nd,
    lane_elem: nd,
    block_model: nd,
    lane_grad: nd,
    lane_weight: nd,
    lane_dX: nd,
    lane_area0: nd,
    lane_params: nd,
    elem_visc_S: nd,
    elem_visc_Q: nd,
    visc_coeff: nd,
    seg_nodes: nd,
    seg_rest_length: nd,
    seg_tension_coeff: nd,
    seg_cell: nd,
    hinge_nodes: nd,
    hinge_rest: nd,
    hinge_stiffness: nd,
    cell_pressure: nd,
    cell_area: nd,
    cell_perimeter: nd,
    node_stiffness: nd,
    elem_tangent: nd,
    fparams: nd,
    iparams: nd,
    laws: ti.template(),
):
    """Row-sum bound of the tangent stiffness of solids, membranes, bending and gas per node (N/m per
    unit depth), for the fictitious masses and the stable time step; the contact penalty's share is
    added elsewhere: for the stable time step on the host (`dynamics.contact_stiffness_bound`), for
    relaxation masses in `_update`, as the contacts act."""
    ti.loop_config(serialize=True)
    for i in range(iparams[I_NODES]):
        node_stiffness[i] = 0.0
    solid_stiffness_bound(
        _n_blocks(iparams, lane_elem),
        node_u,
        elem_nodes,
        lane_elem,
        block_model,
        lane_grad,
        lane_weight,
        lane_dX,
        lane_area0,
        lane_params,
        elem_visc_S,
        elem_visc_Q,
        visc_coeff,
        node_stiffness,
        elem_tangent,
        laws,
    )
    membrane_stiffness_bound(
        iparams[I_SEGS],
        iparams[I_HINGES],
        node_X,
        node_u,
        seg_nodes,
        seg_rest_length,
        seg_tension_coeff,
        seg_cell,
        cell_pressure,
        hinge_nodes,
        hinge_rest,
        hinge_stiffness,
        node_stiffness,
        fparams[F_P_AT],
        fparams[F_GAMMA],
        cell_area,
        cell_perimeter,
    )
