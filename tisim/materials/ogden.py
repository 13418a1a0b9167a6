"""One-term Ogden law with isochoric split (plane strain, F33 = 1):
W = (2 mu / alpha^2) (lbar1^alpha + lbar2^alpha + lbar3^alpha - 3) + K/2 (J - 1)^2,
lbar_i = J^-1/3 lambda_i, lambda_3 = 1; mu is the small-strain shear modulus for every alpha
(alpha = 2 is neo-Hookean, c10 = mu / 2). Soft tissue fits use alpha of ~5-20 (e.g. Miller and
Chinzei 2002 for brain, alpha -4.7; fat and skin fits alike). The isochoric part is integrated at
the Gauss points, the volumetric part is the element's mean dilatation (`kernels.solid`).

Stress without eigenvectors: with c1, c2 the eigenvalues of the in-plane C = F^T F, a = alpha/2
and S = c1^a + c2^a + 1, dS/dC = A I + B C where B = a (c1^(a-1) - c2^(a-1)) / (c1 - c2) (a divided
difference, written c2^(a-2) expm1((a-1) d) / expm1(d) with d = ln(c1 / c2), so that it stays
exact as c1 -> c2) and A = a c1^(a-1) - B c1. Then, with k = 2 mu / alpha^2 and J^-2a/3 from
lbar_i^alpha = J^-2a/3 c_i^a,
P = k J^-2a/3 [2 A F + 2 B F C - (2a/3) S cof(F) / J],   W_iso = k (J^-2a/3 S - 3),
sigma33 = (2 mu / (alpha J)) J^-2a/3 (1 - S / 3).
Parameter row: [mu, alpha, K, 0].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np

from ..fields import param

NAME = "ogden"
SPLIT = True  # isochoric at the Gauss points + mean-dilatation volumetric K = row[2]
SERIES_BELOW = 1e-2  # d = ln(c1 / c2) below which the divided difference is its series (error < 1e-13)


@dataclass(frozen=True, kw_only=True)
class Ogden:
    """One-term Ogden law with isochoric split (plane strain, F33 = 1):
    W = (2 mu / alpha^2) (lbar1^alpha + lbar2^alpha + lbar3^alpha - 3) + K/2 (J - 1)^2.
    Give either `bulk_modulus` or `poisson_ratio` (small-strain), not both."""

    model: Literal["ogden"] = "ogden"
    mu: float = param(..., "small-strain shear modulus", "Pa", lo=0.0, lo_open=True)
    alpha: float = param(..., "Ogden exponent (not 0; 2 is neo-Hookean)", "", lo=-30.0, hi=30.0)
    bulk_modulus: Optional[float] = param(None, "bulk modulus K", "Pa", lo=0.0, lo_open=True)
    poisson_ratio: Optional[float] = param(
        None, "small-strain Poisson ratio (sets K)", "", lo=-1.0, hi=0.5, lo_open=True, hi_open=True
    )
    density: float = param(1000.0, "mass density (vibration mode only)", "kg/m^3", lo=0.0, lo_open=True)

    @property
    def shear_modulus(self) -> float:
        return self.mu

    @property
    def bulk(self) -> float:
        """Bulk modulus K, Pa: `bulk_modulus` if given, else from mu and `poisson_ratio` (0.49 if neither)."""
        if self.bulk_modulus is not None:
            return self.bulk_modulus
        nu = 0.49 if self.poisson_ratio is None else self.poisson_ratio
        return 2.0 * self.mu * (1.0 + nu) / (3.0 * (1.0 - 2.0 * nu))

    @property
    def plane_strain_modulus(self) -> float:
        """Small-strain lambda + 2 mu = K + 4 mu / 3, Pa."""
        return self.bulk + 4.0 * self.mu / 3.0

    def problem(self) -> tuple[str, str] | None:
        if self.bulk_modulus is not None and self.poisson_ratio is not None:
            return "", "give bulk_modulus or poisson_ratio, not both"
        if abs(self.alpha) < 1e-3:
            return "alpha", f"expected |alpha| >= 1e-3 (W has alpha^2 in the denominator), got {self.alpha:g}"
        return None

    def row(self) -> list[float]:
        return [self.mu, self.alpha, self.bulk, 0.0]


Params = Ogden


def scale_shear(row: np.ndarray, factor) -> np.ndarray:
    """Rows with mu times `factor` (the Prony terms' instantaneous stiffening)."""
    out = np.array(row, float, copy=True)
    out[..., 0] *= factor
    return out


def wave_modulus(row: np.ndarray) -> np.ndarray:
    """Small-strain P-wave modulus K + 4 mu / 3 of rows, Pa."""
    return row[..., 2] + 4.0 * row[..., 0] / 3.0


def _cof(F: np.ndarray) -> np.ndarray:
    return np.stack([np.stack([F[..., 1, 1], -F[..., 1, 0]], -1), np.stack([-F[..., 0, 1], F[..., 0, 0]], -1)], -2)


def stress(H: np.ndarray, row: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """In-plane P, isochoric energy density W and sigma33 at displacement gradients H (..., 2, 2),
    rows broadcast to H's leading shape (the kernel's formulas in NumPy, expm1 for the divided
    difference)."""
    mu, alpha = row[..., 0], row[..., 1]
    F = H + np.eye(2)
    J = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
    C = np.einsum("...ki,...kj->...ij", F, F)
    tr = C[..., 0, 0] + C[..., 1, 1]
    c1 = 0.5 * (tr + np.sqrt(np.maximum(tr * tr - 4.0 * J * J, 0.0)))
    c2 = J * J / c1
    a = 0.5 * alpha
    p = a - 1.0
    d = np.log(c1 / c2)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(d > 1e-12, np.expm1(p * d) / np.expm1(d), p)
    B = a * c2 ** (p - 1.0) * ratio
    A = a * c1**p - B * c1
    S = c1**a + c2**a + 1.0
    k = 2.0 * mu / alpha**2
    jm = J ** (-2.0 * a / 3.0)
    FC = np.einsum("...ik,...kj->...ij", F, C)
    P = (k * jm)[..., None, None] * (
        2.0 * (A[..., None, None] * F + B[..., None, None] * FC) - ((2.0 * a / 3.0) * S / J)[..., None, None] * _cof(F)
    )
    W = k * (jm * S - 3.0)
    s33 = (2.0 * mu / (alpha * J)) * jm * (1.0 - S / 3.0)
    return P, W, s33


def kernel():
    """The Gauss-point stress as a Taichi function (built on first use; see mooney_rivlin.kernel):
    (H00, H01, H10, H11, J, mu, alpha) -> P00, P01, P10, P11, W, elementwise on lane vectors."""
    import taichi as ti

    @ti.func
    def ogden_stress(H00, H01, H10, H11, J, mu, alpha):
        F00, F01, F10, F11 = 1.0 + H00, H01, H10, 1.0 + H11
        js = ti.max(J, 1e-3)  # an inverted Gauss point is reported, its stress unused
        C00 = F00 * F00 + F10 * F10
        C01 = F00 * F01 + F10 * F11
        C11 = F01 * F01 + F11 * F11
        tr = C00 + C11
        c1 = 0.5 * (tr + ti.sqrt(ti.max(tr * tr - 4.0 * js * js, 0.0)))
        c2 = js * js / c1
        a = 0.5 * alpha
        p = a - 1.0
        l1 = ti.log(c1)
        l2 = ti.log(c2)
        c1a = ti.exp(a * l1)
        c2a = ti.exp(a * l2)
        d = l1 - l2
        # expm1(p d) / expm1(d): direct where d is not small, else the ratio of the series
        direct = (ti.exp(p * d) - 1.0) / (ti.exp(d) - 1.0 + ti.select(d > SERIES_BELOW, 0.0, 1.0))
        pd = p * d
        num = 1.0 + pd * (1.0 / 2.0 + pd * (1.0 / 6.0 + pd * (1.0 / 24.0 + pd * (1.0 / 120.0))))
        den = 1.0 + d * (1.0 / 2.0 + d * (1.0 / 6.0 + d * (1.0 / 24.0 + d * (1.0 / 120.0))))
        ratio = ti.select(d > SERIES_BELOW, direct, p * num / den)
        B = a * ti.exp((p - 1.0) * l2) * ratio
        A = a * c1a / c1 - B * c1
        S = c1a + c2a + 1.0
        k = 2.0 * mu / (alpha * alpha)
        kj = k * ti.exp((-2.0 / 3.0) * a * ti.log(js))
        q = (2.0 / 3.0) * a * S / js
        P00 = kj * (2.0 * (A * F00 + B * (F00 * C00 + F01 * C01)) - q * F11)
        P01 = kj * (2.0 * (A * F01 + B * (F00 * C01 + F01 * C11)) + q * F10)
        P10 = kj * (2.0 * (A * F10 + B * (F10 * C00 + F11 * C01)) + q * F01)
        P11 = kj * (2.0 * (A * F11 + B * (F10 * C01 + F11 * C11)) - q * F00)
        W = kj * S - 3.0 * k
        return P00, P01, P10, P11, W

    return ogden_stress
