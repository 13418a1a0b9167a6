"""A fingertip section read from a mesh file (gmsh `.msh`, or `.vtu`) through meshio.

Named groups say what each cell is: the 2-D groups `outer_skin`, `inner_skin`,
`subcutaneous` and (optional) `nail` hold the elements of each layer; the 1-D
group `bone` holds the line cells of the rigid bone surface; a half model also
needs the 1-D group `symmetry` on x = 0. In a `.msh` file these are gmsh
physical groups (names and tags). A `.vtu` holds only integer tags, in the cell
data `gmsh:physical` (as `meshio convert` writes it) or `CellEntityIds`; the
scene's `fingertip.mesh_tags` then says which tag is which group.

First-order quads are used as they are (turned counter-clockwise); a triangle
becomes a collapsed quad (a, b, c, c), integrated at the same 2x2 Gauss points:
fine for the few transition cells a recombined gmsh mesh keeps, stiff for an
all-triangle mesh (recombine it: gmsh `Mesh.RecombineAll`). The outer surface
is the mesh boundary that is neither bone nor symmetry line; it must be one
chain. Node depths are distances to that surface.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np

from .fingertip import LAYER_NAMES, FingertipMesh

LINE_GROUPS = ("bone", "symmetry")
REQUIRED_GROUPS = ("outer_skin", "inner_skin", "subcutaneous", "bone")
TAG_ARRAYS = ("gmsh:physical", "CellEntityIds")  # gmsh physical tags as meshio reads them; VTK's convention
AREA_CELLS, LINE_CELLS, IGNORED_CELLS = ("quad", "triangle"), ("line",), ("vertex",)


class MeshFileError(ValueError):
    """A mesh file that cannot describe a fingertip; the message says what is wrong."""


def read_fingertip_mesh(
    path: str | Path, scale: float = 1.0, half: bool = False, center_x: float = 0.0, tags: dict | None = None
):
    """The `FingertipMesh` in a mesh file: coordinates times `scale` (m per file unit),
    shifted by `center_x`; `half`: the section right of its symmetry line x = 0;
    `tags`: group name -> cell tag, for files without group names."""
    import meshio

    path = Path(path)
    if not path.is_file():
        raise MeshFileError(f"no such file: {path}")
    try:
        chatter = io.StringIO()
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):  # meshio prints
            mesh = meshio.read(path)
    except (Exception, SystemExit) as exc:  # meshio raises many kinds for bad files, and exits on some
        why = str(exc) if not isinstance(exc, SystemExit) else " ".join(chatter.getvalue().split())
        raise MeshFileError(f"{path.name}: cannot read as a mesh ({why or type(exc).__name__})") from None

    names = {int(t): n for n, t in tags.items()} if tags else _group_names(mesh, path)
    key = next((k for k in TAG_ARRAYS if k in mesh.cell_data), None)
    if key is None:
        raise MeshFileError(f"{path.name}: no cell tags (cell data {' or '.join(TAG_ARRAYS)}); expected {_expected()}")
    if not names:
        raise MeshFileError(f"{path.name}: the cell tags have no group names; give fingertip.mesh_tags")
    tags = mesh.cell_data[key]
    pts = np.asarray(mesh.points, float)
    if pts.shape[1] > 2 and np.any(np.abs(pts[:, 2]) > 1e-9 * np.ptp(pts[:, :2])):
        raise MeshFileError(f"{path.name}: points with z != 0; expected a plane section in z = 0")

    quads, quad_layer, tris, tri_layer, lines = [], [], [], [], {g: [] for g in LINE_GROUPS}
    for block, block_tags in zip(mesh.cells, tags):
        kind = block.type
        if kind in IGNORED_CELLS:
            continue
        for tag in np.unique(block_tags):
            name = names.get(int(tag))
            if name is None:
                raise MeshFileError(f"{path.name}: {kind} cells with tag {int(tag)}, which names no group")
            cells = np.asarray(block.data, np.int64)[block_tags == tag]
            if kind in AREA_CELLS and name in LAYER_NAMES:
                (quads if kind == "quad" else tris).append(cells)
                (quad_layer if kind == "quad" else tri_layer).append(np.full(len(cells), LAYER_NAMES.index(name)))
            elif kind in LINE_CELLS and name in LINE_GROUPS:
                lines[name].append(cells)
            elif kind in AREA_CELLS + LINE_CELLS:
                want = "a layer (" + ", ".join(LAYER_NAMES) + ")" if kind in AREA_CELLS else "bone or symmetry"
                raise MeshFileError(f"{path.name}: {kind} cells in group '{name}'; expected {want}")
            else:
                raise MeshFileError(
                    f"{path.name}: unsupported cell type '{kind}' (group '{name}'); expected first-order "
                    "quad or triangle cells and line cells"
                )
    present = {LAYER_NAMES[int(k[0])] for k in quad_layer + tri_layer if len(k)} | {g for g in lines if lines[g]}
    missing = [g for g in REQUIRED_GROUPS if g not in present]
    if missing:
        raise MeshFileError(f"{path.name}: missing group(s) {', '.join(missing)}; expected {_expected()}")
    if half and not lines["symmetry"]:
        raise MeshFileError(f"{path.name}: symmetry: half needs a 'symmetry' line group on x = 0")
    if not half and lines["symmetry"]:
        raise MeshFileError(f"{path.name}: has a 'symmetry' group but the scene's symmetry is none")

    elem = np.concatenate(quads) if quads else np.zeros((0, 4), np.int64)
    layer = np.concatenate(quad_layer) if quad_layer else np.zeros(0, np.int64)
    bone = np.concatenate(lines["bone"])
    sym = np.concatenate(lines["symmetry"]) if lines["symmetry"] else np.zeros((0, 2), np.int64)
    X = pts[:, :2] * scale
    elem = _counter_clockwise(X, elem, path)
    if tris:  # collapsed quads (a, b, c, c)
        tri = _counter_clockwise(X, np.concatenate(tris), path)
        elem = np.concatenate([elem, tri[:, [0, 1, 2, 2]]])
        layer = np.concatenate([layer, *tri_layer])
    X, elem, bone, sym = _drop_unused(X, elem, bone, sym, path)
    X = X + np.array([center_x, 0.0])

    bone_nodes = np.unique(bone)
    sym_nodes = np.unique(sym)
    edges = _boundary_edges(elem)
    _check_on_boundary(bone, edges, "bone", path)
    if half:
        _check_on_boundary(sym, edges, "symmetry", path)
        off = np.abs(X[sym_nodes, 0] - center_x)
        if off.max() > 1e-9 * np.ptp(X[:, 1]):
            raise MeshFileError(f"{path.name}: symmetry nodes up to {off.max():.3g} m off the line x = 0")
    surface = _surface_chain(X, edges, set(bone_nodes.tolist()), set(sym_nodes.tolist()), half, path)
    depth = _distance_to_chain(X, X[surface], closed=not half)
    return FingertipMesh(
        node_X=X,
        node_depth=depth,
        elem_nodes=elem,
        elem_layer=layer.astype(np.int64),
        bone_nodes=bone_nodes,
        surface_nodes=surface,
        surface_closed=not half,
        symmetry_nodes=sym_nodes,
    )


def _expected() -> str:
    return (
        "2-D groups outer_skin, inner_skin, subcutaneous [, nail] and 1-D groups bone [, symmetry] "
        "(gmsh physical groups; see docs/model.md, own meshes)"
    )


def _group_names(mesh, path: Path) -> dict[int, str]:
    """Physical tag -> name, from meshio's field data (name -> [tag, dimension])."""
    names = {}
    for name, value in (mesh.field_data or {}).items():
        v = np.asarray(value).ravel()
        if len(v) >= 1 and name in LAYER_NAMES + LINE_GROUPS:
            names[int(v[0])] = name
        elif len(v) >= 1:
            raise MeshFileError(f"{path.name}: unknown group '{name}'; expected {', '.join(LAYER_NAMES + LINE_GROUPS)}")
    return names


def _drop_unused(X, elem, bone, sym, path):
    """Renumber onto the nodes the elements use (gmsh files also hold geometry points)."""
    used = np.unique(elem)
    if not np.all(np.isin(np.unique(bone), used)):
        raise MeshFileError(f"{path.name}: bone line cells use nodes that belong to no element")
    new = np.full(len(X), -1, np.int64)
    new[used] = np.arange(len(used))
    return X[used], new[elem], new[bone], new[sym]


def _counter_clockwise(X, elem, path):
    """Cells (quads or triangles) turned counter-clockwise; degenerate or non-convex ones rejected."""
    x, y = X[elem, 0], X[elem, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y, axis=1)
    elem = np.where((area < 0)[:, None], elem[:, ::-1], elem)
    e = X[np.roll(elem, -1, 1)] - X[elem]  # corner edge vectors
    turn = e[..., 0] * np.roll(e[..., 1], -1, 1) - e[..., 1] * np.roll(e[..., 0], -1, 1)
    bad = np.nonzero(np.any(turn <= 0.0, axis=1))[0]
    if len(bad):
        k = int(bad[0])
        raise MeshFileError(
            f"{path.name}: {len(bad)} cell(s) degenerate or not convex (first: cell {k} at "
            f"({X[elem[k], 0].mean():.4g}, {X[elem[k], 1].mean():.4g}) m)"
        )
    return elem


def _boundary_edges(elem) -> np.ndarray:
    """Directed edges (a, b) used by one element only, in the elements' counter-clockwise sense."""
    e = np.stack([elem, np.roll(elem, -1, 1)], axis=2).reshape(-1, 2)
    e = e[e[:, 0] != e[:, 1]]  # the collapsed edge of a triangle
    key = np.sort(e, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return e[cnt[inv.ravel()] == 1]


def _check_on_boundary(lines, edges, group, path):
    bnd = {tuple(sorted(map(int, e))) for e in edges}
    off = [tuple(map(int, ln)) for ln in lines if tuple(sorted(map(int, ln))) not in bnd]
    if off:
        raise MeshFileError(f"{path.name}: {len(off)} '{group}' line(s) are not on the boundary of the elements")


def _surface_chain(X, edges, bone, sym, half, path) -> np.ndarray:
    """The outer surface as one node chain, counter-clockwise (from the bottom point or, in a
    half model, from the lower symmetry node)."""

    def on(e, group):
        return int(e[0]) in group and int(e[1]) in group

    outer = [(int(a), int(b)) for a, b in edges if not on((a, b), bone) and not (half and on((a, b), sym))]
    if not outer:
        raise MeshFileError(f"{path.name}: no outer surface (every boundary edge is bone or symmetry)")
    nxt = dict(outer)
    if len(nxt) != len(outer) or len({b for _, b in outer}) != len(outer):
        raise MeshFileError(f"{path.name}: the outer surface branches (a node on more than two boundary edges)")
    starts = sorted(set(nxt) - {b for _, b in outer})
    if half:
        if len(starts) != 1:
            raise MeshFileError(
                f"{path.name}: the outer surface is {max(len(starts), 1)} separate chains; expected one from the "
                "symmetry line around to it"
            )
        start = starts[0]
    else:
        if starts:
            raise MeshFileError(f"{path.name}: the outer surface is not closed; a full model needs a closed section")
        start = min(nxt, key=lambda n: (X[n, 1], abs(X[n, 0])))
    chain = [start]
    while chain[-1] in nxt and len(chain) <= len(outer):
        n = nxt[chain[-1]]
        if n == start:
            break
        chain.append(n)
    n_edges = len(chain) - (1 if half else 0)
    if n_edges != len(outer):
        raise MeshFileError(
            f"{path.name}: the boundary besides the bone{' and symmetry line' if half else ''} forms "
            f"{len(outer) - n_edges + 1} or more loops; expected the outer surface only (a hole, or duplicate nodes?)"
        )
    return np.array(chain, np.int64)


def _distance_to_chain(P, C, closed: bool) -> np.ndarray:
    """(N,) distance of each point to the polyline C."""
    a = C if closed else C[:-1]
    b = np.roll(C, -1, 0) if closed else C[1:]
    ab = b - a
    out = np.empty(len(P))
    chunk = max(1, 2_000_000 // max(len(a), 1))  # bounded memory for large meshes
    for s in range(0, len(P), chunk):
        p = P[s : s + chunk]
        t = np.clip(np.einsum("nsi,si->ns", p[:, None] - a[None], ab) / np.sum(ab * ab, axis=1), 0.0, 1.0)
        q = a[None] + t[..., None] * ab[None]
        out[s : s + chunk] = np.min(np.linalg.norm(p[:, None] - q, axis=2), axis=1)
    return out
