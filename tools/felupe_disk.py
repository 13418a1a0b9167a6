"""The benchmark disk of scenes/benchmarks/disk.yaml solved with FElupe (implicit Newton).

    python tools/felupe_disk.py [NR NT] [--multiplier M]     # prints one JSON line

A homogeneous Mooney-Rivlin annulus (c10 2 kPa, c01 0.5 kPa, K 250 kPa; radii 3 and 8 mm) in plane
strain, mixed u/p/J quads (FieldsMixed: Q1 displacement, Q0 pressure and volume ratio), NR x NT
elements (radial x around), its inner edge moved 2 mm down in 10 steps onto a rigid plane at
y = -8 mm (ContactRigidPlane, frictionless, penalty = multiplier x the mean stiffness; 1000
keeps the penetration below 2 um). The force on the core is the reaction there, N/m. FElupe is
an optional benchmark dependency (`pip install '.[bench]'`), not one of tisim's.
"""

from __future__ import annotations

import time

T0 = time.perf_counter()

import argparse  # noqa: E402
import json  # noqa: E402

import numpy as np  # noqa: E402

R_OUT, R_CORE, D_MAX, STEPS = 8.0e-3, 3.0e-3, 2.0e-3, 10
C10, C01, BULK = 2.0e3, 0.5e3, 250.0e3


def solve(nr: int, nt: int, multiplier: float) -> dict:
    import felupe as fem

    ring = fem.mesh.Line(a=R_CORE, b=R_OUT, n=nr + 1).revolve(n=nt + 1, phi=360).sweep()
    points = np.vstack([ring.points, [[0.0, -R_OUT]]])  # the plane's centre point (no cells)
    mesh = fem.Mesh(points, ring.cells, "quad")
    field = fem.FieldsMixed(fem.RegionQuad(mesh), n=3, planestrain=True)
    umat = fem.NearlyIncompressible(fem.Hyperelastic(fem.mooney_rivlin, C10=C10, C01=C01), bulk=BULK)
    solid = fem.SolidBody(umat, field)
    radius = np.linalg.norm(points, axis=1)
    core = np.isclose(radius, R_CORE)
    outer = np.flatnonzero(np.isclose(radius, R_OUT) & (points[:, 1] < 0.0))
    plane = len(points) - 1
    contact = fem.ContactRigidPlane(field, outer, plane, normal=[0.0, 1.0], items=[solid], multiplier=multiplier)
    bounds = {
        "core_x": fem.Boundary(field[0], mask=core, skip=(False, True)),
        "core_y": fem.Boundary(field[0], mask=core, skip=(True, False)),
        "plane": fem.Boundary(field[0], mask=np.arange(len(points)) == plane),
    }
    d = np.linspace(0.0, D_MAX, STEPS + 1)[1:]
    step = fem.Step(items=[solid, contact], ramp={bounds["core_y"]: -d}, boundaries=bounds)
    forces = []
    core_points = np.flatnonzero(core)  # the residual's first 2 N entries are the displacement dofs

    def record(i, j, sub):
        forces.append(-float(np.sum(sub.fun[: 2 * len(points)].reshape(-1, 2)[core_points, 1])))

    job = fem.Job(steps=[step], callback=record)
    job.evaluate(verbose=0, tol=1e-8)
    x = points + field[0].values
    return {
        "elements": int(len(ring.cells)),
        "displacement_m": d.tolist(),
        "force_N_per_m": forces,
        "penetration_m": float(max(0.0, -(x[:-1, 1].min() + R_OUT))),
        "felupe": fem.__version__,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("nr", nargs="?", type=int, default=6, help="elements across the wall (default 6)")
    ap.add_argument("nt", nargs="?", type=int, default=48, help="elements around (default 48)")
    ap.add_argument("--multiplier", type=float, default=1000.0, help="contact penalty factor (default 1000)")
    args = ap.parse_args(argv)
    out = solve(args.nr, args.nt, args.multiplier)
    out["wall_s"] = time.perf_counter() - T0  # from the start of this script, imports included
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
