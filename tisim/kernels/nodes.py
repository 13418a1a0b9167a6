"""Node positions as the geometry of contact, membranes and gas takes them."""

import taichi as ti


@ti.func
def node_x(model: ti.template(), state: ti.template(), i):
    """Current position of node i in f64 (node_u is f64 whatever the precision): contact gaps and
    wall geometry are differences of these, rounded afterwards."""
    return ti.cast(model.node_X[i], ti.f64) + state.node_u[i]
