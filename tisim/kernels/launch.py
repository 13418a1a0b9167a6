"""Thin launchers of the kernels in `entry` on a `device.DeviceArrays`."""

import numpy as np

from . import entry
from . import variant as V
from .params import (
    DAMP_ADAPTIVE,
    F_BETA,
    F_MU,
    F_PROBE_R,
    I_BONE_RIGID,
    I_DAMPING,
    I_DYNAMIC,
    I_MODES,
    I_PROBE,
)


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


# (kernel, variant, laws, precision) of each kernel launched in this process: the keys of
# `tisim.precompile` (the test suite checks its list of them against this)
LAUNCHED: set[tuple] = set()


def launch_advance(dev, n_steps: int, viscous: bool = False) -> None:
    """Launch `entry.advance` for n_steps steps (with iparams[I_MOVE] = 0: one evaluation) on the
    arrays of `dev`, in the variant its parameters need; `viscous` compiles the Prony terms in."""
    variant = step_variant(dev.fparams, dev.iparams, viscous)
    LAUNCHED.add(("advance", variant, dev.laws, dev.precision))
    dev.call(entry.advance, n_steps=n_steps, variant=variant, laws=dev.laws)


def launch_stiffness_bound(dev) -> None:
    """Launch `entry.stiffness_bound` (into node_stiffness and elem_tangent) on the arrays of `dev`."""
    LAUNCHED.add(("stiffness_bound", None, dev.laws, dev.precision))
    dev.call(entry.stiffness_bound, laws=dev.laws)
