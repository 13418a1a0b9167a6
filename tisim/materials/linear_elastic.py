"""Large-rotation linear elasticity, corotational form (the nail, the stiff parts):
W = mu |F - R|^2 + lambda/2 (tr U - 2)^2 with F = I + H = R U the polar decomposition.
In 2-D, R has cos = (F00 + F11)/n, sin = (F10 - F01)/n and tr U = n. Everything is formed
from the displacement gradient H, never from I + H, so small strains of a stiff part keep
their digits in f32: n - 2 = (4 a + a^2 + b^2) / (n + 2), a = tr H, b = H10 - H01.
The whole law is integrated at the Gauss points (no split). Out of plane sigma33 = lambda (tr U - 2).
Parameter row: [mu, lambda, 0, 0].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..fields import param

NAME = "linear_elastic"
SPLIT = False  # the whole law at the Gauss points


@dataclass(frozen=True, kw_only=True)
class LinearElastic:
    """Large-rotation linear elasticity, corotational form:
    W = mu |F - R|^2 + lambda/2 (tr(R^T F) - 2)^2 with F = R U the polar decomposition."""

    model: Literal["linear_elastic"] = "linear_elastic"
    youngs_modulus: float = param(..., "Young's modulus E", "Pa", lo=0.0, lo_open=True)
    poisson_ratio: float = param(0.3, "Poisson ratio", "", lo=-1.0, hi=0.5, lo_open=True, hi_open=True)
    density: float = param(1000.0, "mass density (vibration mode only)", "kg/m^3", lo=0.0, lo_open=True)

    @property
    def shear_modulus(self) -> float:
        """Shear modulus mu = E / (2 (1 + nu)), Pa."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def lame_lambda(self) -> float:
        """First Lame parameter lambda = E nu / ((1 + nu)(1 - 2 nu)), Pa."""
        e, nu = self.youngs_modulus, self.poisson_ratio
        return e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))

    @property
    def bulk(self) -> float:
        """Bulk modulus K = E / (3 (1 - 2 nu)), Pa."""
        e, nu = self.youngs_modulus, self.poisson_ratio
        return e / (3.0 * (1.0 - 2.0 * nu))

    @property
    def plane_strain_modulus(self) -> float:
        """lambda + 2 mu, Pa."""
        return self.lame_lambda + 2.0 * self.shear_modulus

    def problem(self) -> tuple[str, str] | None:
        return None

    def row(self) -> list[float]:
        return [self.shear_modulus, self.lame_lambda, 0.0, 0.0]


Params = LinearElastic


def scale_shear(row: np.ndarray, factor) -> np.ndarray:
    """No Prony terms on this law: the rows unchanged."""
    return np.array(row, float, copy=True)


def wave_modulus(row: np.ndarray) -> np.ndarray:
    """P-wave modulus lambda + 2 mu of rows, Pa."""
    return row[..., 1] + 2.0 * row[..., 0]


def stress(H: np.ndarray, row: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """In-plane P, energy density W and sigma33 = lambda (tr U - 2) at displacement gradients H
    (..., 2, 2), rows broadcast to H's leading shape (the kernel's formula in NumPy)."""
    mu, lam = row[..., 0], row[..., 1]
    a = H[..., 0, 0] + H[..., 1, 1]
    b = H[..., 1, 0] - H[..., 0, 1]
    n = np.sqrt((2.0 + a) ** 2 + b * b)
    nm2 = (4.0 * a + a * a + b * b) / (n + 2.0)
    c, s = (2.0 + a) / n, b / n
    omc = (nm2 - a) / n
    D = np.stack(
        [np.stack([omc + H[..., 0, 0], s + H[..., 0, 1]], -1), np.stack([H[..., 1, 0] - s, omc + H[..., 1, 1]], -1)], -2
    )
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    P = 2.0 * mu[..., None, None] * D + (lam * nm2)[..., None, None] * R
    W = mu * np.einsum("...ij,...ij->...", D, D) + 0.5 * lam * nm2 * nm2
    return P, W, lam * nm2


def kernel():
    """The Gauss-point stress as a Taichi function (built on first use; see mooney_rivlin.kernel)."""
    import taichi as ti

    @ti.func
    def corotational_stress(H00, H01, H10, H11, J, mu, lam):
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

    return corotational_stress
