"""The force evaluation: the residual r = f_ext - f_int at a state, its energies and contact sums.

    r_i = sum over the element corners, membrane segment ends and hinge nodes at node i of their
          forces (`solid`, `membrane`: internal forces, gas pressure dp (dy, -dx), bending)
          + the contact forces on node i (`contact`: penalty, friction, plate, wall, probe),
with the gas pressures from the cell areas of the same state (p V^gamma = const, `membrane`).
Fixed dofs keep their residual: it is the support reaction. Energies (solids, membranes and
bending, gas, penalty) and the contact sums go to ctl.diag (`kernels.diag`).

Both integrators (`relaxation`, `true_dynamics`) call `forces` once per step, and the host
gets it alone through `advance` with iparams[I_MOVE] = 0 (`solver.residual`): one
force code for the relaxation, the dynamics, the tests (force = -dE/dx) and the tangent of the
frequency-domain work. Thread t takes its span of the search boxes, slaves, element blocks and
nodes; the gas cells, membranes and bending run on the last thread alongside the solids; the few
contacts on thread 0, between barriers.
"""

import taichi as ti

from . import diag as D
from . import variant as V
from ..enums import VISCO_INIT, VISCO_OFF
from .contact import contact_forces, contact_search, n_search_boxes, node_normals, search_boxes
from .membrane import bending_forces, cell_areas, gas_pressures, membrane_forces
from .parallel import barrier, span
from .params import (
    F_BETA,
    F_GAMMA,
    F_P_AT,
    F_SEARCH_R,
    I_CELLS,
    I_HINGES,
    I_SEGS,
    I_SELF_EXCLUDE,
    I_SKIN_SEGS,
    I_SLAVES,
    I_SLOT_HINGE,
    I_SLOT_SEG,
    I_SURF_SEGS,
    I_TABLE_START,
    I_VISCO_MODE,
    I_VISCO_TERMS,
)
from .solid import n_solid_blocks, solid_forces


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
def _gather(node_lo, node_hi, model: ti.template(), work: ti.template()):
    """Nodes node_lo..node_hi - 1: their slots' forces summed into node_r, in slot order."""
    for i in range(node_lo, node_hi):
        f = ti.Vector.zero(float, 2)
        for k in range(model.node_slot_start[i], model.node_slot_start[i + 1]):
            f += work.slot_force[model.node_slot_index[k]]
        work.node_r[i] = f
        work.node_contact_k[i] = 0.0  # the contact loop, which follows, adds this step's contact stiffness


@ti.func
def forces(
    t,
    n_thread,
    part,
    node_lo,
    node_hi,
    move,
    do_search,
    model: ti.template(),
    state: ti.template(),
    work: ti.template(),
    ctl: ti.template(),
    variant: ti.template(),
    laws: ti.template(),
):
    """Thread t's share of the force evaluation at the current state (into work.node_r and
    ctl.diag; the threads meet at the barriers): its partial sums at ctl.diag[part + P_*], its
    nodes node_lo..node_hi - 1 (`step._step` computes both once for the step). `move`: a step
    follows (else the viscous history stays as it is). `do_search`: the contact search runs first.
    `variant` (`kernels.variant`): the code compiled in; with DYNAMIC the plate stands where its
    table puts it at this step, and the solids add their Rayleigh and Prony stresses."""
    dynamic = ti.static(V.has(variant, V.DYNAMIC))
    iparams = ti.static(ctl.iparams)
    fparams = ti.static(ctl.fparams)
    visc_mode = iparams[I_VISCO_MODE]
    if not move and visc_mode != VISCO_INIT:
        visc_mode = VISCO_OFF  # evaluating only: leave the viscous history alone
    plate_y = 0.0
    if ti.static(dynamic):
        plate_y = model.plate_motion[int(ctl.diag[D.D_STEPS]) - iparams[I_TABLE_START]]
    slave_lo, slave_hi = span(iparams[I_SLAVES], t, n_thread)
    block_lo, block_hi = span(n_solid_blocks(model, ctl), t, n_thread)
    if t == 0:
        _reset_step_diag(ctl.diag)
    if do_search != 0:
        box_lo, box_hi = span(n_search_boxes(iparams[I_SKIN_SEGS], iparams[I_SURF_SEGS]), t, n_thread)
        search_boxes(box_lo, box_hi, iparams[I_SKIN_SEGS], iparams[I_SURF_SEGS], model, state, work)
    barrier(n_thread, iparams, ctl.diag)
    contact_search(
        slave_lo,
        slave_hi,
        do_search,
        model,
        state,
        work,
        iparams[I_SKIN_SEGS],
        iparams[I_SURF_SEGS],
        fparams[F_SEARCH_R],
        iparams[I_SELF_EXCLUDE],
    )
    solid_forces(
        block_lo,
        block_hi,
        part,
        model,
        state,
        work,
        ctl,
        fparams[F_BETA],
        iparams[I_VISCO_TERMS],
        visc_mode,
        ti.static(V.has(variant, V.VISCOUS)),
        dynamic,
        laws,
    )
    if t == n_thread - 1:
        cell_areas(iparams[I_CELLS], model, state, work, ctl)
        gas_pressures(iparams[I_CELLS], model, work, ctl, fparams[F_P_AT], fparams[F_GAMMA])
        membrane_forces(iparams[I_SEGS], model, state, work, ctl, iparams[I_SLOT_SEG])
        bending_forces(iparams[I_HINGES], model, state, work, ctl, iparams[I_SLOT_HINGE])
    barrier(n_thread, iparams, ctl.diag)
    _gather(node_lo, node_hi, model, work)
    node_normals(slave_lo, slave_hi, model, state, work)
    barrier(n_thread, iparams, ctl.diag)
    if t == 0:
        contact_forces(
            plate_y, model, state, work, ctl, ti.static(V.has(variant, V.FRICTION)), ti.static(V.has(variant, V.PROBE))
        )
    barrier(n_thread, iparams, ctl.diag)
