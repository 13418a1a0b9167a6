"""Own geometry: a fingertip section read from a gmsh .msh or a .vtu file (tisim/mesh/imported.py).

The built-in O-grid written to a file and read back must give the same model (and
the same force); a gmsh mesh of the same geometry (tools/make_fingertip_mesh.py)
must give the built-in force within 5 %; bad files fail with one line."""

from __future__ import annotations

import dataclasses

import meshio
import numpy as np
import pytest

import tisim
from conftest import ROOT, SCENES
from tisim.mesh.fingertip import LAYER_NAMES, build_fingertip_mesh
from tisim.mesh.imported import read_fingertip_mesh
from tisim.model import build_model, element_geometry
from tisim.runtime import init_taichi
from tisim.scene import SceneError, load_scene

DATA = ROOT / "tests" / "data"
TAGS = {"outer_skin": 1, "inner_skin": 2, "subcutaneous": 3, "nail": 4, "bone": 10, "symmetry": 11}  # gmsh_mesh's
COARSE_MESH = DATA / "fingertip_0.8mm.msh"  # tools/make_fingertip_mesh.py --size 0.8 --skin-size 0.4 -o ...


def gmsh_mesh(fm, groups=None, line_groups=None, tri=False) -> meshio.Mesh:
    """A meshio Mesh with gmsh physical groups from a FingertipMesh: one quad block per layer
    (or two triangles per quad with tri=True), bone and symmetry as line blocks."""
    groups = groups or {i: n for i, n in enumerate(LAYER_NAMES)}
    cells, phys, field = [], [], {}
    for lay, name in groups.items():
        q = fm.elem_nodes[fm.elem_layer == lay]
        if not len(q):
            continue
        field[name] = np.array([lay + 1, 2])
        if tri:
            cells.append(("triangle", np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])))
            phys.append(np.full(2 * len(q), lay + 1))
        else:
            cells.append(("quad", q))
            phys.append(np.full(len(q), lay + 1))
    lines = line_groups if line_groups is not None else {"bone": _chain_lines(fm, fm.bone_nodes)}
    if line_groups is None and len(fm.symmetry_nodes):
        lines["symmetry"] = _symmetry_lines(fm)
    for k, (name, seg) in enumerate(lines.items()):
        field[name] = np.array([10 + k, 1])
        cells.append(("line", seg))
        phys.append(np.full(len(seg), 10 + k))
    pts = np.column_stack([fm.node_X, np.zeros(len(fm.node_X))])
    return meshio.Mesh(pts, cells, cell_data={"gmsh:physical": phys, "gmsh:geometrical": phys}, field_data=field)


def _chain_lines(fm, nodes):
    """Element edges with both ends in `nodes` (the bone ring of the O-grid)."""
    s = set(nodes.tolist())
    e = np.stack([fm.elem_nodes, np.roll(fm.elem_nodes, -1, 1)], 2).reshape(-1, 2)
    keep = np.array([a in s and b in s for a, b in e])
    return np.unique(np.sort(e[keep], axis=1), axis=0)


def _symmetry_lines(fm):
    x = fm.node_X[:, 0]
    e = np.stack([fm.elem_nodes, np.roll(fm.elem_nodes, -1, 1)], 2).reshape(-1, 2)
    keep = (np.abs(x[e[:, 0]]) < 1e-15) & (np.abs(x[e[:, 1]]) < 1e-15)
    return np.unique(np.sort(e[keep], axis=1), axis=0)


def scene_with_mesh(path, *overrides, symmetry="none"):
    data = {"name": "imported", "symmetry": symmetry, "fingertip": {"mesh_file": str(path)}}
    return load_scene(data, list(overrides))


@pytest.fixture(scope="module")
def builtin_half():
    return build_fingertip_mesh(load_scene({}).fingertip, 0.8e-3, half=True)


@pytest.mark.parametrize("fmt", ["gmsh22", "vtu"])  # msh 4.1: the shipped gmsh files
def test_builtin_mesh_round_trips_through_a_file(tmp_path, builtin_half, fmt):
    path = tmp_path / f"ft.{'vtu' if fmt == 'vtu' else 'msh'}"
    meshio.write(path, gmsh_mesh(builtin_half), file_format=fmt, **({"binary": False} if fmt != "vtu" else {}))
    got = read_fingertip_mesh(path, half=True, tags=TAGS if fmt == "vtu" else None)  # a .vtu has no names
    ref = builtin_half
    np.testing.assert_allclose(got.node_X, ref.node_X, rtol=0, atol=1e-15)  # every node used: numbering kept
    key = lambda m: np.lexsort(np.sort(m.elem_nodes, 1).T)  # noqa: E731  (elements come grouped by layer)
    np.testing.assert_array_equal(np.sort(got.elem_nodes, 1)[key(got)], np.sort(ref.elem_nodes, 1)[key(ref)])
    np.testing.assert_array_equal(got.elem_layer[key(got)], ref.elem_layer[key(ref)])
    np.testing.assert_array_equal(got.bone_nodes, np.sort(ref.bone_nodes))
    np.testing.assert_array_equal(got.surface_nodes, ref.surface_nodes)  # same chain, same start and sense
    np.testing.assert_array_equal(got.symmetry_nodes, ref.symmetry_nodes)
    assert not got.surface_closed
    # depth: distance to the surface; the O-grid's is along its mesh lines (equal on the skin rays)
    skin = ref.node_depth < 1.36e-3 + 1e-12
    np.testing.assert_allclose(got.node_depth[skin], ref.node_depth[skin], atol=2e-5)


def test_imported_builtin_mesh_gives_the_builtin_force(tmp_path, builtin_half):
    """Same nodes and elements through the file: the same curve to round-off (element order differs)."""
    path = tmp_path / "ft.msh"
    meshio.write(path, gmsh_mesh(builtin_half), file_format="gmsh22", binary=False)
    sets = ["mesh.element_size=0.8e-3", "loading.increments=3", "loading.max_displacement=1.5e-3"]
    base = load_scene(SCENES / "single_bubble.yaml", ["symmetry=half", *sets])
    own = dataclasses.replace(
        base, fingertip=dataclasses.replace(load_scene({}).fingertip, mesh_file=str(path), mesh_scale=1.0)
    )
    a, b = tisim.simulate(base), tisim.simulate(own)
    init_taichi("cpu", "f64", 2)
    assert a.converged and b.converged
    np.testing.assert_allclose(b.force, a.force, rtol=1e-6, atol=1e-9)


def test_triangles_become_collapsed_quads_on_the_same_nodes(tmp_path, builtin_half):
    path = tmp_path / "tri.msh"
    meshio.write(path, gmsh_mesh(builtin_half, tri=True), file_format="gmsh22", binary=False)
    got = read_fingertip_mesh(path, half=True)
    ref = builtin_half
    assert len(got.elem_nodes) == 2 * len(ref.elem_nodes)
    assert np.all(got.elem_nodes[:, 2] == got.elem_nodes[:, 3])
    *_, area = element_geometry(got.node_X, got.elem_nodes)  # raises on a non-positive Gauss-point Jacobian
    *_, area_ref = element_geometry(ref.node_X, ref.elem_nodes)
    assert area.min() > 0 and area.sum() == pytest.approx(area_ref.sum(), rel=1e-12)
    np.testing.assert_array_equal(got.surface_nodes, ref.surface_nodes)  # the collapsed edge is not boundary
    np.testing.assert_array_equal(got.bone_nodes, np.sort(ref.bone_nodes))


def test_gmsh_mesh_of_the_same_geometry_gives_the_builtin_force_within_5_percent():
    """An unstructured gmsh mesh (0.8 mm at the bone, 0.4 mm along the skin) against the O-grid at
    0.8 mm, single bubble, 3 mm (measured -0.6 %)."""
    sets = ["mesh.element_size=0.8e-3", "loading.increments=5"]
    own = load_scene(SCENES / "own_mesh.yaml", [*sets, f"fingertip.mesh_file={COARSE_MESH}"])
    a = tisim.simulate(load_scene(SCENES / "single_bubble.yaml", sets))
    b = tisim.simulate(own)
    init_taichi("cpu", "f64", 2)
    assert a.converged and b.converged
    assert b.force[-1] == pytest.approx(a.force[-1], rel=0.05)


@pytest.mark.slow
def test_shipped_example_mesh_gives_the_builtin_force_within_5_percent():
    """The acceptance example: scenes/own_mesh.yaml (gmsh, 0.3 mm) against scenes/single_bubble.yaml."""
    a = tisim.simulate(load_scene(SCENES / "single_bubble.yaml"))
    b = tisim.simulate(load_scene(SCENES / "own_mesh.yaml"))
    init_taichi("cpu", "f64", 2)
    assert b.force[-1] == pytest.approx(a.force[-1], rel=0.05)


def test_example_scene_validates_and_resolves_the_mesh_path():
    scene = load_scene(SCENES / "own_mesh.yaml")
    assert scene.fingertip.mesh_file == str((SCENES / "meshes" / "fingertip.msh").resolve())
    m = build_model(scene)
    assert m.n_elems > 1000 and m.node_X[: m.n_finger_nodes, 1].min() > 0  # placed on the bubble


def _bad(tmp_path, mesh: meshio.Mesh, name="bad.msh", fmt="gmsh22", symmetry="half"):
    path = tmp_path / name
    meshio.write(path, mesh, file_format=fmt, **({"binary": False} if fmt.startswith("gmsh") else {}))
    with pytest.raises(SceneError) as err:
        scene_with_mesh(path, symmetry=symmetry)
    msg = str(err.value)
    assert "\n" not in msg and "fingertip.mesh_file" in msg
    return msg


def test_missing_and_unknown_groups_fail_with_one_line(tmp_path, builtin_half):
    no_bone = gmsh_mesh(builtin_half, line_groups={"symmetry": _symmetry_lines(builtin_half)})
    assert "missing group(s) bone" in _bad(tmp_path, no_bone)
    renamed = gmsh_mesh(builtin_half, groups={0: "outer_skin", 1: "dermis", 2: "subcutaneous", 3: "nail"})
    assert "unknown group 'dermis'" in _bad(tmp_path, renamed)
    no_sym = gmsh_mesh(builtin_half, line_groups={"bone": _chain_lines(builtin_half, builtin_half.bone_nodes)})
    assert "needs a 'symmetry' line group" in _bad(tmp_path, no_sym)
    assert "symmetry is none" in _bad(tmp_path, gmsh_mesh(builtin_half), symmetry="none")
    assert "give fingertip.mesh_tags" in _bad(tmp_path, gmsh_mesh(builtin_half), name="names.vtu", fmt="vtu")
    m = gmsh_mesh(builtin_half)
    m.cell_data = {}
    assert "no cell tags" in _bad(tmp_path, m, name="plain.vtu", fmt="vtu")


def test_unsupported_cells_holes_and_unreadable_files_fail_with_one_line(tmp_path, builtin_half):
    m = gmsh_mesh(builtin_half)
    q = m.cells[0].data
    quad8 = np.column_stack([q, q])  # only the cell type matters here
    m2 = meshio.Mesh(m.points, [("quad8", quad8)] + [(c.type, c.data) for c in m.cells[1:]], field_data=m.field_data)
    m2.cell_data = {"gmsh:physical": [np.ones(len(quad8), int)] + m.cell_data["gmsh:physical"][1:]}
    m2.cell_data["gmsh:geometrical"] = m2.cell_data["gmsh:physical"]
    assert "unsupported cell type 'quad8'" in _bad(tmp_path, m2)

    # a hole: drop the subcutaneous elements next to one bone-free spot -> an extra boundary loop
    fm = builtin_half
    c = fm.node_X[fm.elem_nodes].mean(1)
    inner = np.flatnonzero(
        (fm.elem_layer == 2) & (fm.elem_depth > 2.5e-3) & (fm.elem_depth < 3.5e-3) & (c[:, 0] > 3e-3)
    )
    holed = dataclasses.replace(
        fm, elem_nodes=np.delete(fm.elem_nodes, inner[:1], 0), elem_layer=np.delete(fm.elem_layer, inner[:1])
    )
    assert "loops" in _bad(tmp_path, gmsh_mesh(holed))

    garbage = tmp_path / "garbage.msh"
    garbage.write_text("this is not a mesh\n")
    with pytest.raises(SceneError, match="cannot read as a mesh"):
        scene_with_mesh(garbage)
    with pytest.raises(SceneError, match="no such file"):
        scene_with_mesh(tmp_path / "absent.msh")


def test_mesh_tags_name_the_cells_of_a_vtu_file(tmp_path, builtin_half):
    path = tmp_path / "ft.vtu"
    meshio.write(path, gmsh_mesh(builtin_half))
    scene = scene_with_mesh(path, *(f"fingertip.mesh_tags.{k}={v}" for k, v in TAGS.items()), symmetry="half")
    assert build_model(scene).n_elems == len(builtin_half.elem_nodes)
    with pytest.raises(SceneError, match="tag 4, which names no group"):
        scene_with_mesh(
            path, *(f"fingertip.mesh_tags.{k}={v}" for k, v in TAGS.items() if k != "nail"), symmetry="half"
        )


def test_geometry_keys_beside_a_mesh_file_are_rejected():
    with pytest.raises(SceneError, match=r"fingertip\.bone: not used with fingertip\.mesh_file"):
        load_scene(SCENES / "own_mesh.yaml", ["fingertip.bone.width=5e-3"])
    with pytest.raises(SceneError, match=r"fingertip\.layers\.inner_skin\.thickness: not used"):
        load_scene(SCENES / "own_mesh.yaml", ["fingertip.layers.inner_skin.thickness=1e-3"])


def test_mesh_scale_scales_the_section():
    mm = read_fingertip_mesh(COARSE_MESH, 1e-3)
    m = read_fingertip_mesh(COARSE_MESH, 1.0)
    np.testing.assert_allclose(mm.node_X, 1e-3 * m.node_X)
    assert np.ptp(mm.node_X[:, 0]) == pytest.approx(16e-3, abs=5e-5)  # the nodes nearest x = +-8 mm
