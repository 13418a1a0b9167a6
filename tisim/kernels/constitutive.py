"""Arithmetic the material laws' Taichi functions share (`tisim.materials`, `kernel()`).

Only elementwise arithmetic is used, so every argument may be a scalar or a vector of lanes
(one element per lane, `tisim.kernels.solid`).
"""

import taichi as ti


@ti.func
def inv_cbrt(j):
    """j^(-1/3) without pow (pow costs ~18 ns on this CPU), elementwise for vectors: Pade [1/1]
    start about j = 1 (within 4 % on 0.3 < j < 3), then two quartic steps of the binomial
    series y <- y (1 + e/3 + 2e^2/9 + 14e^3/81), e = 1 - j y^3; round-off exact (3e-16) for
    0.3 < j < 3. Its dependent chain is long: evaluate it on a vector of independent j."""
    y = (2.0 + j) / (1.0 + 2.0 * j)
    for _ in ti.static(range(2)):
        e = 1.0 - (j * y) * (y * y)
        y = y * (1.0 + e * (1.0 / 3.0 + e * (2.0 / 9.0 + e * (14.0 / 81.0))))
    return y
