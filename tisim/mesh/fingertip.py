"""Structured, layered quad mesh of the fingertip cross-section.

An O-grid between the outer ellipse and the rigid bone ellipse. Skin layers are
true normal offsets of the outer ellipse (their thicknesses are exact); the
subcutaneous tissue is filled by straight lines from the skin interface towards
the bone centre, ending on the bone (those lines cannot cross because the
interface is convex). Nodes are numbered ring by ring from the outer surface
inwards; along a ring the parameter runs counter-clockwise from the bottom
(palmar) point. The bone itself is not meshed: its surface ring is rigid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the scene's types annotate; the scene imports the mesh builders (no cycle)
    from ..scene import Fingertip

OUTER_SKIN, INNER_SKIN, SUBCUTANEOUS, NAIL = 0, 1, 2, 3
LAYER_NAMES = ("outer_skin", "inner_skin", "subcutaneous", "nail")
SOFT_TISSUE = (INNER_SKIN, SUBCUTANEOUS)


@dataclass(frozen=True)
class FingertipMesh:
    node_X: np.ndarray  # (N, 2) float, m: reference node positions
    node_depth: np.ndarray  # (N,) float, m: depth below the outer surface along the mesh line
    elem_nodes: np.ndarray  # (E, 4) int: counter-clockwise quad connectivity
    elem_layer: np.ndarray  # (E,) int: OUTER_SKIN, INNER_SKIN, SUBCUTANEOUS or NAIL
    bone_nodes: np.ndarray  # (Nb,) int: nodes on the rigid bone surface
    surface_nodes: np.ndarray  # (Ns,) int: outer surface, counter-clockwise
    surface_closed: bool  # False for a half model (the chain ends on x = 0)
    symmetry_nodes: np.ndarray  # (Nsym,) int: nodes on the symmetry line (half model), else empty

    @property
    def elem_depth(self) -> np.ndarray:
        """(E,) m: depth of each element centre below the outer surface."""
        return self.node_depth[self.elem_nodes].mean(axis=1)


def _ellipse_arclength_params(a: float, b: float, t0: float, t1: float, n: int) -> np.ndarray:
    """n+1 ellipse parameters in [t0, t1] evenly spaced in arc length."""
    t = np.linspace(t0, t1, 20001)
    ds = np.hypot(a * np.sin(t), b * np.cos(t))
    s = np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(t))])
    return np.interp(np.linspace(0.0, s[-1], n + 1), s, t)


def ellipse_perimeter(a: float, b: float) -> float:
    """Ramanujan's second approximation (relative error < 1e-9 for our aspect ratios)."""
    h = ((a - b) / (a + b)) ** 2
    return np.pi * (a + b) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))


def _subdivide(levels: list[float], thickness: float, h: float) -> list[float]:
    start = levels[-1]
    n = max(1, int(np.ceil(thickness / h - 1e-9)))
    return levels + [start + thickness * k / n for k in range(1, n + 1)]


def build_fingertip_mesh(ft: Fingertip, element_size: float, half: bool) -> FingertipMesh:
    """Layered O-grid quad mesh of the fingertip section, elements about `element_size` (m); with `half`,
    only the side x >= center_x. ValueError if the geometry cannot be meshed (inverted elements, bone in the skin)."""
    a, b = ft.width / 2.0, ft.height / 2.0
    h = element_size
    perim = ellipse_perimeter(a, b)
    if half:
        nseg = max(4, int(round(perim / 2.0 / h)))
        t = _ellipse_arclength_params(a, b, -np.pi / 2, np.pi / 2, nseg)
        nring = nseg + 1
    else:
        nseg = max(8, 2 * int(round(perim / 2.0 / h)))  # even: nodes at the bottom and top points
        t = _ellipse_arclength_params(a, b, -np.pi / 2, 3 * np.pi / 2, nseg)[:-1]
        nring = nseg

    outer = np.stack([a * np.cos(t), b * np.sin(t)], axis=1)
    normal = np.stack([b * np.cos(t), a * np.sin(t)], axis=1)  # outward normal of the ellipse
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)

    t_os = ft.layers.outer_skin.thickness
    t_is = ft.layers.inner_skin.thickness
    t_nail = ft.nail.thickness
    skin = t_os + t_is
    levels = _subdivide([0.0], t_os, h)
    if 0.0 < t_nail and abs(t_nail - t_os) > 1e-9:
        if t_nail < t_os:
            raise ValueError("nail thinner than the outer skin is not supported by the layered mesh")
        levels = _subdivide(levels, t_nail - t_os, h)
        levels = _subdivide(levels, skin - t_nail, h)
    else:
        levels = _subdivide(levels, t_is, h)
    levels = np.array(levels)

    interface = outer - skin * normal
    centre_b = np.array([0.0, ft.bone.offset_y])
    rel = interface - centre_b
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    ab, bb = ft.bone.width / 2.0, ft.bone.height / 2.0
    r_bone = 1.0 / np.sqrt((np.cos(phi) / ab) ** 2 + (np.sin(phi) / bb) ** 2)
    bone = centre_b + r_bone[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    sub_len = np.linalg.norm(interface - bone, axis=1)
    if np.any(np.linalg.norm(rel, axis=1) <= r_bone):
        raise ValueError("bone ellipse reaches the skin layers")
    nsub = max(2, int(np.ceil(sub_len.max() / h - 1e-9)))

    rings, depths = [], []
    for d in levels:
        rings.append(outer - d * normal)
        depths.append(np.full(nring, d))
    for k in range(1, nsub + 1):
        s = k / nsub
        rings.append(interface + s * (bone - interface))
        depths.append(skin + s * sub_len)
    node_X = np.concatenate(rings) + np.array([ft.center_x, 0.0])
    node_depth = np.concatenate(depths)
    if half:
        node_X[np.abs(node_X[:, 0] - ft.center_x) < 1e-12 * a, 0] = ft.center_x  # exactly on x = 0

    nr = len(rings)
    jj = np.arange(nseg)
    jn = (jj + 1) % nring
    elems, layers = [], []
    mid_angle = np.degrees(np.arctan2(outer[jj, 1] + outer[jn, 1], outer[jj, 0] + outer[jn, 0]))
    in_nail_arc = np.abs(mid_angle - 90.0) <= ft.nail.arc_deg / 2.0
    for i in range(nr - 1):
        quad = np.stack([i * nring + jj, i * nring + jn, (i + 1) * nring + jn, (i + 1) * nring + jj], axis=1)
        elems.append(quad)
        if i < len(levels) - 1:  # a skin ring
            depth_mid = 0.5 * (levels[i] + levels[i + 1])
            lay = np.full(nseg, OUTER_SKIN if depth_mid < t_os else INNER_SKIN)
            if t_nail > 0.0:
                lay[in_nail_arc & (depth_mid < t_nail)] = NAIL
        else:
            lay = np.full(nseg, SUBCUTANEOUS)
        layers.append(lay)
    elem_nodes = np.concatenate(elems).astype(np.int64)
    elem_layer = np.concatenate(layers).astype(np.int64)

    area = _signed_quad_area(node_X, elem_nodes)
    if np.any(area <= 0.0):
        raise ValueError(
            f"fingertip mesh has {int(np.sum(area <= 0))} inverted elements; try a smaller mesh.element_size"
        )

    surface = np.arange(nring)
    sym = (
        np.concatenate([np.arange(nr) * nring, np.arange(nr) * nring + nring - 1])
        if half
        else np.array([], dtype=np.int64)
    )
    return FingertipMesh(
        node_X=node_X,
        node_depth=node_depth,
        elem_nodes=elem_nodes,
        elem_layer=elem_layer,
        bone_nodes=np.arange((nr - 1) * nring, nr * nring),
        surface_nodes=surface,
        surface_closed=not half,
        symmetry_nodes=np.sort(sym).astype(np.int64),
    )


def _signed_quad_area(X: np.ndarray, quads: np.ndarray) -> np.ndarray:
    x, y = X[quads, 0], X[quads, 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)
