"""Variants of the step kernel: `step.advance`'s `variant` bits, fixed when it compiles.

Code a run never takes is left out of the compiled step: Taichi's optimisation passes grow
faster than the kernel's code (docs/performance.md), so the relaxation's step without
friction, probe and dynamics compiles faster than one kernel that holds everything. Each bit
stands for a condition on the parameter arrays; `step.step_variant` reads the bits off the
arrays at every launch, so a variant never runs with parameters that need code it lacks.
"""

FRICTION = 1  # Coulomb friction: fparams[F_MU] > 0
PROBE = 2  # a rigid probe in the scene: fparams[F_PROBE_R] > 0 or iparams[I_PROBE] set
DYNAMIC = 4  # true dynamics: the plate's table, the rigid bone, Rayleigh beta; no coarse modes, no adaptive damping
VISCOUS = 8  # the Prony terms of viscoelastic dynamics (the caller's choice)


def has(variant: int, bit: int) -> bool:
    """Whether `variant` has `bit` (for ti.static in the kernels)."""
    return (variant & bit) != 0
