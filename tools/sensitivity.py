"""Sensitivity of the minimum-stiffness pressure to the parameters the study does not give.

For the single and the double configuration of `tisim reproduce`, runs the
bracketing search of `tisim optimize` (dp0/p_at in [0, 0.7] resp. [0, 0.5]) for
the shipped scene and for each variant: bubble height, soft-tissue Mooney-Rivlin
constants (inner skin and subcutaneous together) and membrane constants at
-20 % / +20 %, the three bubble base conditions, and a rigid 7 mm probe in place
of the fingertip. Prints a markdown table and writes sensitivity.json:

    python tools/sensitivity.py [--full] [-j N] [-o out/sensitivity] [--only single] [--variant probe] [--set k=v]

Default resolution is `--quick` of tisim reproduce (0.8 mm elements, 0.5 mm
increments); `--full` uses the reproduction mesh.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import tisim  # noqa: E402
from tisim.optimize import minimize_stiffness  # noqa: E402
from tisim.reproduce import PRESSURE_KEY, RESOLUTIONS, SETUPS  # noqa: E402

SCALES = (0.8, 1.2)


def variants(scene) -> list[tuple[str, list[str]]]:
    """(label, overrides) per variant; scaled values are taken from the loaded scene."""
    b = scene.bubbles[0]
    lay = scene.fingertip.layers
    out = [("shipped scene", [])]
    for f in SCALES:
        out.append(
            (f"bubble height x{f:g}", [f"bubbles.{i}.height={bb.height * f!r}" for i, bb in enumerate(scene.bubbles)])
        )
    for f in SCALES:
        ov = []
        for name in ("inner_skin", "subcutaneous"):
            m = getattr(lay, name).material
            ov += [
                f"fingertip.layers.{name}.material.c10={m.c10 * f!r}",
                f"fingertip.layers.{name}.material.c01={m.c01 * f!r}",
            ]
        out.append((f"tissue constants x{f:g}", ov))
    for f in SCALES:
        m = b.membrane.material
        ov = []
        for i in range(len(scene.bubbles)):
            ov += [
                f"bubbles.{i}.membrane.material.c10={m.c10 * f!r}",
                f"bubbles.{i}.membrane.material.c01={m.c01 * f!r}",
            ]
        out.append((f"membrane constants x{f:g}", ov))
    for base in ("free", "seams", "bonded"):
        if base != b.base:
            out.append((f"base: {base}", [f"bubbles.{i}.base={base}" for i in range(len(scene.bubbles))]))
    # the rigid probe squeezes the walls against the plate and each other: twice the increments
    n = 2 * scene.loading.increments
    out.append(
        (
            "rigid probe R = 7 mm",
            ["fingertip=null", "probe.radius=7.0e-3", "probe.center_x=0.0", f"loading.increments={n}"],
        )
    )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--full", action="store_true", help="the reproduction mesh instead of the quick one")
    ap.add_argument("-j", "--jobs", type=int, default=None)
    ap.add_argument("-o", "--outdir", default="out/sensitivity")
    ap.add_argument("--only", choices=[s.name for s in SETUPS], default=None)
    ap.add_argument("--variant", default=None, help="run only the variants whose label contains this text")
    ap.add_argument(
        "--set", dest="extra", action="append", default=[], metavar="KEY=VALUE", help="override in every run"
    )
    args = ap.parse_args()
    res = RESOLUTIONS["full" if args.full else "quick"]
    out = Path(args.outdir)
    rows = []
    t0 = time.perf_counter()
    for s in SETUPS:
        if args.only and s.name != args.only:
            continue
        path = ROOT / "scenes" / s.scene_file
        scene = tisim.load_scene(path, list(res.overrides) + args.extra)
        for k, (label, ov) in enumerate(variants(scene)):
            if args.variant and args.variant not in label:
                continue
            t = time.perf_counter()
            o = minimize_stiffness(
                str(path),
                PRESSURE_KEY,
                0.0,
                max(s.pressures),
                out / s.name / f"{k:02d}",
                tol=res.tol,
                initial=list(s.pressures),
                jobs=args.jobs,
                overrides=list(res.overrides) + args.extra + ov,
            )
            k_at = {round(e.x, 9): e.stiffness for e in o.evaluations}
            row = {
                "setup": s.name,
                "variant": label,
                "overrides": ov,
                "min_pressure": o.best.x if o.found else float("nan"),
                "bracket": list(o.bracket),
                "min_stiffness_N_per_m2": o.best.stiffness if o.found else float("nan"),
                "force_at_max_at_min_N_per_m": o.best.case.summary["force_at_max_displacement_N_per_m"]
                if o.found
                else float("nan"),
                "stiffness_at_0_N_per_m2": k_at.get(0.0),
                "stiffness_at_study_min_N_per_m2": k_at.get(round(s.study_min, 9)),
                "unimodal": o.unimodal,
                "converged": o.converged and not o.failed,
                "runs": len(o.evaluations),
                "wall_s": time.perf_counter() - t,
            }
            rows.append(row)
            print(f"{s.name:6s} {label:26s} {o.describe()}", flush=True)
    (out).mkdir(parents=True, exist_ok=True)
    tag = "_".join(x for x in (args.only, args.variant) if x)
    (out / f"sensitivity{'_' + tag if tag else ''}.json").write_text(
        json.dumps({"resolution": res.name, "rows": rows}, indent=2) + "\n"
    )
    print(f"\nresolution {res.name}, {time.perf_counter() - t0:.0f} s\n")
    print(
        "| configuration | variant | min-stiffness dp0/p_at | bracket | k_min [N/m^2] | F(3 mm) there [N/m] "
        "| k(0) | k(study's min) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        note = "" if r["converged"] else " (not converged)"
        note += "" if r["unimodal"] else " (not unimodal)"
        lo, hi = r["bracket"]
        cells = [r["setup"], r["variant"], f"{r['min_pressure']:.3g}{note}", f"{lo:.3g}-{hi:.3g}"]
        keys = ("min_stiffness_N_per_m2", "force_at_max_at_min_N_per_m", "stiffness_at_0_N_per_m2")
        cells += [f"{r[k]:.4g}" for k in keys + ("stiffness_at_study_min_N_per_m2",)]
        print("| " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
