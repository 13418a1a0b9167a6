"""The step kernel's threads: each takes a contiguous span of the work, they meet at barriers
between the phases of a step, and their partial sums are added in thread order (so a run is
bitwise reproducible for a given thread count).

Taichi has no barrier inside a kernel: the threads count their arrivals in iparams[I_BARRIER]
(`barrier`) and check out at the end of a launch (`leave`). The kernel's parallel loop has
THREAD_STRIDE iterations per thread, of which only the first works: Taichi's CPU backend hands
out such a loop in chunks of 512 iterations, so the workers land in different chunks and run at
once (`step.advance`).
"""

import taichi as ti

from . import diag as D
from .params import I_BARRIER, I_BARRIER_OUT, I_THREADS

THREAD_STRIDE = 512  # iterations of the step kernel's parallel loop per thread (`advance`)
SPIN_LIMIT = 1 << 28  # rounds a thread waits at a barrier before it gives up (seconds)


@ti.func
def span(n, t, n_thread):
    """Thread t's share [lo, hi) of n items: contiguous, in thread order."""
    return (t * n) // n_thread, ((t + 1) * n) // n_thread


@ti.func
def barrier(n_thread, iparams: ti.template(), diag: ti.template()):
    """Wait until every thread of the launch has arrived here as often as this one. Taichi has
    no barrier inside a kernel; the threads count their arrivals in iparams[I_BARRIER]: the
    k-th barrier is passed when the count reaches k * n_thread (an atomic read-modify-write
    orders the memory accesses around it). A thread that waits SPIN_LIMIT rounds in vain sets
    D_THREADS_LOST (the host raises) and the barriers are skipped from then on, so that a
    launch whose threads do not all run at once ends instead of hanging. n_thread: iparams[I_THREADS],
    read once per step by the caller (fewer global reads in the IR: kernel compile time)."""
    # `&`, not `and`: Taichi lowers `and` to nested branches, and the barrier is inlined 8 times
    if (n_thread > 1) & (diag[D.D_THREADS_LOST] == 0.0):
        arrived = ti.atomic_add(iparams[I_BARRIER], 1)
        target = (arrived // n_thread + 1) * n_thread
        spins = 0
        while (ti.atomic_add(iparams[I_BARRIER], 0) < target) & (spins <= SPIN_LIMIT):
            spins += 1
        if spins > SPIN_LIMIT:
            diag[D.D_THREADS_LOST] = 1.0


@ti.func
def leave(t, iparams: ti.template(), diag: ti.template()):
    """End of a launch: the other threads check out and thread 0, the last to touch the
    counters, sets them back to 0 for the next launch."""
    n_thread = iparams[I_THREADS]
    if n_thread > 1:
        if t > 0:
            ti.atomic_add(iparams[I_BARRIER_OUT], 1)
        else:
            spins = 0
            while (ti.atomic_add(iparams[I_BARRIER_OUT], 0) < n_thread - 1) & (spins <= SPIN_LIMIT):
                spins += 1
            if spins > SPIN_LIMIT:
                diag[D.D_THREADS_LOST] = 1.0
            iparams[I_BARRIER] = 0
            iparams[I_BARRIER_OUT] = 0


@ti.func
def combine_partials(n_thread, diag: ti.template()):
    """Thread 0, after a step: the threads' partial sums into diag, in thread order."""
    for s in range(n_thread):
        part = D.DIAG_HEAD + s * D.N_PART
        diag[D.D_SE] += diag[part + D.P_SE]
        diag[D.D_RES2] += diag[part + D.P_RES2]
        diag[D.D_KE] += diag[part + D.P_KE]
        diag[D.D_KE_MID] += diag[part + D.P_KE_MID]
        diag[D.D_REF2] += diag[part + D.P_REF2]
        for k in range(8):  # a runtime loop: one read and one write in the IR (compile time)
            diag[D.D_REACT + k] += diag[part + D.P_REACT + k]
        if diag[D.D_BAD_ELEM] == 0.0:
            diag[D.D_BAD_ELEM] = diag[part + D.P_BAD_ELEM]
        if diag[D.D_NONFINITE] == 0.0:
            diag[D.D_NONFINITE] = diag[part + D.P_NONFINITE]
