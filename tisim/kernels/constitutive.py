"""Constitutive laws as Taichi functions of the in-plane deformation gradient.

Plane strain: F is the 2x2 in-plane block, F33 = 1. Each law returns the
in-plane first Piola-Kirchhoff stress P = dW/dF and the energy density W
(per unit reference volume, J/m^3).
"""

import taichi as ti

MODEL_MOONEY_RIVLIN = 0  # material_params row: [c10, c01, bulk K, 0]
MODEL_COROTATIONAL = 1  # material_params row: [mu, lambda, 0, 0]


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
def mooney_rivlin_isochoric_at(F, J, jm13, c10, c01):
    """Isochoric part of the two-term Mooney-Rivlin energy,
    W = c10 (I1bar - 3) + c01 (I2bar - 3), I1bar = J^-2/3 I1, I2bar = J^-4/3 I2,
    with the invariants of the 3x3 C = diag(F^T F, 1); returns P = dW/dF and W, given
    J = det F and jm13 = J^(-1/3) (so that callers can evaluate the cube roots of several
    Gauss points together: `inv_cbrt` on a vector). In plane strain
    I2 = J^2 + I1 - 1, so dI2/dF = 2 F + 2 J^2 F^-T and P = alpha F + beta cof(F) / J,
    with 1 / J = jm13^3 (no division)."""
    I1 = (F * F).sum() + 1.0
    I2 = J * J + I1 - 1.0
    Jm23 = jm13 * jm13
    Jm43 = Jm23 * Jm23
    alpha = 2.0 * (c10 * Jm23 + c01 * Jm43)
    beta = -(2.0 / 3.0) * c10 * Jm23 * I1 + c01 * Jm43 * (2.0 * J * J - (4.0 / 3.0) * I2)
    cof = ti.Matrix([[F[1, 1], -F[1, 0]], [-F[0, 1], F[0, 0]]])
    P = alpha * F + (beta * jm13 * Jm23) * cof
    W = c10 * (Jm23 * I1 - 3.0) + c01 * (Jm43 * I2 - 3.0)
    return P, W


@ti.func
def corotational(H, mu, lam):
    """Corotational linear elasticity W = mu |F - R|^2 + lam/2 (tr U - 2)^2 with F = I + H = R U.
    In 2-D, R has cos = (F00 + F11)/n, sin = (F10 - F01)/n and tr U = n. Everything is formed
    from the displacement gradient H, never from I + H, so small strains of a stiff part (the
    nail) keep their digits in f32: n - 2 = (4 a + a^2 + b^2) / (n + 2), a = tr H, b = H10 - H01."""
    a = H[0, 0] + H[1, 1]
    b = H[1, 0] - H[0, 1]
    n = ti.sqrt((2.0 + a) ** 2 + b * b)
    nm2 = (4.0 * a + a * a + b * b) / (n + 2.0)
    c = (2.0 + a) / n
    s = b / n
    one_minus_c = (nm2 - a) / n
    D = ti.Matrix([[one_minus_c + H[0, 0], s + H[0, 1]], [H[1, 0] - s, one_minus_c + H[1, 1]]])  # F - R
    R = ti.Matrix([[c, -s], [s, c]])
    P = 2.0 * mu * D + lam * nm2 * R
    W = mu * (D * D).sum() + 0.5 * lam * nm2 * nm2
    return P, W
