"""Compressible two-term Mooney-Rivlin with isochoric split (plane strain, F33 = 1):
W = c10 (I1bar - 3) + c01 (I2bar - 3) + K/2 (J - 1)^2, I1bar = J^-2/3 I1, I2bar = J^-4/3 I2,
with the invariants of the 3x3 C = diag(F^T F, 1). The isochoric part is integrated at the Gauss
points; the volumetric part is the element's mean dilatation K/2 (Jbar - 1)^2 (`kernels.solid`).
In plane strain I2 = J^2 + I1 - 1, so dI2/dF = 2 F + 2 J^2 F^-T and
P = alpha F + beta cof(F) / J, alpha = 2 (c10 J^-2/3 + c01 J^-4/3),
beta = c01 J^-4/3 (2 J^2 - 4/3 I2) - 2/3 c10 J^-2/3 I1.
Parameter row: [c10, c01, K, 0].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np

from ..fields import param

NAME = "mooney_rivlin"
SPLIT = True  # isochoric at the Gauss points + mean-dilatation volumetric K = row[2]


@dataclass(frozen=True, kw_only=True)
class MooneyRivlin:
    """Compressible two-term Mooney-Rivlin with isochoric split (plane strain, F33 = 1):
    W = c10 (I1bar - 3) + c01 (I2bar - 3) + K/2 (J - 1)^2.
    Give either `bulk_modulus` or `poisson_ratio` (small-strain), not both."""

    model: Literal["mooney_rivlin"] = "mooney_rivlin"
    c10: float = param(..., "first Mooney-Rivlin constant", "Pa", lo=0.0)
    c01: float = param(0.0, "second Mooney-Rivlin constant", "Pa", lo=0.0)
    bulk_modulus: Optional[float] = param(None, "bulk modulus K", "Pa", lo=0.0, lo_open=True)
    poisson_ratio: Optional[float] = param(
        None, "small-strain Poisson ratio (sets K)", "", lo=-1.0, hi=0.5, lo_open=True, hi_open=True
    )
    density: float = param(1000.0, "mass density (vibration mode only)", "kg/m^3", lo=0.0, lo_open=True)

    @property
    def shear_modulus(self) -> float:
        """Small-strain shear modulus mu = 2 (c10 + c01), Pa."""
        return 2.0 * (self.c10 + self.c01)

    @property
    def bulk(self) -> float:
        """Bulk modulus K, Pa: `bulk_modulus` if given, else from mu and `poisson_ratio` (0.49 if neither)."""
        if self.bulk_modulus is not None:
            return self.bulk_modulus
        nu = 0.49 if self.poisson_ratio is None else self.poisson_ratio
        return 2.0 * self.shear_modulus * (1.0 + nu) / (3.0 * (1.0 - 2.0 * nu))

    @property
    def youngs_modulus(self) -> float:
        """Small-strain Young's modulus E = 9 K mu / (3 K + mu), Pa."""
        mu, k = self.shear_modulus, self.bulk
        return 9.0 * k * mu / (3.0 * k + mu)

    @property
    def plane_strain_modulus(self) -> float:
        """Small-strain lambda + 2 mu = K + 4 mu / 3, Pa."""
        mu, k = self.shear_modulus, self.bulk
        return mu + k + mu / 3.0

    def problem(self) -> tuple[str, str] | None:
        """(key, expectation) of an inconsistent parameter set, else None (scene validation)."""
        if self.bulk_modulus is not None and self.poisson_ratio is not None:
            return "", "give bulk_modulus or poisson_ratio, not both"
        if self.c10 + self.c01 <= 0.0:
            return "", "expected c10 + c01 > 0 (positive shear modulus)"
        return None

    def row(self) -> list[float]:
        return [self.c10, self.c01, self.bulk, 0.0]


Params = MooneyRivlin


def scale_shear(row: np.ndarray, factor) -> np.ndarray:
    """Rows with the isochoric moduli times `factor` (the Prony terms' instantaneous stiffening)."""
    out = np.array(row, float, copy=True)
    out[..., :2] *= factor
    return out


def wave_modulus(row: np.ndarray) -> np.ndarray:
    """Small-strain P-wave modulus lambda + 2 mu = K + 4 mu / 3 of rows, Pa."""
    return row[..., 2] + 4.0 * 2.0 * (row[..., 0] + row[..., 1]) / 3.0


def _cof(F: np.ndarray) -> np.ndarray:
    return np.stack([np.stack([F[..., 1, 1], -F[..., 1, 0]], -1), np.stack([-F[..., 0, 1], F[..., 0, 0]], -1)], -2)


def stress(H: np.ndarray, row: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-point part (isochoric) at displacement gradients H (..., 2, 2), rows broadcast to
    H's leading shape: in-plane first Piola-Kirchhoff P, energy density W and the out-of-plane
    Cauchy stress sigma33 = (2/J) [(W1 + I1bar W2) bbar33 - W2 bbar33^2] - (2/3J)(W1 I1bar + 2 W2 I2bar),
    bbar33 = J^-2/3 (the kernel's formulas in NumPy)."""
    c10, c01 = row[..., 0], row[..., 1]
    F = H + np.eye(2)
    J = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
    I1 = np.einsum("...ij,...ij->...", F, F) + 1.0
    I2 = J * J + I1 - 1.0
    jm23 = np.cbrt(J) ** -2
    jm43 = jm23 * jm23
    alpha = 2.0 * (c10 * jm23 + c01 * jm43)
    beta = -(2.0 / 3.0) * c10 * jm23 * I1 + c01 * jm43 * (2.0 * J * J - (4.0 / 3.0) * I2)
    P = alpha[..., None, None] * F + (beta / J)[..., None, None] * _cof(F)
    W = c10 * (jm23 * I1 - 3.0) + c01 * (jm43 * I2 - 3.0)
    i1b, i2b, b33 = jm23 * I1, jm43 * I2, jm23
    s33 = (2.0 / J) * ((c10 + i1b * c01) * b33 - c01 * b33 * b33) - (2.0 / (3.0 * J)) * (c10 * i1b + 2.0 * c01 * i2b)
    return P, W, s33


def kernel():
    """The Gauss-point stress as a Taichi function (built on first use: this module is imported
    by the scene, which must not import Taichi): (H00, H01, H10, H11, J, p0, p1) -> P00, P01, P10,
    P11, W, elementwise on lane vectors."""
    import taichi as ti

    from ..kernels.constitutive import inv_cbrt

    @ti.func
    def mooney_rivlin_stress(H00, H01, H10, H11, J, c10, c01):
        F00, F01, F10, F11 = 1.0 + H00, H01, H10, 1.0 + H11
        jm13 = inv_cbrt(ti.max(J, 1e-3))  # the lanes are independent chains
        I1 = F00 * F00 + F01 * F01 + F10 * F10 + F11 * F11 + 1.0
        I2 = J * J + I1 - 1.0
        Jm23 = jm13 * jm13
        Jm43 = Jm23 * Jm23
        alpha = 2.0 * (c10 * Jm23 + c01 * Jm43)
        beta = c01 * Jm43 * (2.0 * J * J - (4.0 / 3.0) * I2) - (2.0 / 3.0) * c10 * Jm23 * I1
        b = beta * jm13 * Jm23  # beta / J: cof(F) = [[F11, -F10], [-F01, F00]]
        W = c10 * (Jm23 * I1 - 3.0) + c01 * (Jm43 * I2 - 3.0)
        return alpha * F00 + b * F11, alpha * F01 - b * F10, alpha * F10 - b * F01, alpha * F11 + b * F00, W

    return mooney_rivlin_stress
