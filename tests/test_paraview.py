"""ParaView output (meshio round trip, file rules) and the output stresses behind it."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from tisim.model import build_model
from tisim.quasistatic import simulate
from tisim.scene import load_scene
from tisim.materials import mooney_rivlin
from tisim.stress import element_stresses

from conftest import SCENES

C10, C01 = 1.18e3, 0.295e3


def _w3(F3):
    """3-D two-term Mooney-Rivlin isochoric energy density."""
    C = F3.T @ F3
    J = np.linalg.det(F3)
    i1 = np.trace(C)
    i2 = 0.5 * (i1 * i1 - np.trace(C @ C))
    return C10 * (J ** (-2 / 3) * i1 - 3) + C01 * (J ** (-4 / 3) * i2 - 3)


def _cauchy_fd(F2):
    """Cauchy stress of the 3-D energy at F = diag(F2, 1) by central differences of dW/dF."""
    F3 = np.eye(3)
    F3[:2, :2] = F2
    P = np.zeros((3, 3))
    h = 1e-6
    for i in range(3):
        for j in range(3):
            Fp, Fm = F3.copy(), F3.copy()
            Fp[i, j] += h
            Fm[i, j] -= h
            P[i, j] = (_w3(Fp) - _w3(Fm)) / (2 * h)
    return P @ F3.T / np.linalg.det(F3)


@pytest.mark.parametrize("F2", [[[1.1, 0.2], [-0.05, 0.93]], [[0.8, 0.0], [0.0, 1.3]], [[1.0, 0.4], [0.0, 1.0]]])
def test_mooney_rivlin_cauchy_stress_matches_the_3d_energy(F2):
    """In-plane P F^T / J of the kernel's formula and sigma33 agree with the Cauchy stress
    of the 3-D energy with F33 = 1 (central differences) to 1e-6 relative."""
    F = np.array(F2)
    ref = _cauchy_fd(F)
    P, _, s33 = mooney_rivlin.stress(F - np.eye(2), np.array([C10, C01, 0.0, 0.0]))
    sig = P @ F.T / np.linalg.det(F)
    scale = np.abs(ref).max()
    assert np.allclose(sig, ref[:2, :2], atol=1e-6 * scale)
    assert abs(s33 - ref[2, 2]) < 1e-6 * scale


@pytest.fixture(scope="module")
def coarse_model():
    return build_model(load_scene(SCENES / "single_bubble.yaml", ["mesh.element_size=1.0e-3"]))


def test_homogeneous_deformation_stresses(coarse_model):
    """u = (F - I) X on every node: each element carries exactly F. A rotation gives zero
    stress; an in-plane dilation (J = s^2) gives the hydrostatic pressure -K (J - 1) and zero
    von Mises stress in the Mooney-Rivlin layers (the isochoric part vanishes: I1bar = I2bar = 3
    needs the out-of-plane sigma33 to cancel too)."""
    m = coarse_model
    X = m.node_X
    th = 0.3
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    st = element_stresses(m, X @ R.T - X)
    scale = np.abs(m.material_params).max()
    for k in ("sxx", "syy", "sxy", "szz", "von_mises", "pressure"):
        assert np.abs(st[k]).max() < 1e-9 * scale, k
    s = 1.001
    st = element_stresses(m, (s - 1.0) * X)
    mr = m.material_model[m.elem_material] == 0
    K = m.material_params[m.elem_material, 2]
    assert np.allclose(st["jbar"], s * s, rtol=1e-12)
    assert np.allclose(st["pressure"][mr], -K[mr] * (s * s - 1.0), rtol=1e-9)


def test_vtu_round_trip(tmp_path):
    """A coarse run written by Result.write: every .vtu parses as XML and reads back with
    meshio; points are X + u, the displacement equals the result's array and the volumetric
    strain the result's to 1e-5 of its largest value, quads and lines are the element and
    membrane blocks, the gas pressure is field data, and the .pvd lists one file per
    converged increment at its displacement."""
    res = simulate(
        load_scene(
            SCENES / "single_bubble.yaml",
            ["mesh.element_size=1.0e-3", "loading.increments=2", "loading.max_displacement=1.0e-3"],
        )
    )
    assert res.converged
    res.write(tmp_path)
    pvd = tmp_path / "paraview" / "fields.pvd"
    sets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    assert len(sets) == len(res.displacement)
    m = res.model
    for k, ds in enumerate(sets):
        assert float(ds.get("timestep")) == pytest.approx(res.displacement[k])
        path = pvd.parent / ds.get("file")
        root = ET.parse(path).getroot()
        assert root.tag == "VTKFile" and root.get("type") == "UnstructuredGrid" and root.get("byte_order")
        piece = root.find("UnstructuredGrid/Piece")
        assert int(piece.get("NumberOfPoints")) == res.model.n_nodes
        assert int(piece.get("NumberOfCells")) == res.model.n_elems + len(res.model.seg_nodes)
        arrays = {a.get("Name") for a in piece.iter("DataArray")}
        assert {"connectivity", "offsets", "types"} <= arrays  # the cell arrays ParaView requires
        mesh = meshio.read(path)
        u = res.frames_u[k]
        assert np.allclose(mesh.points[:, :2], m.node_X + u, rtol=0, atol=1e-12)
        assert np.allclose(mesh.point_data["displacement_m"][:, :2], u, rtol=0, atol=1e-15)
        assert [c.type for c in mesh.cells] == ["quad", "line"]
        assert np.array_equal(mesh.cells[0].data, m.elem_nodes)
        assert np.array_equal(mesh.cells[1].data, m.seg_nodes)
        ev = mesh.cell_data["volumetric_strain"]
        # written from u; the result's J is from the last force evaluation, one relaxation
        # step before the final u (measured: up to 2e-6 of the largest value)
        assert np.allclose(ev[0], res.volumetric_strain(k), rtol=0, atol=1e-5 * np.abs(ev[0]).max())
        assert np.isnan(ev[1]).all()
        assert np.array_equal(mesh.cell_data["layer"][0], m.elem_layer)
        assert np.all(mesh.cell_data["membrane_stretch"][1] > 0.9)
        p = mesh.field_data["gas_pressure_Pa"]
        assert p[0] == pytest.approx(res.history["pressure_Pa_0"][k])
