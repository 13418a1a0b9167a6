"""Build the shipped example mesh scenes/meshes/fingertip.msh with gmsh (an independent mesher).

The geometry is that of scenes/single_bubble.yaml's built-in section: outer
ellipse 16 x 14 mm, skin layers as normal offsets of it (outer skin 0.1 mm, inner
skin to 1.36 mm), the nail 0.6 mm deep over the dorsal 100 deg, and a 6 x 3.5 mm
bone ellipse 1.5 mm above the centre. Unlike the built-in O-grid, gmsh meshes the
regions unstructured (frontal-Delaunay triangles recombined into quads), so the
imported-mesh example compares two different meshes of one geometry.

Physical groups: surfaces outer_skin, inner_skin, subcutaneous, nail; the curve
bone. Coordinates in mm (the example scene sets fingertip.mesh_scale: 1.0e-3).

    pip install gmsh   # the tool's own need; tisim reads the file with meshio
    python tools/make_fingertip_mesh.py [-o scenes/meshes/fingertip.msh] [--size 0.3]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

A, B = 8.0, 7.0  # outer semi-axes, mm
OUTER_SKIN, NAIL_DEPTH, SKIN = 0.1, 0.6, 1.36  # depths below the outer surface, mm
NAIL_ARC_DEG = 100.0
BONE_A, BONE_B, BONE_Y = 3.0, 1.75, 1.5  # mm


def offset_point(t: float, depth: float) -> tuple[float, float]:
    """The point `depth` below the outer ellipse along its inward normal at parameter t."""
    x, y = A * np.cos(t), B * np.sin(t)
    n = np.array([B * np.cos(t), A * np.sin(t)])
    n /= np.linalg.norm(n)
    return x - depth * n[0], y - depth * n[1]


def polar_to_param(angle_deg: float) -> float:
    """Ellipse parameter of the outer point at a polar angle (the built-in mesh's nail test)."""
    phi = np.radians(angle_deg)
    return float(np.arctan2(A * np.sin(phi), B * np.cos(phi)))


def build(size: float, skin_size: float, out: Path) -> None:
    import gmsh

    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("fingertip")
    geo = gmsh.model.geo
    t0 = polar_to_param(90.0 - NAIL_ARC_DEG / 2)  # nail arc ends
    t1 = polar_to_param(90.0 + NAIL_ARC_DEG / 2)

    def arc(depth: float, ta: float, tb: float, n: int = 80) -> int:
        """A spline along the offset curve from parameter ta to tb (counter-clockwise)."""
        pts = [geo.addPoint(*offset_point(t, depth), 0.0, skin_size) for t in np.linspace(ta, tb, n)]
        return pts, geo.addSpline(pts)

    def split_ring(depth: float):
        """The offset curve as (dorsal arc t0 -> t1, palmar arc t1 -> t0 + 2 pi), sharing end points."""
        pd, dorsal = arc(depth, t0, t1)
        t = np.linspace(t1, t0 + 2 * np.pi, 160)[1:-1]
        mid = [geo.addPoint(*offset_point(s, depth), 0.0, skin_size) for s in t]
        palmar = geo.addSpline([pd[-1], *mid, pd[0]])
        return pd[0], pd[-1], dorsal, palmar

    rings = {d: split_ring(d) for d in (0.0, OUTER_SKIN, NAIL_DEPTH)}
    # normal lines at the nail ends, between consecutive depths
    side0 = [geo.addLine(rings[a][0], rings[b][0]) for a, b in ((0.0, OUTER_SKIN), (OUTER_SKIN, NAIL_DEPTH))]
    side1 = [geo.addLine(rings[a][1], rings[b][1]) for a, b in ((0.0, OUTER_SKIN), (OUTER_SKIN, NAIL_DEPTH))]

    def closed(depth_or_bone) -> int:
        if depth_or_bone == "bone":
            t = np.linspace(0.0, 2 * np.pi, 121)[:-1]
            pts = [geo.addPoint(BONE_A * np.cos(s), BONE_Y + BONE_B * np.sin(s), 0.0, size) for s in t]
        else:
            t = np.linspace(-np.pi / 2, 3 * np.pi / 2, 241)[:-1]
            pts = [geo.addPoint(*offset_point(s, depth_or_bone), 0.0, skin_size) for s in t]
        half = len(pts) // 2
        c0 = geo.addSpline(pts[: half + 1])
        c1 = geo.addSpline([*pts[half:], pts[0]])
        return geo.addCurveLoop([c0, c1]), (c0, c1)

    r0, r1, r6 = rings[0.0], rings[OUTER_SKIN], rings[NAIL_DEPTH]
    # nail: dorsal arc at depth 0 (t0 -> t1), down side 1, back along depth 0.6, up side 0
    nail_loop = geo.addCurveLoop([r0[2], side1[0], side1[1], -r6[2], -side0[1], -side0[0]])
    outer_loop = geo.addCurveLoop([r0[3], side0[0], -r1[3], -side1[0]])
    band_loop = geo.addCurveLoop([r1[3], side0[1], -r6[3], -side1[1]])
    ring6_loop = geo.addCurveLoop([r6[2], r6[3]])
    skin_loop, _ = closed(SKIN)
    bone_loop, bone_curves = closed("bone")
    nail = geo.addPlaneSurface([nail_loop])
    outer = geo.addPlaneSurface([outer_loop])
    band = geo.addPlaneSurface([band_loop])
    inner = geo.addPlaneSurface([ring6_loop, skin_loop])
    sub = geo.addPlaneSurface([skin_loop, bone_loop])
    geo.synchronize()

    # Blossom recombination leaves a triangle in a region whose boundary has an odd number of
    # segments: give every spline an even count and the paired nail-side lines equal counts.
    sides = {c for pair in zip(side0, side1) for c in pair}
    for _, c in gmsh.model.getEntities(1):
        lo, hi = gmsh.model.getParametrizationBounds(1, c)
        xyz = np.reshape(gmsh.model.getValue(1, c, np.linspace(lo[0], hi[0], 400)), (-1, 3))
        length = float(np.sum(np.linalg.norm(np.diff(xyz, axis=0), axis=1)))
        h = size if c in bone_curves else skin_size
        n = max(1, round(length / h)) if c in sides else 2 * max(1, round(length / (2 * h)))
        gmsh.model.geo.mesh.setTransfiniteCurve(c, n + 1)
    geo.synchronize()

    for tags, name in (
        ([outer], "outer_skin"),
        ([band, inner], "inner_skin"),
        ([sub], "subcutaneous"),
        ([nail], "nail"),
    ):
        gmsh.model.addPhysicalGroup(2, tags, name=name)
    gmsh.model.addPhysicalGroup(1, list(bone_curves), name="bone")

    gmsh.option.setNumber("Mesh.Algorithm", 8)  # frontal-Delaunay for quads
    gmsh.option.setNumber("Mesh.RecombineAll", 1)
    gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 1)  # blossom
    gmsh.option.setNumber("Mesh.MeshSizeMax", max(size, skin_size))
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
    gmsh.option.setNumber("Mesh.Binary", 0)
    gmsh.model.mesh.generate(2)
    gmsh.model.mesh.optimize("Laplace2D")
    out.parent.mkdir(parents=True, exist_ok=True)
    gmsh.write(str(out))
    types, tags, _ = gmsh.model.mesh.getElements(2)
    counts = {gmsh.model.mesh.getElementProperties(t)[0]: len(g) for t, g in zip(types, tags)}
    gmsh.finalize()
    print(f"{out}: {counts}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", default=str(ROOT / "scenes" / "meshes" / "fingertip.msh"))
    ap.add_argument("--size", type=float, default=0.4, help="element size at the bone, mm (default %(default)s)")
    ap.add_argument(
        "--skin-size", type=float, default=0.2, help="element size along the skin curves, mm (default %(default)s)"
    )
    args = ap.parse_args()
    build(args.size, args.skin_size, Path(args.out))


if __name__ == "__main__":
    main()
