"""Global sensitivity of a study spec's quantities to its parameters: Morris screening, then Sobol indices.

The spec (`tisim.studyspec`, the format `tisim calibrate` reads; its targets are not used) names the
scenes, the free parameters with their ranges and the quantities computed from the runs of one point.
Every spec parameter is a factor (a range: uniform, or log-uniform with `scale: log`; choices: a
categorical factor). With `--factors a,b,c` only those vary and the others are held at the `--base`
point: the middle of their range (the geometric middle for a log range, the first choice of a
categorical one), or the best point of a calibration (`--base out/calibrate_study/calibrate.json`; the
parameters that calibration did not have stay at the middle).

    python tools/sensitivity.py SPEC.yaml --method morris [--trajectories 4] [-j N] [-o OUTDIR] [--scheduler ADDR]
    python tools/sensitivity.py SPEC.yaml --method sobol --factors a,b,c [--n 8] [-j N] [-o OUTDIR]

Morris screening goes first: r trajectories of D + 1 points each rank all D factors by mu* (the mean
|elementary effect|, in quantity units per full factor range) at a cost that grows only linearly in
D, and a large sigma beside it flags interactions or curvature. Sobol follows on the few factors that
matter: n (D + 2) points (Saltelli design, n a power of 2) give the first-order (S1) and total (ST)
shares of each quantity's variance, their difference the share from interactions.

Each design point is evaluated with `tisim.calibrate.evaluate_point` (all points on one worker pool,
or on a Dask cluster with --scheduler) into OUTDIR/points/NNNN/ (default OUTDIR:
out/sensitivity_<method>), and OUTDIR/points/NNNN/point.json records its values, quantities (null:
failed), failures and wall time. The study is resumable: a rerun reuses every point whose point.json
holds the same values of the same spec, and complete runs inside an unfinished point. A point that
fails gives NaN quantities; the analysis drops the trajectories (Saltelli blocks) that hold one.
Ranges are boxes but valid geometry need not be (a large bone in a thin section reaches the skin):
a trajectory (block) with a point whose scenes do not load is replaced, before anything runs, by the
next one of the seeded design stream that loads throughout (`--keep-invalid`: keep and drop it), so
the indices describe the valid part of the box; the JSON records how many were skipped.

Outputs in OUTDIR: sensitivity_<method>.json (spec, design settings, factors, every point, the
indices per quantity), sensitivity_<method>.png (bar charts) and sensitivity_<method>.md (the
markdown table, also printed: the top factors of every quantity).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from tisim.calibrate import evaluate_point  # noqa: E402
from tisim.result import atomic_write_text, strict_json, write_json  # noqa: E402
from tisim.scene import SceneError, load_scene  # noqa: E402
from tisim.sensitivity import (  # noqa: E402
    Factor,
    markdown_table,
    morris_design,
    morris_indices,
    plot_indices,
    sobol_design,
    sobol_indices,
)
from tisim.studyspec import Spec, assignments, load_spec  # noqa: E402
from tisim.sweep import Workers  # noqa: E402


def factors_of(spec: Spec, names: list[str] | None) -> list[Factor]:
    """One Factor per spec parameter (or per name in `names`, in the spec's order)."""
    known = [p.name for p in spec.parameters]
    if names is not None:
        unknown = [n for n in names if n not in known]
        if unknown or not names or len(set(names)) != len(names):
            raise SceneError(
                f"--factors: {','.join(names)}: expected distinct parameter names of the spec: {', '.join(known)}"
            )
    out = []
    for p in spec.parameters:
        if names is None or p.name in names:
            out.append(Factor(p.name, levels=tuple(p.choices)) if p.categorical else Factor(p.name, p.lo, p.hi, p.log))
    return out


def base_point(spec: Spec, base: str | None) -> tuple[dict, list[str]]:
    """(every parameter's held value, the names taken from `base`): the values of a calibration's best
    point (`base`: a calibrate.json; only its spec's parameters, the others from the middle), else the
    middle of each range (geometric for log, the first choice for categorical)."""
    out = {}
    for p in spec.parameters:
        if p.categorical:
            out[p.name] = p.choices[0]
        else:
            out[p.name] = math.sqrt(p.lo * p.hi) if p.log else 0.5 * (p.lo + p.hi)
    if base is None:
        return out, []
    try:
        best = json.loads(Path(base).read_text()).get("best")
    except (OSError, ValueError, AttributeError) as exc:
        raise SceneError(f"--base: {base}: cannot read a calibrate.json: {exc}") from None
    values = (best or {}).get("values")
    if not isinstance(values, dict):
        raise SceneError(f"--base: {base}: expected a calibration with a best point (best.values)")
    taken = []
    for p in spec.parameters:
        if p.name in values:
            v = values[p.name]
            if p.categorical and v not in p.choices:
                raise SceneError(f"--base: {base}: best.values.{p.name}: {v!r}: expected one of {list(p.choices)}")
            out[p.name] = v
            taken.append(p.name)
    return out, taken


MAX_OVERSAMPLE = 64  # candidate groups drawn at most, per group wanted


def loads(spec: Spec, values: dict) -> bool:
    """Whether every scene of the point `values` loads (the check `evaluate_point` makes before any run)."""
    try:
        for sname, a in assignments(spec, values).items():
            load_scene(spec.scenes[sname], list(spec.overrides) + a)
    except (SceneError, ValueError, ZeroDivisionError):
        return False
    return True


def valid_design(make, count: int, size: int, ok) -> tuple[np.ndarray, list[dict], int, int]:
    """(U, points, groups drawn, groups skipped): the first `count` groups (Morris trajectories of
    D + 1 rows, Saltelli blocks of D + 2) of the seeded design stream whose points all pass `ok`.
    `make(c)` draws the first c groups; SALib's Morris and Saltelli streams are prefix-stable, so
    the result is the plain design where every point passes, and does not depend on how many
    candidates were drawn. Fewer than `count` valid groups among MAX_OVERSAMPLE x count: all of them."""
    k = 1
    while True:
        U, points = make(count * k)
        good = np.array([ok(p) for p in points], dtype=bool).reshape(-1, size).all(axis=1)
        if good.sum() >= count or k >= MAX_OVERSAMPLE:
            groups = np.flatnonzero(good)[:count]
            skipped = int((~good[: groups[-1] + 1]).sum()) if len(groups) else len(good)
            rows = (groups[:, None] * size + np.arange(size)).ravel()
            return U[rows], [points[i] for i in rows], count * k, skipped
        k *= 2


def usable(spec: Spec, record: dict, name: str) -> float:
    """A point's quantity, or NaN where a failure names it or a quantity it divides (e.g. a
    minimum-stiffness search some of whose runs did not converge)."""
    q = spec.quantities[name]
    if any(f.startswith(f"{name}:") or f.startswith("scene:") for f in record["failures"]):
        return float("nan")
    if q.kind == "ratio":
        return record["quantities"][name] if all(np.isfinite(usable(spec, record, o)) for o in q.of) else float("nan")
    return record["quantities"][name]


def _fmt(values: dict) -> str:
    return ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in values.items())


def _stored(path: Path, values: dict, digest: str) -> dict | None:
    """The record in point.json if it holds this point (the same values of the same spec), else None."""
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if rec.get("spec_digest") != digest or rec.get("values") != json.loads(json.dumps(strict_json(values))):
        return None
    rec["quantities"] = {k: float("nan") if v is None else float(v) for k, v in rec["quantities"].items()}
    return rec


def run_points(spec, points, factors, held, outdir: Path, jobs, scheduler, force, say, stored_only=False) -> list:
    """Evaluate (or reuse) every design point in order; one record per point. `stored_only`: evaluate
    nothing, a point without a stored record counts as failed (the indices of a study cut short)."""
    digest = spec.digest()
    names = [f.name for f in factors]
    records = []
    n = len(points)
    with Workers(jobs) as pool:
        for i, point in enumerate(points):
            values = {p.name: point[p.name] if p.name in point else held[p.name] for p in spec.parameters}
            folder = outdir / "points" / f"{i:04d}"
            rec = None if force else _stored(folder / "point.json", values, digest)
            reused = rec is not None
            if rec is None and stored_only:
                nan = {q: float("nan") for q in spec.quantities}
                rec = {"index": i, "spec_digest": digest, "values": values, "quantities": nan,
                       "failures": ["not evaluated (--analyze-only)"], "runs": 0, "wall_s": 0.0}  # fmt: skip
            if rec is None:
                folder.mkdir(parents=True, exist_ok=True)
                pr = evaluate_point(spec, values, folder, pool, scheduler, force=force)
                rec = {
                    "index": i,
                    "spec_digest": digest,
                    "values": values,
                    "quantities": pr.quantities,
                    "failures": pr.failures,
                    "runs": pr.runs,
                    "wall_s": pr.wall_s,
                }
                write_json(folder / "point.json", rec)
            qtxt = ", ".join(f"{q} {v:.4g}" for q, v in rec["quantities"].items())
            state = "; FAILED: " + "; ".join(rec["failures"])[:300] if rec["failures"] else ""
            tag = "reused" if reused else f"{rec['wall_s']:.1f} s"
            say(f"  [{i + 1}/{n}] {_fmt({k: values[k] for k in names})} -> {qtxt}{state}; {tag}")
            records.append({**rec, "reused": reused})
    return records


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("spec", help="study spec (YAML, tisim/studyspec.py)")
    ap.add_argument("--method", choices=("morris", "sobol"), required=True)
    ap.add_argument("--factors", default=None, help="comma-separated parameters to vary (default: all)")
    ap.add_argument("--base", default=None, help="calibrate.json whose best point holds the other parameters")
    ap.add_argument("--trajectories", type=int, default=4, help="Morris: trajectories (D + 1 points each)")
    ap.add_argument("--levels", type=int, default=4, help="Morris: grid levels (even)")
    ap.add_argument("--n", type=int, default=8, help="Sobol: base samples, a power of 2 (n (D + 2) points)")
    ap.add_argument("--seed", type=int, default=None, help="design seed (default: the spec's seed)")
    ap.add_argument("-j", "--jobs", type=int, default=None, help="worker processes (default: cores)")
    ap.add_argument("-o", "--outdir", default=None, help="output folder (default: out/sensitivity_<method>)")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address to run on instead of local workers")
    ap.add_argument("--top", type=int, default=3, help="factors per quantity in the markdown table")
    ap.add_argument("--force", action="store_true", help="re-evaluate every point (complete runs are still reused)")
    ap.add_argument(
        "--analyze-only",
        action="store_true",
        help="evaluate no point: the indices from the points already stored (the others count as failed)",
    )
    ap.add_argument(
        "--keep-invalid",
        action="store_true",
        help="keep design groups with a point whose scenes do not load (the analysis then drops them) instead of "
        "drawing further ones",
    )
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        spec = load_spec(args.spec)
        names = None if args.factors is None else [s.strip() for s in args.factors.split(",") if s.strip()]
        factors = factors_of(spec, names)
        held, taken = base_point(spec, args.base)
        seed = spec.seed if args.seed is None else args.seed
        if args.method == "morris":
            if args.trajectories < 2 or args.levels < 2 or args.levels % 2:
                raise ValueError("--trajectories: at least 2; --levels: an even number >= 2")
            count, size = args.trajectories, len(factors) + 1
            make = lambda c: morris_design(factors, c, args.levels, seed)  # noqa: E731
            design = {"trajectories": args.trajectories, "levels": args.levels, "seed": seed}
        else:
            count, size = args.n, len(factors) + 2
            make = lambda c: sobol_design(factors, c, seed)  # noqa: E731
            design = {"n": args.n, "seed": seed, "second_order": False}
        if args.keep_invalid:
            U, points = make(count)
            design["invalid_groups_skipped"] = 0
        else:
            whole = lambda p: loads(spec, {**held, **p})  # noqa: E731
            U, points, drawn, skipped = valid_design(make, count, size, whole)
            design["invalid_groups_skipped"] = skipped
            if len(U) < count * size:
                print(f"warning: only {len(U) // size} of {count} groups with valid scenes among {drawn} drawn",
                      file=sys.stderr)  # fmt: skip
    except (SceneError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.outdir or f"out/sensitivity_{args.method}")
    out.mkdir(parents=True, exist_ok=True)
    fixed = {k: v for k, v in held.items() if k not in {f.name for f in factors}}
    print(f"{spec.path}: {args.method}, {len(factors)} factors ({', '.join(f.name for f in factors)}), "
          f"{len(points)} points -> {out}", flush=True)  # fmt: skip
    if design["invalid_groups_skipped"]:
        print(f"  {design['invalid_groups_skipped']} design groups skipped: a point's scenes do not load", flush=True)
    from_base = {k: v for k, v in fixed.items() if k in taken}
    middle = {k: v for k, v in fixed.items() if k not in taken}
    if from_base:
        print(f"  held at the best point of {args.base}: {_fmt(from_base)}", flush=True)
    if middle:
        print(f"  held at the middle{' (not in ' + args.base + ')' if args.base else ''}: {_fmt(middle)}", flush=True)
    try:
        records = run_points(
            spec,
            points,
            factors,
            held,
            out,
            args.jobs,
            args.scheduler,
            args.force,
            lambda m: print(m, flush=True),
            args.analyze_only,
        )
    except SceneError as exc:  # e.g. a point folder holding runs of another spec or scene
        print(f"error: {exc}", file=sys.stderr)
        return 2
    outputs = {q: np.array([usable(spec, r, q) for r in records], dtype=float) for q in spec.quantities}
    if args.method == "morris":
        indices = morris_indices(factors, U, outputs, args.levels, seed)
    else:
        indices = sobol_indices(factors, U, outputs, seed)
    for r, u in zip(records, U):
        r["u"] = [float(x) for x in u]
    data = {
        "spec": str(spec.path),
        "name": spec.name,
        "spec_digest": spec.digest(),
        "method": args.method,
        "design": design | {"points": len(points)},
        "factors": [
            {
                "name": f.name,
                "lo": None if f.categorical else f.lo,
                "hi": None if f.categorical else f.hi,
                "log": f.log,
                "levels": list(f.levels),
            }
            for f in factors
        ],  # fmt: skip
        "held": fixed,
        "base": args.base,
        "held_from_base": [k for k in fixed if k in taken],
        "overrides": list(spec.overrides),
        "points_failed": sum(bool(r["failures"]) for r in records),
        "points_reused": sum(r["reused"] for r in records),
        "wall_s": time.perf_counter() - t0,
        "points": records,
        "indices": indices,
    }
    stem = f"sensitivity_{args.method}"
    write_json(out / f"{stem}.json", data)
    plot_indices(indices, out / f"{stem}.png", args.method, f"{spec.name}: {args.method}, {len(points)} points")
    table = markdown_table(indices, args.method, top=min(args.top, len(factors)))
    atomic_write_text(out / f"{stem}.md", table)
    print(f"\n{len(records)} points ({data['points_reused']} reused, {data['points_failed']} failed), "
          f"{data['wall_s']:.0f} s\n")  # fmt: skip
    print(table, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
