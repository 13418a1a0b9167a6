"""A kernel that uses the step kernel's barrier (tests/test_threads.py): every round, each
thread writes its slice of `a` and then reads all of it, which is only right if the barrier
orders the writes. In its own module: Taichi reads a kernel's source from its file."""

import numpy as np
import taichi as ti
from tisim.kernels import diag as D
from tisim.kernels import parallel as T
from tisim.kernels import params as P


@ti.kernel
def probe(
    rounds: ti.i32,
    a: ti.types.ndarray(),
    wrong: ti.types.ndarray(),
    iparams: ti.types.ndarray(),
    diag: ti.types.ndarray(),
):
    for k in range(iparams[P.I_THREADS] * T.THREAD_STRIDE):
        if k % T.THREAD_STRIDE == 0:
            t = k // T.THREAD_STRIDE
            nt = iparams[P.I_THREADS]
            n = a.shape[0]
            lo, hi = T.span(n, t, nt)
            for r in range(rounds):
                for i in range(lo, hi):
                    a[i] = r * n + i
                T.barrier(nt, iparams, diag)
                for i in range(n):
                    if a[i] != r * n + i:
                        wrong[t] += 1
                T.barrier(nt, iparams, diag)
            T.leave(t, iparams, diag)


def run_probe(threads, rounds, n=4096):
    a = ti.ndarray(ti.i32, n)
    wrong = ti.ndarray(ti.i32, 2)
    wrong.from_numpy(np.zeros(2, np.int32))
    ip = np.zeros(P.N_IPARAMS, np.int32)
    ip[P.I_THREADS] = threads
    iparams = ti.ndarray(ti.i32, P.N_IPARAMS)
    iparams.from_numpy(ip)
    diag = ti.ndarray(ti.f64, D.DIAG_SIZE)
    diag.from_numpy(np.zeros(D.DIAG_SIZE))
    probe(rounds, a, wrong, iparams, diag)
    ti.sync()
    return wrong.to_numpy(), iparams.to_numpy(), diag.to_numpy()
