"""Layout of the `diag` array that kernels fill for the host (float64, size DIAG_SIZE).

Per-step entries are reset at the start of each step, so after a batch they
describe its last step. Persistent entries survive across steps.
"""

D_RES2 = 0  # sum of squared residuals over free dofs, (N/m)^2
D_REF2 = 1  # squared reference load: reactions, pressure loads, contact forces
D_KE = 2  # kinetic energy (fictitious in relaxation), J/m
D_SE = 3  # elastic energy of solids, membranes and bending, J/m
D_DAMP = 4  # damping coefficient used in the last step, 1/s
D_OMEGA2_MIN = 5  # lowest smoothed omega^2 in this increment (adaptive damping, persistent)
D_BAD_ELEM = 6  # 1 + index of an element with J <= 0 in this step, else 0
D_NONFINITE = 7  # 1 + index of a node with non-finite values, else 0 (persistent)
D_RQ_NUM = 8  # Rayleigh quotient numerator (adaptive damping)
D_RQ_DEN = 9  # Rayleigh quotient denominator
D_REACT = 10  # 8 entries: reaction (x, y) per node group FREE, BONE, SUPPORT, SYMMETRY
D_FINGER_FX = 18  # contact force on the finger, x
D_FINGER_FY = 19  # contact force on the finger, y
D_PLATE_FY = 20  # contact force the plate exerts on the bodies, y
D_PROBE_FY = 21  # contact force the probe exerts on the bodies, y
D_PENETRATION = 22  # largest penetration among active contacts, m
D_CONTACT_E = 23  # penalty energy, J/m
D_N_CONTACT = 24  # number of active contacts
D_BAD_CELL = 25  # 1 + index of a gas cell with non-positive area (persistent)
D_STEPS = 26  # steps taken since the counter was reset (persistent)
D_GAS_E = 27  # gas potential energy -int (p - p_at) dA, J/m
D_OMEGA2 = 28  # smoothed Rayleigh-quotient estimate of the lowest omega^2 (adaptive damping, persistent)
D_BONE_V = 29  # rigid-body bone velocity, y, m/s (dynamics, persistent)
D_BONE_U = 30  # rigid-body bone displacement since the dynamic start, y, m (dynamics, persistent)
D_PLATE_Y = 31  # plate displacement after the last step, m (dynamics)
D_KE_MID = 32  # sum m v(n-1/2) . v(n+1/2) / 2, J/m: with it, central differences conserve E exactly for linear forces
D_PEN_NODE = 33  # 1 + node index of the deepest contact in this step (the slave), else 0
D_PEN_KIND = 34  # what that node penetrates: contact.KIND_* (plate, wall, probe, skin, membrane)
D_THREADS_LOST = 35  # 1 if a thread of the step kernel waited in vain at a barrier (persistent)
DIAG_HEAD = 40  # entries above: per-thread partial sums of the step (`kernels.step`, `kernels.parallel`)

# Thread t of the step kernel sums its share of the elements and nodes into
# DIAG_HEAD + t * N_PART + P_*; thread 0 adds them up in thread order after each step, so a
# run's sums do not depend on which thread finished first (bitwise reproducible).
P_SE, P_RES2, P_KE, P_KE_MID, P_REF2, P_RQ_NUM, P_RQ_DEN, P_BAD_ELEM, P_NONFINITE, P_BONE_FY = range(10)
P_REACT = 10  # 8 entries, as D_REACT
N_PART = 18
MAX_THREADS = 16
DIAG_SIZE = DIAG_HEAD + MAX_THREADS * N_PART

# Samples of a dynamic launch (iparams[I_SAMPLE_EVERY] = n > 0): after every n-th step of the
# launch, row j = k / n - 1 (k the launch's steps so far) at SAMPLE_START + j * sample_width(C, E):
# diag[0:DIAG_HEAD] of that step, then cell_pressure (C), then elem_J (E); the host allocates
# diag with room for the rows it asks for (`dynamics.DynamicStepper`), rows past its end are not written.
SAMPLE_START = DIAG_SIZE


def sample_width(n_cells: int, n_elems: int) -> int:
    """Entries of one sample row: the diag head, the cells' pressures and the elements' area ratios."""
    return DIAG_HEAD + n_cells + n_elems


PERSISTENT = (D_NONFINITE, D_BAD_CELL, D_STEPS, D_OMEGA2, D_OMEGA2_MIN, D_BONE_V, D_BONE_U, D_THREADS_LOST)
PER_STEP = [i for i in range(DIAG_SIZE) if i not in PERSISTENT]

# the node groups whose reactions D_REACT holds (D.GROUP_* index them)
from ..enums import GROUP_BONE, GROUP_FREE, GROUP_SUPPORT, GROUP_SYMMETRY  # noqa: E402, F401
