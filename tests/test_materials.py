"""The material laws (`tisim.materials`) against closed forms: each law's NumPy twin against
central differences of its 3-D energy, the one-term Ogden law against the plane-strain closed
forms (pure shear, alpha = 2 as neo-Hookean, a homogeneous stretch through the kernel), and the
registry's scene blocks."""

import numpy as np
import pytest

from block_mesh import block_boundary, block_mesh
from conftest import Harness, block_model, fd_gradient
from tisim.materials import LAWS, mooney_rivlin, ogden
from tisim.materials import MooneyRivlin, Ogden
from tisim.scene import SceneError, load_scene

H = 1e-3


def _w3_mooney_rivlin(F3, row):
    c10, c01 = row[0], row[1]
    C = F3.T @ F3
    J = np.linalg.det(F3)
    i1 = np.trace(C)
    i2 = 0.5 * (i1 * i1 - np.trace(C @ C))
    return c10 * (J ** (-2 / 3) * i1 - 3) + c01 * (J ** (-4 / 3) * i2 - 3)


def _w3_ogden(F3, row):
    mu, alpha = row[0], row[1]
    J = np.linalg.det(F3)
    lam = np.sqrt(np.linalg.eigvalsh(F3.T @ F3))
    return 2 * mu / alpha**2 * (np.sum((J ** (-1 / 3) * lam) ** alpha) - 3)


def _cauchy_fd(w3, F2, row):
    """Cauchy stress of the 3-D energy w3 at F = diag(F2, 1) by central differences of dW/dF."""
    F3 = np.eye(3)
    F3[:2, :2] = F2
    P = np.zeros((3, 3))
    h = 1e-6
    for i in range(3):
        for j in range(3):
            Fp, Fm = F3.copy(), F3.copy()
            Fp[i, j] += h
            Fm[i, j] -= h
            P[i, j] = (w3(Fp, row) - w3(Fm, row)) / (2 * h)
    return P @ F3.T / np.linalg.det(F3)


LAW_CASES = {
    "mooney_rivlin": (mooney_rivlin, _w3_mooney_rivlin, [1.18e3, 0.295e3, 0.0, 0.0]),
    "ogden_2": (ogden, _w3_ogden, [10e3, 2.0, 0.0, 0.0]),
    "ogden_7": (ogden, _w3_ogden, [10e3, 7.0, 0.0, 0.0]),
    "ogden_-4.7": (ogden, _w3_ogden, [10e3, -4.7, 0.0, 0.0]),
}


@pytest.mark.parametrize("F2", [[[1.1, 0.2], [-0.05, 0.93]], [[0.8, 0.0], [0.0, 1.3]], [[1.0, 0.4], [0.0, 1.0]]])
@pytest.mark.parametrize("case", LAW_CASES)
def test_cauchy_stress_matches_the_3d_energy(case, F2):
    """In-plane P F^T / J and sigma33 of the law's NumPy twin (the kernel's formulas) agree with
    the Cauchy stress of its 3-D energy with F33 = 1 (central differences) to 1e-6 relative."""
    law, w3, row = LAW_CASES[case]
    F = np.array(F2)
    ref = _cauchy_fd(w3, F, row)
    P, W, s33 = law.stress(F - np.eye(2), np.array(row))
    scale = np.abs(ref).max()
    assert np.allclose(P @ F.T / np.linalg.det(F), ref[:2, :2], atol=1e-6 * scale)
    assert abs(s33 - ref[2, 2]) < 1e-6 * scale
    F3 = np.eye(3)
    F3[:2, :2] = F
    assert W == pytest.approx(w3(F3, row), rel=1e-12, abs=1e-12 * row[0])


@pytest.mark.parametrize("alpha", [7.0, -4.7, 2.0])
@pytest.mark.parametrize("lam", [1.0 + 1e-6, 1.002, 1.3, 0.6])
def test_ogden_pure_shear_closed_form(alpha, lam):
    """Plane-strain pure shear (lambda, 1 / lambda, 1; J = 1): sigma11 - sigma22 =
    (2 mu / alpha)(lambda^alpha - lambda^-alpha) (Ogden 1972), through both branches of the
    divided difference (d = ln(c1 / c2) = 4 ln(lambda) below and above SERIES_BELOW)."""
    mu = 10e3
    F = np.diag([lam, 1 / lam])
    P, _, _ = ogden.stress(F - np.eye(2), np.array([mu, alpha, 0.0, 0.0]))
    sig = P @ F.T
    expected = 2 * mu / alpha * (lam**alpha - lam**-alpha)
    assert sig[0, 0] - sig[1, 1] == pytest.approx(expected, rel=1e-9, abs=1e-9 * mu)
    assert abs(sig[0, 1]) < 1e-9 * mu


def test_ogden_alpha_2_is_neo_hookean():
    """alpha = 2 gives W = mu / 2 (I1bar - 3): Mooney-Rivlin with c10 = mu / 2, c01 = 0, in the
    NumPy twin and in the kernel (the forces of a deformed block)."""
    rng = np.random.default_rng(4)
    Hs = 0.3 * rng.uniform(-1, 1, (20, 2, 2))
    Po, Wo, so = ogden.stress(Hs, np.array([10e3, 2.0, 0.0, 0.0]))
    Pm, Wm, sm = mooney_rivlin.stress(Hs, np.array([5e3, 0.0, 0.0, 0.0]))
    for a, b in ((Po, Pm), (Wo, Wm), (so, sm)):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * 10e3)
    X, quads = block_mesh(2 * H, 2 * H, 2, 2, distortion=0.25, seed=3)
    u = X @ np.array([[0.2, 0.1], [-0.05, -0.15]]).T + 0.1 * H * rng.uniform(-1, 1, X.shape)
    k = 50 * 10e3
    r_og, _ = Harness(block_model(X, quads, [Ogden(mu=10e3, alpha=2.0, bulk_modulus=k)], H)).residual(u)
    r_mr, _ = Harness(block_model(X, quads, [MooneyRivlin(c10=5e3, c01=0.0, bulk_modulus=k)], H)).residual(u)
    np.testing.assert_allclose(r_og, r_mr, atol=1e-10 * np.abs(r_mr).max())


def ogden_P11(mu, alpha, k, l1, l2):
    """Closed form dW/d lambda_1 of the split one-term Ogden law at stretches (l1, l2, 1)."""
    J = l1 * l2
    s = l1**alpha + l2**alpha + 1
    c = 2 * mu / alpha**2 * J ** (-alpha / 3)
    return c * (alpha * l1 ** (alpha - 1) - alpha / 3 * s / l1) + k * (J - 1) * l2


@pytest.mark.parametrize("l1,l2", [(1.3, 1.0), (0.7, 1.1), (1.5, 0.6), (1.0049, 1.0), (1.0051, 1.0), (1.0, 1.0)])
def test_ogden_homogeneous_stretch_matches_closed_form(l1, l2):
    """The kernel's reactions on the right and top faces of a stretched element are P11 and P22 of
    the closed form;
    1.0049 and 1.0051 lie just on either side of the divided difference's switch to its series
    (d = 2 ln l1 against SERIES_BELOW = 0.01)."""
    mat = Ogden(mu=20e3, alpha=7.0, bulk_modulus=50 * 20e3)
    X, quads = block_mesh(H, H, 1, 1)
    h = Harness(block_model(X, quads, [mat], H))
    r, _ = h.residual(X * np.array([l1 - 1, l2 - 1]))
    sides = block_boundary(1, 1)
    P11 = -r[sides["right"], 0].sum() / H
    P22 = -r[sides["top"], 1].sum() / H  # the divided difference enters here (F C - c1 F = diag(0, 1 - c1))
    assert P11 == pytest.approx(ogden_P11(mat.mu, mat.alpha, mat.bulk, l1, l2), rel=1e-9, abs=1e-9 * mat.mu)
    assert P22 == pytest.approx(ogden_P11(mat.mu, mat.alpha, mat.bulk, l2, l1), rel=1e-9, abs=1e-9 * mat.mu)


@pytest.mark.parametrize("strain", [1e-4, 0.2])
def test_ogden_force_is_minus_energy_gradient_at_small_and_large_strain(strain):
    """Small strains put every Gauss point on the divided difference's series branch, large ones
    on the direct one; both are gradients of the energy the kernel reports."""
    X, quads = block_mesh(2 * H, 2 * H, 2, 2, distortion=0.25, seed=3)
    h = Harness(block_model(X, quads, [Ogden(mu=20e3, alpha=9.0, poisson_ratio=0.45)], H))
    rng = np.random.default_rng(8)
    u = strain * (X @ np.array([[1.0, 0.4], [-0.3, -0.8]]).T + H * rng.uniform(-1, 1, X.shape))
    r, _ = h.residual(u)
    dofs = [(i, c) for i in range(len(X)) for c in range(2)]
    # the energy's round-off sets the step at small strain (the same for every law)
    g = fd_gradient(h, u, dofs, eps=min(0.1 * strain, 2e-4) * H)
    scale = np.abs(g).max()
    np.testing.assert_allclose([r[i, c] for i, c in dofs], -g, atol=1e-6 * scale)


def test_ogden_in_a_scene_and_its_errors():
    sc = load_scene(
        {"fingertip": {"layers": {"subcutaneous": {"material": {"model": "ogden", "mu": 3e3, "alpha": 8.0}}}}}
    )
    mat = sc.fingertip.layers.subcutaneous.material
    assert isinstance(mat, Ogden) and mat.row() == [3e3, 8.0, mat.bulk, 0.0]
    assert mat.bulk == pytest.approx(2 * 3e3 * 1.49 / (3 * 0.02))  # nu 0.49 by default
    bad = {"fingertip": {"layers": {"subcutaneous": {"material": {"model": "ogden", "mu": 3e3, "alpha": 0.0}}}}}
    with pytest.raises(SceneError, match=r"fingertip\.layers\.subcutaneous\.material\.alpha: expected \|alpha\|"):
        load_scene(bad)
    with pytest.raises(SceneError, match="expected one of mooney_rivlin, linear_elastic, ogden"):
        load_scene({"fingertip": {"layers": {"subcutaneous": {"material": {"model": "fung"}}}}})


def test_every_law_module_has_the_registry_interface():
    for law in LAWS:
        for name in ("NAME", "SPLIT", "Params", "stress", "scale_shear", "wave_modulus", "kernel"):
            assert hasattr(law, name), f"{law.__name__} lacks {name}"
        for attr in ("row", "problem", "shear_modulus", "bulk", "plane_strain_modulus", "density"):
            assert hasattr(law.Params, attr), f"{law.__name__}.Params lacks {attr}"
