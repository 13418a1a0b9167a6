"""Element stresses for output (NumPy, from node displacements): the constitutive laws of
`tisim.kernels.constitutive` evaluated at the same Gauss points, Cauchy stress with its
out-of-plane component (plane strain: F33 = 1, sigma33 != 0), averaged over each element.

Mooney-Rivlin (isochoric, Gauss points) plus the element's mean-dilatation pressure
K (Jbar - 1); corotational linear elasticity with sigma33 = lambda (tr U - 2).
"""

from __future__ import annotations

import numpy as np

from .enums import MODEL_MOONEY_RIVLIN


def _cof(F: np.ndarray) -> np.ndarray:
    return np.stack([np.stack([F[..., 1, 1], -F[..., 1, 0]], -1), np.stack([-F[..., 0, 1], F[..., 0, 0]], -1)], -2)


def mooney_rivlin_P(F: np.ndarray, c10, c01) -> tuple[np.ndarray, np.ndarray]:
    """In-plane first Piola-Kirchhoff stress and energy density of the isochoric part
    (the kernel's formula: P = alpha F + beta cof(F) / J); F (..., 2, 2), c10/c01 broadcast."""
    J = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
    I1 = np.einsum("...ij,...ij->...", F, F) + 1.0
    I2 = J * J + I1 - 1.0
    jm23 = np.cbrt(J) ** -2
    jm43 = jm23 * jm23
    alpha = 2.0 * (c10 * jm23 + c01 * jm43)
    beta = -(2.0 / 3.0) * c10 * jm23 * I1 + c01 * jm43 * (2.0 * J * J - (4.0 / 3.0) * I2)
    P = alpha[..., None, None] * F + (beta / J)[..., None, None] * _cof(F)
    W = c10 * (jm23 * I1 - 3.0) + c01 * (jm43 * I2 - 3.0)
    return P, W


def mooney_rivlin_sigma33(F: np.ndarray, c10, c01) -> np.ndarray:
    """Out-of-plane Cauchy stress of the isochoric part, from the 3-D form
    sigma = (2/J) [(W1 + I1bar W2) bbar - W2 bbar^2] - (2/3J)(W1 I1bar + 2 W2 I2bar) I
    with b33 = 1."""
    J = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
    I1 = np.einsum("...ij,...ij->...", F, F) + 1.0
    I2 = J * J + I1 - 1.0
    jm23 = np.cbrt(J) ** -2
    i1b, i2b = jm23 * I1, jm23 * jm23 * I2
    b33 = jm23  # bbar33 = J^-2/3 * 1
    return (2.0 / J) * ((c10 + i1b * c01) * b33 - c01 * b33 * b33) - (2.0 / (3.0 * J)) * (c10 * i1b + 2.0 * c01 * i2b)


def corotational_P(H: np.ndarray, mu, lam) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """In-plane P, energy density and tr U - 2 of the corotational law (the kernel's formula)."""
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
    return P, W, nm2


def element_stresses(model, u: np.ndarray) -> dict:
    """Per element (E,): Cauchy stress components (Pa) averaged over the Gauss points
    (sxx, syy, sxy, szz), von Mises and hydrostatic pressure (-tr sigma / 3, positive in
    compression), and the mean volume ratio Jbar."""
    m = model
    E = m.n_elems
    if E == 0:
        z = np.zeros(0)
        return {k: z for k in ("sxx", "syy", "sxy", "szz", "von_mises", "pressure", "jbar")}
    en = m.elem_nodes
    U = u[en] - u[en[:, :1]]
    H = np.einsum("eai,egaj->egij", U, m.elem_grad)
    F = H + np.eye(2)
    J = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
    prm = m.material_params[m.elem_material]
    mr = m.material_model[m.elem_material] == MODEL_MOONEY_RIVLIN
    sig = np.zeros((E, 4, 2, 2))
    s33 = np.zeros((E, 4))
    if mr.any():
        c10, c01 = prm[mr, 0, None], prm[mr, 1, None]
        P, _ = mooney_rivlin_P(F[mr], c10, c01)
        sig[mr] = np.einsum("egik,egjk->egij", P, F[mr]) / J[mr][..., None, None]
        s33[mr] = mooney_rivlin_sigma33(F[mr], c10, c01)
    co = ~mr
    if co.any():
        mu, lam = prm[co, 0, None], prm[co, 1, None]
        P, _, nm2 = corotational_P(H[co], mu, lam)
        sig[co] = np.einsum("egik,egjk->egij", P, F[co]) / J[co][..., None, None]
        s33[co] = lam * nm2
    w = m.elem_weight / m.elem_weight.sum(1, keepdims=True)
    sxx = np.sum(w * sig[..., 0, 0], 1)
    syy = np.sum(w * sig[..., 1, 1], 1)
    sxy = np.sum(w * 0.5 * (sig[..., 0, 1] + sig[..., 1, 0]), 1)
    szz = np.sum(w * s33, 1)
    # mean dilatation: the Mooney-Rivlin volumetric stress K (Jbar - 1) on all three axes
    Xc = m.elem_dX + U
    nxt = np.roll(np.arange(4), -1)
    A = 0.5 * np.sum(Xc[:, :, 0] * Xc[:, nxt, 1] - Xc[:, nxt, 0] * Xc[:, :, 1], axis=1)
    jbar = A / m.elem_area0
    p_vol = np.where(mr, prm[:, 2] * (jbar - 1.0), 0.0)
    sxx, syy, szz = sxx + p_vol, syy + p_vol, szz + p_vol
    mean = (sxx + syy + szz) / 3.0
    vm = np.sqrt(1.5 * ((sxx - mean) ** 2 + (syy - mean) ** 2 + (szz - mean) ** 2 + 2.0 * sxy**2))
    return {"sxx": sxx, "syy": syy, "sxy": sxy, "szz": szz, "von_mises": vm, "pressure": -mean, "jbar": jbar}


def membrane_state(model, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per membrane segment (S,): stretch lambda and tension T = k_T (lambda - lambda^-3) (N/m)."""
    m = model
    x = m.node_X + u
    d = x[m.seg_nodes[:, 1]] - x[m.seg_nodes[:, 0]]
    lam = np.linalg.norm(d, axis=1) / m.seg_rest_length
    return lam, m.seg_tension_coeff * (lam - lam**-3)
