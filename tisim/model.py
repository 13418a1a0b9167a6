"""Builder: Scene -> immutable `Model` of numpy arrays (SI units, per unit depth).

Global node numbering: fingertip nodes first, then each bubble's membrane nodes.
Array names say their owner and content; the kernels take them by these names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .enums import (
    FLAG_MEMBRANE,
    FLAG_PLATE,
    FLAG_PROBE,
    FLAG_SKIN,
    FLAG_WALL,
    GROUP_BONE,
    GROUP_FREE,
    GROUP_SUPPORT,
    GROUP_SYMMETRY,
    MIRROR_FIRST,
    MIRROR_LAST,
    MIRROR_NONE,
)
from .mesh.bubble import BubbleGeometry, build_bubble_geometry
from .mesh.fingertip import LAYER_NAMES
from .mesh.section import section_mesh
from .materials import law_id
from .scene import Scene

_CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
_GAUSS = _CORNERS / np.sqrt(3.0)


@dataclass(frozen=True)
class Model:
    # nodes
    node_X: np.ndarray  # (N, 2) m: reference positions
    node_fixed: np.ndarray  # (N, 2) bool: dof held (bone, seams, symmetry, anchors)
    node_group: np.ndarray  # (N,) int: GROUP_* for reaction sums
    n_finger_nodes: int  # nodes [0, n_finger_nodes) belong to the fingertip
    # solid elements (quads)
    elem_nodes: np.ndarray  # (E, 4) int: counter-clockwise
    elem_material: np.ndarray  # (E,) int: row of material_params
    elem_layer: np.ndarray  # (E,) int: layer id (LAYER_NAMES)
    elem_grad: np.ndarray  # (E, 4, 4, 2) 1/m: dN_a/dX at Gauss point g, [e, g, a]
    elem_weight: np.ndarray  # (E, 4) m^2: Gauss weight * det(dX/dxi)
    elem_dX: np.ndarray  # (E, 4, 2) m: corner a minus corner 0, reference
    elem_area0: np.ndarray  # (E,) m^2: reference area
    elem_density: np.ndarray  # (E,) kg/m^3: mass density (dynamics)
    material_model: np.ndarray  # (M,) int: the law's id (`tisim.materials.LAWS` index)
    material_params: np.ndarray  # (M, 4): [c10, c01, K, 0] Pa or [mu, lambda, 0, 0] Pa
    # membranes
    seg_nodes: np.ndarray  # (S, 2) int: membrane segments, counter-clockwise
    seg_rest_length: np.ndarray  # (S,) m
    seg_tension_coeff: np.ndarray  # (S,) N/m: k_T = 2 (c10 + c01) t0
    seg_cell: np.ndarray  # (S,) int: gas cell the segment encloses
    seg_mass_per_length: np.ndarray  # (S,) kg/m^2: rho t0, mass per unit length and depth (dynamics)
    hinge_nodes: np.ndarray  # (H, 3) int: (a, b, c) around the bending node b
    hinge_rest: np.ndarray  # (H, 2): [rest turning angle rad, rest hinge length m]
    hinge_stiffness: np.ndarray  # (H,) N m: D * weight (weight 1/2 on the symmetry line)
    hinge_mirror: np.ndarray  # (H,) int: MIRROR_* ghost handling on x = 0
    # gas cells
    cell_seg_range: np.ndarray  # (C, 2) int: [first, end) segments of each cell
    cell_origin: np.ndarray  # (C, 2) m: origin for the area sum (x = 0 for split cells)
    cell_group: np.ndarray  # (C,) int: cells in one group share a pressure (group id = first cell)
    cell_perimeter: np.ndarray  # (C,) m: reference perimeter
    cell_report_factor: np.ndarray  # (C,) area factor to the full cell (2 for cells split by symmetry)
    # contact
    slave_node: np.ndarray  # (P,) int: surface nodes that are checked for contact
    slave_body: np.ndarray  # (P,) int: 0 fingertip, 1 + i bubble i
    slave_flags: np.ndarray  # (P,) int: FLAG_* masters each slave is checked against
    slave_length: np.ndarray  # (P,) m: tributary length
    slave_offset: np.ndarray  # (P,) m: half wall thickness (membranes) or 0
    slave_neighbors: np.ndarray  # (P, 2) int: previous and next node along the slave's surface (itself at chain ends)
    surf_seg_nodes: np.ndarray  # (Q, 2) int: skin segments [0, n_skin_seg), then membrane segments
    surf_seg_body: np.ndarray  # (Q,) int
    surf_seg_offset: np.ndarray  # (Q,) m
    n_skin_seg: int
    body_chain: np.ndarray  # (B, 3) int per body: [first node, count, 1 if its surface is a closed loop]
    penalty: float  # Pa/m: contact penalty per unit area
    # force gather: every element corner, segment end and hinge node owns one slot
    node_slot_start: np.ndarray  # (N + 1,) int
    node_slot_index: np.ndarray  # (n_slots,) int
    slot_seg_base: int
    slot_hinge_base: int
    n_slots: int
    # bookkeeping for placement and output
    solid_surface_nodes: np.ndarray  # (Ns,) int: outer surface of the solid body, counter-clockwise
    solid_surface_closed: bool
    elem_depth: np.ndarray  # (E,) m: depth of each element centre below the outer surface
    bubbles: tuple = field(default=())  # BubbleGeometry per bubble
    bubble_node_start: tuple = field(default=())  # global index of each bubble's first node
    bone_nodes: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    element_size: float = 0.0
    force_factor: float = 1.0  # 2 for a half model: reported forces are for the full model

    @property
    def n_nodes(self) -> int:
        """Number of nodes N (fingertip and membranes)."""
        return len(self.node_X)

    @property
    def n_elems(self) -> int:
        """Number of solid quad elements E."""
        return len(self.elem_nodes)

    @property
    def n_cells(self) -> int:
        """Number of gas cells C (one per bubble)."""
        return len(self.cell_seg_range)

    @property
    def has_solid(self) -> bool:
        """True if the model has a fingertip mesh (False with `fingertip: null`, e.g. a rigid probe instead)."""
        return self.n_finger_nodes > 0

    def bubble_nodes(self, i: int) -> np.ndarray:
        """Global node indices of bubble `i`'s membrane, in chain order."""
        return self.bubble_node_start[i] + np.arange(len(self.bubbles[i].node_X))


@dataclass(frozen=True)
class SolidPart:
    """A quad mesh of the deformable body (the fingertip, or any verification block)."""

    node_X: np.ndarray  # (N, 2) m
    elem_nodes: np.ndarray  # (E, 4) int, counter-clockwise
    elem_layer: np.ndarray  # (E,) int: index into `materials`
    materials: tuple  # material block (`tisim.materials`) per layer id
    node_fixed: np.ndarray  # (N, 2) bool
    node_group: np.ndarray  # (N,) int: GROUP_*
    surface_nodes: np.ndarray  # outer surface chain, counter-clockwise
    surface_closed: bool
    bone_nodes: np.ndarray  # nodes carrying the prescribed displacement
    elem_depth: np.ndarray  # (E,) m


def fingertip_part(ft, element_size: float, half: bool, bottom: float) -> SolidPart:
    """The layered fingertip mesh (built in, or from `ft.mesh_file`) with its lowest point at y = `bottom`."""
    fm = section_mesh(ft, element_size, half)
    X = fm.node_X + np.array([0.0, bottom - fm.node_X[:, 1].min()])
    n = len(X)
    fixed = np.zeros((n, 2), bool)
    group = np.full(n, GROUP_FREE)
    fixed[fm.symmetry_nodes, 0] = True
    group[fm.symmetry_nodes] = GROUP_SYMMETRY
    fixed[fm.bone_nodes] = True
    group[fm.bone_nodes] = GROUP_BONE
    lay = ft.layers
    mats = (lay.outer_skin.material, lay.inner_skin.material, lay.subcutaneous.material, ft.nail.material)
    return SolidPart(
        X,
        fm.elem_nodes,
        fm.elem_layer,
        mats,
        fixed,
        group,
        fm.surface_nodes,
        fm.surface_closed,
        fm.bone_nodes,
        fm.elem_depth,
    )


def _material_row(mat) -> tuple[int, list[float]]:
    return law_id(mat), mat.row()


def element_geometry(X: np.ndarray, quads: np.ndarray):
    """Reference gradients dN/dX at the 2x2 Gauss points, weights and corner offsets."""
    Xe = X[quads]  # (E, 4, 2)
    grad = np.zeros((len(quads), 4, 4, 2))
    weight = np.zeros((len(quads), 4))
    for g, (xi, eta) in enumerate(_GAUSS):
        dn = 0.25 * np.stack(
            [_CORNERS[:, 0] * (1 + _CORNERS[:, 1] * eta), _CORNERS[:, 1] * (1 + _CORNERS[:, 0] * xi)], axis=1
        )  # (4, 2) dN/dxi
        J0 = np.einsum("eai,aj->eij", Xe, dn)  # dX/dxi
        det = np.linalg.det(J0)
        if np.any(det <= 0):
            raise ValueError("a quad has a non-positive Jacobian at a Gauss point")
        grad[:, g] = np.einsum("eji,aj->eai", np.linalg.inv(J0), dn)
        weight[:, g] = det
    dX = Xe - Xe[:, :1]
    x, y = dX[..., 0], dX[..., 1]
    area = 0.5 * np.sum(x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y, axis=1)
    return grad, weight, dX, area


def turning_angle(xa, xb, xc):
    """Signed angle (rad, counter-clockwise positive) from segment xa->xb to xb->xc, for (..., 2) arrays."""
    e1, e2 = xb - xa, xc - xb
    return np.arctan2(e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0], np.sum(e1 * e2, axis=-1))


def build_model(scene: Scene) -> Model:
    """Discretise a scene: fingertip mesh placed touching the undeformed bubbles (or the plate)."""
    h = scene.mesh.element_size
    geoms = [build_bubble_geometry(b, h, scene.half) for b in scene.bubbles]
    top = max(
        [float(np.max(g.node_X[:, 1])) + b.membrane.thickness / 2 for g, b in zip(geoms, scene.bubbles) if g.on_plate]
        + [0.0]
    )
    ft = scene.fingertip
    solid = fingertip_part(ft, h, scene.half, top) if ft is not None else None
    return assemble(
        solid,
        list(zip(geoms, scene.bubbles)),
        element_size=h,
        half=scene.half,
        gas_connected=scene.gas.connected,
        penalty_scale=scene.contact.penalty_scale,
        with_probe=scene.probe is not None,
    )


def assemble(
    solid: SolidPart | None,
    bubbles: list,
    *,
    element_size: float,
    half: bool = False,
    gas_connected: bool = False,
    penalty_scale: float = 1.0,
    with_probe: bool = False,
) -> Model:
    """Global arrays from a solid part and (BubbleGeometry, Bubble) pairs."""
    h = element_size
    X_parts, fixed_parts, group_parts = [], [], []
    mats_model, mats_params = [], []
    if solid is not None:
        nf = len(solid.node_X)
        X_parts.append(solid.node_X)
        fixed_parts.append(solid.node_fixed)
        group_parts.append(solid.node_group)
        for mat in solid.materials:
            mm, pp = _material_row(mat)
            mats_model.append(mm)
            mats_params.append(pp)
        elem_nodes = np.asarray(solid.elem_nodes, np.int64)
        elem_layer = np.asarray(solid.elem_layer, np.int64)
        grad, weight, dX, area0 = element_geometry(solid.node_X, elem_nodes)
    else:
        nf = 0
        elem_nodes = np.zeros((0, 4), np.int64)
        elem_layer = np.zeros(0, np.int64)
        grad, weight, dX, area0 = np.zeros((0, 4, 4, 2)), np.zeros((0, 4)), np.zeros((0, 4, 2)), np.zeros(0)
    if not mats_model:
        mats_model, mats_params = [0], [[0.0, 0.0, 0.0, 0.0]]  # no solids: a placeholder row

    # --- bubbles
    starts, seg_nodes, seg_l0, seg_kt, seg_cell, seg_rho_t = [], [], [], [], [], []
    h_nodes, h_rest, h_k, h_mir = [], [], [], []
    cell_range, cell_origin, cell_perim, cell_factor = [], [], [], []
    offset = nf
    for ci, (g, b) in enumerate(bubbles):
        n = len(g.node_X)
        starts.append(offset)
        idx = offset + np.arange(n)
        fixed = np.zeros((n, 2), bool)
        group = np.full(n, GROUP_FREE)
        if g.on_plate:
            if b.base == "bonded":
                fixed[g.base_nodes] = True
                group[g.base_nodes] = GROUP_SUPPORT
            elif b.base == "seams":
                fixed[g.seam_nodes] = True
                group[g.seam_nodes] = GROUP_SUPPORT
            elif g.anchor_node >= 0:
                fixed[g.anchor_node, 0] = True
                group[g.anchor_node] = GROUP_SUPPORT
        if not g.closed:
            for end in (0, n - 1):
                fixed[end, 0] = True
                if group[end] == GROUP_FREE:
                    group[end] = GROUP_SYMMETRY
        X_parts.append(g.node_X)
        fixed_parts.append(fixed)
        group_parts.append(group)

        nseg = n if g.closed else n - 1
        s_first = len(seg_nodes)
        nxt = (np.arange(nseg) + 1) % n
        seg_nodes.extend(np.stack([idx[:nseg], idx[nxt]], axis=1).tolist())
        l0 = np.linalg.norm(g.node_X[nxt] - g.node_X[:nseg], axis=1)
        seg_l0.extend(l0.tolist())
        mat = b.membrane.material
        seg_kt.extend([2.0 * (mat.c10 + mat.c01) * b.membrane.thickness] * nseg)
        seg_cell.extend([ci] * nseg)
        seg_rho_t.extend([mat.density * b.membrane.thickness] * nseg)
        cell_range.append([s_first, s_first + nseg])
        cell_origin.append([float(g.node_X[:, 0].mean()) if g.closed else 0.0, float(g.node_X[:, 1].mean())])
        cell_perim.append(float(l0.sum()))
        cell_factor.append(1.0 if g.closed else 2.0)
        if b.membrane.bending:
            hn, hr, hk, hm = _hinges(g, idx, mat.shear_modulus * b.membrane.thickness**3 / 3.0)
            h_nodes.extend(hn)
            h_rest.extend(hr)
            h_k.extend(hk)
            h_mir.extend(hm)
        offset += n

    node_X = np.concatenate(X_parts) if X_parts else np.zeros((0, 2))
    node_fixed = np.concatenate(fixed_parts) if fixed_parts else np.zeros((0, 2), bool)
    node_group = np.concatenate(group_parts) if group_parts else np.zeros(0, np.int64)
    S, H, C = len(seg_nodes), len(h_nodes), len(cell_range)
    seg_nodes = np.array(seg_nodes, np.int64).reshape(S, 2)
    hinge_nodes = np.array(h_nodes, np.int64).reshape(H, 3)
    cell_group = np.zeros(C, np.int64) if gas_connected else np.arange(C)

    # --- contact surfaces: skin chain first, then the membrane segments
    surf_nodes, surf_body, surf_off = [], [], []
    sl_node, sl_body, sl_flags, sl_len, sl_off, sl_nb = [], [], [], [], [], []
    n_skin_seg = 0
    if solid is not None and len(solid.surface_nodes):
        chain = np.asarray(solid.surface_nodes, np.int64)
        pairs = (
            np.stack([chain, np.roll(chain, -1)], 1) if solid.surface_closed else np.stack([chain[:-1], chain[1:]], 1)
        )
        n_skin_seg = len(pairs)
        surf_nodes.extend(pairs.tolist())
        surf_body.extend([0] * n_skin_seg)
        surf_off.extend([0.0] * n_skin_seg)
        sl_node.extend(chain.tolist())
        sl_body.extend([0] * len(chain))
        sl_flags.extend([FLAG_PLATE | (FLAG_MEMBRANE if bubbles else 0)] * len(chain))
        sl_len.extend(_tributary(node_X, pairs, nf)[chain].tolist())
        sl_off.extend([0.0] * len(chain))
        sl_nb.extend(_chain_neighbors(chain, solid.surface_closed).tolist())
    for ci, (g, b) in enumerate(bubbles):
        s0, s1 = cell_range[ci]
        pairs = seg_nodes[s0:s1]
        surf_nodes.extend(pairs.tolist())
        surf_body.extend([ci + 1] * len(pairs))
        surf_off.extend([b.membrane.thickness / 2] * len(pairs))
        idx = starts[ci] + np.arange(len(g.node_X))
        flags = np.full(
            len(idx),
            FLAG_MEMBRANE
            | (FLAG_PLATE if g.on_plate else 0)
            | (FLAG_SKIN if solid is not None else 0)
            | (FLAG_PROBE if with_probe else 0),
        )
        if half:
            on_sym = node_fixed[idx, 0] & (node_group[idx] == GROUP_SYMMETRY)
            flags[~on_sym] |= FLAG_WALL
        sl_node.extend(idx.tolist())
        sl_body.extend([ci + 1] * len(idx))
        sl_flags.extend(flags.tolist())
        sl_len.extend(_tributary(node_X, pairs, len(node_X))[idx].tolist())
        sl_off.extend([b.membrane.thickness / 2] * len(idx))
        sl_nb.extend(_chain_neighbors(idx, g.closed).tolist())
    body_chain = [[0, nf, 1 if (solid is not None and solid.surface_closed) else 0]] + [
        [s, len(g.node_X), 1 if g.closed else 0] for s, (g, _) in zip(starts, bubbles)
    ]

    # penalty from the stiffest contacting surface: membrane 4 mu (plane-strain E'), or the solid's outer layer
    moduli = [4.0 * b.membrane.material.shear_modulus for _, b in bubbles]
    if solid is not None and len(solid.surface_nodes):
        outer = solid.materials[int(np.bincount(elem_layer[np.isin(elem_nodes, solid.surface_nodes).any(1)]).argmax())]
        moduli.append(outer.plane_strain_modulus)
    penalty = penalty_scale * max(moduli + [1.0]) / h

    # --- gather lists: every element corner, segment end and hinge node owns one force slot
    E = len(elem_nodes)
    owners = np.concatenate([elem_nodes.ravel(), seg_nodes.ravel(), hinge_nodes.ravel()]).astype(np.int64)
    order = np.argsort(owners, kind="stable")
    counts = np.bincount(owners, minlength=len(node_X))

    return Model(
        node_X=node_X,
        node_fixed=node_fixed,
        node_group=node_group,
        n_finger_nodes=nf,
        elem_nodes=elem_nodes,
        elem_material=elem_layer.copy(),
        elem_layer=elem_layer,
        elem_grad=grad,
        elem_weight=weight,
        elem_dX=dX,
        elem_area0=area0,
        elem_density=(np.array([solid.materials[k].density for k in elem_layer]) if solid is not None else np.zeros(0)),
        material_model=np.array(mats_model, np.int64),
        material_params=np.array(mats_params, float),
        seg_nodes=seg_nodes,
        seg_rest_length=np.array(seg_l0),
        seg_tension_coeff=np.array(seg_kt),
        seg_cell=np.array(seg_cell, np.int64),
        seg_mass_per_length=np.array(seg_rho_t),
        hinge_nodes=hinge_nodes,
        hinge_rest=np.array(h_rest).reshape(H, 2),
        hinge_stiffness=np.array(h_k),
        hinge_mirror=np.array(h_mir, np.int64),
        cell_seg_range=np.array(cell_range, np.int64).reshape(C, 2),
        cell_origin=np.array(cell_origin).reshape(C, 2),
        cell_group=cell_group,
        cell_perimeter=np.array(cell_perim),
        cell_report_factor=np.array(cell_factor),
        slave_node=np.array(sl_node, np.int64),
        slave_body=np.array(sl_body, np.int64),
        slave_flags=np.array(sl_flags, np.int64),
        slave_length=np.array(sl_len),
        slave_offset=np.array(sl_off),
        slave_neighbors=np.array(sl_nb, np.int64).reshape(-1, 2),
        surf_seg_nodes=np.array(surf_nodes, np.int64).reshape(-1, 2),
        surf_seg_body=np.array(surf_body, np.int64),
        surf_seg_offset=np.array(surf_off),
        n_skin_seg=n_skin_seg,
        body_chain=np.array(body_chain, np.int64),
        penalty=penalty,
        node_slot_start=np.concatenate([[0], np.cumsum(counts)]),
        node_slot_index=order,
        slot_seg_base=4 * E,
        slot_hinge_base=4 * E + 2 * S,
        n_slots=len(owners),
        solid_surface_nodes=np.asarray(solid.surface_nodes, np.int64) if solid is not None else np.zeros(0, np.int64),
        solid_surface_closed=bool(solid.surface_closed) if solid is not None else False,
        elem_depth=np.asarray(solid.elem_depth, float) if solid is not None else np.zeros(0),
        bubbles=tuple(g for g, _ in bubbles),
        bubble_node_start=tuple(starts),
        bone_nodes=np.asarray(solid.bone_nodes, np.int64) if solid is not None else np.zeros(0, np.int64),
        element_size=h,
        force_factor=2.0 if half else 1.0,
    )


def _hinges(g: BubbleGeometry, idx: np.ndarray, d_bend: float):
    """Bending hinges of one membrane chain; at chain ends on the symmetry line the missing
    neighbour is the mirror image of the existing one and the hinge counts half."""
    n = len(g.node_X)
    X = g.node_X
    ib = np.arange(n)
    mir = np.full(n, MIRROR_NONE)
    w = np.ones(n)
    if g.closed:
        ia, ic = (ib - 1) % n, (ib + 1) % n
    else:
        ia = np.concatenate([[1], np.arange(n - 2), [n - 2]])
        ic = np.concatenate([[1], np.arange(2, n), [n - 2]])
        mir[0], mir[-1] = MIRROR_FIRST, MIRROR_LAST
        w[[0, -1]] = 0.5
    xa, xb, xc = X[ia].copy(), X[ib], X[ic].copy()
    m1, m2 = mir == MIRROR_FIRST, mir == MIRROR_LAST
    xa[m1] = xc[m1] * [-1.0, 1.0]
    xc[m2] = xa[m2] * [-1.0, 1.0]
    theta0 = turning_angle(xa, xb, xc)
    lbar = 0.5 * (np.linalg.norm(xb - xa, axis=1) + np.linalg.norm(xc - xb, axis=1))
    return (
        np.stack([idx[ia], idx[ib], idx[ic]], 1).tolist(),
        np.stack([theta0, lbar], 1).tolist(),
        (d_bend * w).tolist(),
        mir.tolist(),
    )


def _chain_neighbors(chain: np.ndarray, closed: bool) -> np.ndarray:
    prev, nxt = np.roll(chain, 1), np.roll(chain, -1)
    if not closed:
        prev[0], nxt[-1] = chain[0], chain[-1]
    return np.stack([prev, nxt], axis=1)


def _tributary(X: np.ndarray, pairs: np.ndarray, n: int) -> np.ndarray:
    """Half the reference length of the segments meeting at each node."""
    L = np.linalg.norm(X[pairs[:, 1]] - X[pairs[:, 0]], axis=1)
    t = np.zeros(n)
    np.add.at(t, pairs[:, 0], 0.5 * L)
    np.add.at(t, pairs[:, 1], 0.5 * L)
    return t


__all__ = ["Model", "SolidPart", "assemble", "build_model", "fingertip_part", "LAYER_NAMES"]
