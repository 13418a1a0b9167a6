"""Constitutive laws as Taichi functions of the in-plane deformation gradient, by component.

Plane strain: F is the 2x2 in-plane block, F33 = 1. Each law takes the components of F (or of
the displacement gradient H = F - I) and returns those of the in-plane first Piola-Kirchhoff
stress P = dW/dF and the energy density W (per unit reference volume, J/m^3). Only elementwise
arithmetic is used, so every argument may be a scalar or a vector of lanes (one element per
lane, `tisim.kernels.solid`).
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


@ti.func
def mooney_rivlin_isochoric(F00, F01, F10, F11, J, jm13, c10, c01):
    """Isochoric part of the two-term Mooney-Rivlin energy,
    W = c10 (I1bar - 3) + c01 (I2bar - 3), I1bar = J^-2/3 I1, I2bar = J^-4/3 I2,
    with the invariants of the 3x3 C = diag(F^T F, 1); returns P00, P01, P10, P11 and W, given
    J = det F and jm13 = J^(-1/3) (so that callers can evaluate the cube roots of several
    Gauss points or elements together: `inv_cbrt` on a vector). In plane strain
    I2 = J^2 + I1 - 1, so dI2/dF = 2 F + 2 J^2 F^-T and P = alpha F + beta cof(F) / J,
    with 1 / J = jm13^3 (no division)."""
    I1 = F00 * F00 + F01 * F01 + F10 * F10 + F11 * F11 + 1.0
    I2 = J * J + I1 - 1.0
    Jm23 = jm13 * jm13
    Jm43 = Jm23 * Jm23
    alpha = 2.0 * (c10 * Jm23 + c01 * Jm43)
    beta = c01 * Jm43 * (2.0 * J * J - (4.0 / 3.0) * I2) - (2.0 / 3.0) * c10 * Jm23 * I1
    b = beta * jm13 * Jm23  # beta / J: cof(F) = [[F11, -F10], [-F01, F00]]
    W = c10 * (Jm23 * I1 - 3.0) + c01 * (Jm43 * I2 - 3.0)
    return alpha * F00 + b * F11, alpha * F01 - b * F10, alpha * F10 - b * F01, alpha * F11 + b * F00, W


@ti.func
def corotational(H00, H01, H10, H11, mu, lam):
    """Corotational linear elasticity W = mu |F - R|^2 + lam/2 (tr U - 2)^2 with F = I + H = R U.
    In 2-D, R has cos = (F00 + F11)/n, sin = (F10 - F01)/n and tr U = n. Everything is formed
    from the displacement gradient H, never from I + H, so small strains of a stiff part (the
    nail) keep their digits in f32: n - 2 = (4 a + a^2 + b^2) / (n + 2), a = tr H, b = H10 - H01.
    Returns P00, P01, P10, P11 and W."""
    a = H00 + H11
    b = H10 - H01
    n = ti.sqrt((2.0 + a) ** 2 + b * b)
    nm2 = (4.0 * a + a * a + b * b) / (n + 2.0)
    c = (2.0 + a) / n
    s = b / n
    one_minus_c = (nm2 - a) / n
    D00 = one_minus_c + H00  # F - R, R = [[c, -s], [s, c]]
    D01 = s + H01
    D10 = H10 - s
    D11 = one_minus_c + H11
    ln = lam * nm2
    W = mu * (D00 * D00 + D01 * D01 + D10 * D10 + D11 * D11) + 0.5 * ln * nm2
    return 2.0 * mu * D00 + ln * c, 2.0 * mu * D01 - ln * s, 2.0 * mu * D10 + ln * s, 2.0 * mu * D11 + ln * c, W
