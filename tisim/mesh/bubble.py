"""Undeformed membrane loops of the bubbles (mid-line of the wall).

Each bubble is a counter-clockwise chain of nodes. A full bubble is a closed
loop; in a half model a bubble centred on x = 0 becomes an open chain whose two
end nodes lie on the symmetry line. The base film lies on the plate with its
mid-line at y = t0/2, so the wall's outer surface just touches the plate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the scene's types annotate; the scene imports the mesh builders (no cycle)
    from ..scene import Bubble


@dataclass(frozen=True)
class BubbleGeometry:
    node_X: np.ndarray  # (n, 2) m: mid-line nodes, counter-clockwise
    closed: bool  # False: half chain with both ends on x = 0
    base_nodes: np.ndarray  # local indices of base-film nodes lying on the plate
    seam_nodes: np.ndarray  # local indices of the seams (dome meets base)
    anchor_node: int  # local node whose x is held for a free base (-1: none needed)
    on_plate: bool  # False for a free circle (no plate contact)


def _arc(c, r, a0, a1, n):
    ang = np.linspace(a0, a1, n + 1)
    return np.stack([c[0] + r * np.cos(ang), c[1] + r * np.sin(ang)], axis=1)


def _even(x: float, lo: int = 2) -> int:
    n = max(lo, int(np.ceil(x - 1e-9)))
    return n + (n % 2)


def _dome(b: Bubble, ds: float, half: bool) -> BubbleGeometry:
    w, h, cx = b.width, b.height, b.center_x
    y0 = b.membrane.thickness / 2.0
    r = (w * w / 4.0 + h * h) / (2.0 * h)
    c = np.array([cx, y0 + h - r])
    a_r = np.arctan2(y0 - c[1], w / 2.0)  # angle of the right seam seen from the arc centre
    a_l = np.pi - a_r
    nb = _even(w / ds, 4)
    na = _even(r * (a_l - a_r) / ds, 4)
    split = half and abs(cx) < 1e-12
    if split:
        base = np.stack([np.linspace(0.0, w / 2, nb // 2 + 1), np.full(nb // 2 + 1, y0)], axis=1)
        arc = _arc(c, r, a_r, np.pi / 2, na // 2)[1:]
        X = np.concatenate([base, arc])
        X[-1, 0] = 0.0
        nbase = nb // 2 + 1
        return BubbleGeometry(X, False, np.arange(nbase), np.array([nbase - 1]), -1, True)
    base = np.stack([np.linspace(cx - w / 2, cx + w / 2, nb + 1), np.full(nb + 1, y0)], axis=1)
    arc = _arc(c, r, a_r, a_l, na)[1:-1]
    X = np.concatenate([base, arc])
    return BubbleGeometry(X, True, np.arange(nb + 1), np.array([0, nb]), nb // 2, True)


def _circle(b: Bubble, ds: float, half: bool) -> BubbleGeometry:
    c = np.asarray(b.center, dtype=float)
    n = _even(2 * np.pi * b.radius / ds, 16)
    none = np.array([], dtype=np.int64)
    if half and abs(c[0]) < 1e-12:
        X = _arc(c, b.radius, -np.pi / 2, np.pi / 2, n // 2)
        X[[0, -1], 0] = 0.0
        return BubbleGeometry(X, False, none, none, -1, False)
    X = _arc(c, b.radius, -np.pi / 2, 3 * np.pi / 2, n)[:-1]
    return BubbleGeometry(X, True, none, none, -1, False)


def outline_crossing(ring: np.ndarray) -> tuple[int, int] | None:
    """The first pair (i, j), i < j, of segments ring[i] -> ring[i + 1] and ring[j] -> ring[j + 1]
    of a closed outline (ring[-1] == ring[0]) that cross or touch, else None. Neighbouring
    segments count when the second runs back along the first (a spike)."""
    seg = np.stack([ring[:-1], ring[1:]], 1)
    n = len(seg)
    scale = float(np.ptp(ring, axis=0).max()) or 1.0
    eps, tol = 1e-12 * scale * scale, 1e-12 * scale

    def orient(a, b, c):
        v = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        return 0.0 if abs(v) <= eps else v

    def within(a, b, c):  # c, collinear with a-b, lies on the segment
        return all(min(a[k], b[k]) - tol <= c[k] <= max(a[k], b[k]) + tol for k in range(2))

    for i in range(n):
        p, q = seg[i]
        for j in range(i + 1, n):
            r, t = seg[j]
            if j == i + 1 or (i == 0 and j == n - 1):  # neighbours share a node: only a spike counts
                a, s_, c = (p, q, t) if j == i + 1 else (r, t, q)
                if orient(a, s_, c) == 0.0 and float(np.dot(a - s_, c - s_)) > 0.0:
                    return i, j
                continue
            o1, o2, o3, o4 = orient(p, q, r), orient(p, q, t), orient(r, t, p), orient(r, t, q)
            if (o1 * o2 < 0 and o3 * o4 < 0) or any(
                o == 0.0 and within(*ab, c)
                for o, ab, c in ((o1, (p, q), r), (o2, (p, q), t), (o3, (r, t), p), (o4, (r, t), q))
            ):
                return i, j
    return None


def _polyline(b: Bubble, ds: float, half: bool) -> BubbleGeometry:
    P = np.asarray(b.points, dtype=float)
    split = half and abs(P[0, 0]) < 1e-12 and abs(P[-1, 0]) < 1e-12
    if not split and np.allclose(P[0], P[-1]):
        P = P[:-1]
    ring = P if split else np.concatenate([P, P[:1]])
    # a repeated point is a zero-length segment, which the crossing test cannot see between neighbours
    scale = float(np.ptp(ring, axis=0).max()) or 1.0
    short = np.flatnonzero(np.linalg.norm(np.diff(ring, axis=0), axis=1) <= 1e-9 * scale)
    if short.size:
        k = int(short[0])
        raise ValueError(
            f"the outline crosses or touches itself: points[{k}] and points[{(k + 1) % len(P)}] coincide "
            f"({ring[k][0]:g}, {ring[k][1]:g}); expected distinct neighbouring points"
        )
    # the whole outline (a half model's chain with its mirror image) must be a simple polygon
    full = np.concatenate([P, (P[::-1] * [-1.0, 1.0])[1:]]) if split else ring
    crossing = outline_crossing(full)
    if crossing is not None:

        def name(k):
            a, c = full[k], full[k + 1]
            if split and k >= len(P) - 1:
                return f"the mirror image of points[{len(full) - 2 - k}]-points[{len(full) - 1 - k}]"
            return f"points[{k}]-points[{(k + 1) % len(P)}] ({a[0]:g}, {a[1]:g})-({c[0]:g}, {c[1]:g})"

        raise ValueError(f"the outline crosses or touches itself: {name(crossing[0])} and {name(crossing[1])}")
    area = 0.5 * np.sum(ring[:-1, 0] * ring[1:, 1] - ring[1:, 0] * ring[:-1, 1])
    if area < 0:
        P = P[::-1].copy()
        ring = P if split else np.concatenate([P, P[:1]])
    pts = [ring[0]]
    for p, q in zip(ring[:-1], ring[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(q - p) / ds - 1e-9)))
        pts.extend(p + (q - p) * k / n for k in range(1, n + 1))
    X = np.array(pts if split else pts[:-1])
    y0 = b.membrane.thickness / 2.0
    on_base = np.abs(X[:, 1] - y0) < 1e-9 + 1e-6 * ds
    base = np.flatnonzero(on_base)
    if b.base != "free" and base.size < 2:
        raise ValueError("a polyline bubble with base 'seams' or 'bonded' needs a base run at y = thickness/2")
    seams = np.array([base.min(), base.max()]) if base.size else base
    anchor = int(base[np.argmin(np.abs(X[base, 0] - X[:, 0].mean()))]) if (base.size and not split) else -1
    return BubbleGeometry(X, not split, base, seams, anchor, True)


def build_bubble_geometry(b: Bubble, element_size: float, half: bool) -> BubbleGeometry:
    """Undeformed mid-line chain of one bubble (`dome`, `circle` or polyline shape), segments about
    `element_size` (m) long; with `half`, only the part at x >= 0."""
    if b.shape == "dome":
        return _dome(b, element_size, half)
    if b.shape == "circle":
        return _circle(b, element_size, half)
    return _polyline(b, element_size, half)
