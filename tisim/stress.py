"""Element stresses for output (NumPy, from node displacements): the constitutive laws'
NumPy twins (`tisim.materials`) evaluated at the same Gauss points, Cauchy stress with its
out-of-plane component (plane strain: F33 = 1, sigma33 != 0), averaged over each element; laws
with the isochoric split add the element's mean-dilatation pressure K (Jbar - 1).
"""

from __future__ import annotations

import numpy as np

from .materials import LAWS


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
    law = m.material_model[m.elem_material]
    sig = np.zeros((E, 4, 2, 2))
    s33 = np.zeros((E, 4))
    split = np.zeros(E, bool)
    for i, spec in enumerate(LAWS):
        sel = law == i
        if sel.any():
            P, _, s33[sel] = spec.stress(H[sel], prm[sel, None, :])
            sig[sel] = np.einsum("egik,egjk->egij", P, F[sel]) / J[sel][..., None, None]
            split |= sel & spec.SPLIT
    w = m.elem_weight / m.elem_weight.sum(1, keepdims=True)
    sxx = np.sum(w * sig[..., 0, 0], 1)
    syy = np.sum(w * sig[..., 1, 1], 1)
    sxy = np.sum(w * 0.5 * (sig[..., 0, 1] + sig[..., 1, 0]), 1)
    szz = np.sum(w * s33, 1)
    # mean dilatation: the split laws' volumetric stress K (Jbar - 1) on all three axes
    Xc = m.elem_dX + U
    nxt = np.roll(np.arange(4), -1)
    A = 0.5 * np.sum(Xc[:, :, 0] * Xc[:, nxt, 1] - Xc[:, nxt, 0] * Xc[:, :, 1], axis=1)
    jbar = A / m.elem_area0
    p_vol = np.where(split, prm[:, 2] * (jbar - 1.0), 0.0)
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
