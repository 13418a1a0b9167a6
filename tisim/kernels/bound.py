"""The stiffness bound: a row-sum bound of the tangent stiffness per node, N/m per unit depth.

Solids, membranes, bending and gas (`solid.solid_stiffness_bound`,
`membrane.membrane_stiffness_bound`), for the relaxation's fictitious masses and the stable time
step of the dynamics; the contact penalty's share is added elsewhere: for the stable time step on
the host (`dynamics.contact_stiffness_bound`), for relaxation masses in the node update
(`update.central_difference`) as the contacts act.
"""

import taichi as ti

from .membrane import membrane_stiffness_bound
from .params import F_GAMMA, F_P_AT, I_HINGES, I_NODES, I_SEGS
from .solid import n_solid_blocks, solid_stiffness_bound


@ti.func
def stiffness_bound(
    model: ti.template(), state: ti.template(), work: ti.template(), ctl: ti.template(), laws: ti.template()
):
    """Into work.node_stiffness (and the element tangents, work.elem_tangent), on one thread."""
    ti.loop_config(serialize=True)
    for i in range(ctl.iparams[I_NODES]):
        work.node_stiffness[i] = 0.0
    solid_stiffness_bound(n_solid_blocks(model, ctl), model, state, work, laws)
    membrane_stiffness_bound(
        ctl.iparams[I_SEGS],
        ctl.iparams[I_HINGES],
        model,
        state,
        work,
        ctl.fparams[F_P_AT],
        ctl.fparams[F_GAMMA],
    )
