"""Command line: `tisim run | sweep | optimize | calibrate | reproduce | validate | schema` (see `tisim --help`).

Exit codes: 0 converged, 1 internal error (one line; the traceback with --debug),
2 bad input (one line naming file, key and expectation; nothing written),
3 numerical failure or no convergence (outputs up to the last converged increment
are written and marked `converged: false`), 130 interrupted by SIGINT/SIGTERM
(the same, with `complete: false`).
"""

from __future__ import annotations

import argparse
import functools
import math
import signal
import sys
from pathlib import Path

from . import __version__

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_NUMERICAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

EPILOG = """examples:
  tisim run scenes/single_bubble.yaml
  tisim run scenes/single_bubble.yaml -o out/p07 --set gas.initial_pressure_ratio=0.7
  tisim run scenes/double_bubble.yaml --set mesh.element_size=0.3e-3 --set bubbles.0.base=free
  tisim run scenes/own_mesh.yaml -o out/own --force        (a gmsh section; --force: reuse a folder)
  tisim sweep scenes/single_bubble.yaml --param gas.initial_pressure_ratio=0,0.3,0.7 -j 2
  tisim sweep scenes/single_bubble.yaml --param gas.initial_pressure_ratio=0,0.3,0.7 --scheduler tcp://head:8786
  tisim optimize scenes/single_bubble.yaml --param gas.initial_pressure_ratio --range 0,0.8
  tisim reproduce --quick
  tisim calibrate scenes/calibration/study.yaml -j 2
  tisim validate scenes/*.yaml
  tisim schema > docs/scene.schema.json

exit codes: 0 ok, 1 internal error (a bug: rerun with --debug), 2 bad input, 3 numerical failure or
no convergence, 130 interrupted (SIGINT/SIGTERM; partial output marked incomplete)"""


VERBOSE_HELP = "log the convergence history of every increment to stderr (this process's runs)"


@functools.lru_cache(maxsize=1)  # built once per process: parse_args leaves it unchanged
def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tisim",
        description="Fingertip / air-bubble contact simulator (Taichi, explicit dynamic relaxation).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"tisim {__version__}")
    p.add_argument("--debug", action="store_true", help="show the Python traceback of any error")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser(
        "run",
        help="run a scene and write history.csv, summary.json and a plot",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("scene", help="scene YAML file")
    run.add_argument("-o", "--outdir", help="output folder (default: out/<scene name>)")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene key, e.g. gas.initial_pressure_ratio=0.3 (repeatable)",
    )
    run.add_argument("-q", "--quiet", action="store_true", help="print only the final summary line")
    run.add_argument("-v", "--verbose", action="store_true", help=VERBOSE_HELP)
    run.add_argument("--force", action="store_true", help="write into an output folder that is not empty")
    _debug(run)

    sw = sub.add_parser("sweep", help="run a grid over scene keys in parallel; writes sweep.csv and overlays")
    sw.add_argument("scene", help="scene YAML file")
    sw.add_argument(
        "--param", action="append", required=True, metavar="KEY=V1,V2,...", help="a swept key (repeatable: grid)"
    )
    sw.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the cases on a Dask distributed cluster (e.g. tcp://host:8786; pip install 'tisim[dask]')",
    )
    _common(sw)

    op = sub.add_parser("optimize", help="find the value of a key that minimises the contact stiffness")
    op.add_argument("scene", help="scene YAML file")
    op.add_argument(
        "--param", default="gas.initial_pressure_ratio", metavar="KEY", help="the key searched (default %(default)s)"
    )
    op.add_argument("--range", default="0,0.8", metavar="LO,HI", help="search range (default %(default)s)")
    op.add_argument("--tol", type=float, default=0.01, help="tolerance on the minimiser (default %(default)s)")
    op.add_argument(
        "--stiffness",
        choices=("secant", "tangent"),
        default="secant",
        help="secant F(d_max)/d_max (default) or tangent dF/dd at --at-force",
    )
    op.add_argument("--at-force", type=float, default=None, metavar="F", help="force for the tangent stiffness [N/m]")
    op.add_argument("--points", type=int, default=5, help="initial grid points (default %(default)s)")
    op.add_argument(
        "--increments",
        type=int,
        default=None,
        metavar="N",
        help="loading increments of the search's runs (default: the scene's); secant stiffness and "
        "frictionless contact only, where the state at d_max does not depend on the path",
    )
    _common(op)

    ca = sub.add_parser(
        "calibrate", help="fit scene keys to targets over real runs (Optuna); writes calibrate.json and best scenes"
    )
    ca.add_argument("spec", help="calibration spec YAML (see tisim.studyspec)")
    ca.add_argument("-o", "--outdir", default=None, help="output folder (default: out/<spec name>_calibrate)")
    ca.add_argument("-j", "--jobs", type=int, default=None, help="parallel processes (default: the number of cores)")
    ca.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="run the trials' cases on a Dask distributed cluster"
    )
    ca.add_argument("--trials", type=int, default=None, help="trials per study (default: the spec's `trials`)")
    ca.add_argument("--no-confirm", action="store_true", help="skip the rerun of the best point at confirm_overrides")
    ca.add_argument(
        "--targets", default=None, metavar="Q1,Q2", help="calibrate against these targets (quantity names) only"
    )
    ca.add_argument("-q", "--quiet", action="store_true", help="print only the final lines")
    ca.add_argument("-v", "--verbose", action="store_true", help=VERBOSE_HELP)
    ca.add_argument("--force", action="store_true", help="continue a folder that holds another spec's calibration")
    _debug(ca)

    rp = sub.add_parser(
        "reproduce", help="reproduce the study: curves, minimum-stiffness pressures, figures, report.md"
    )
    rp.add_argument("-o", "--outdir", default="out/reproduce", help="output folder (default %(default)s)")
    rp.add_argument("--quick", action="store_true", help="coarse mesh and increments (under 2 minutes)")
    rp.add_argument("-j", "--jobs", type=int, default=None, help="parallel processes (default: the number of cores)")
    rp.add_argument(
        "--scenes", default=None, help="folder with single_bubble.yaml and double_bubble.yaml (default ./scenes)"
    )
    rp.add_argument(
        "--scene-set",
        choices=("both", "literature", "calibrated"),
        default="both",
        help="literature-default scenes (single_bubble, double_bubble), study-calibrated ones (study_single, "
        "study_double) or both, side by side in one claims table (default %(default)s)",
    )
    rp.add_argument("-q", "--quiet", action="store_true", help="print only the final lines")
    rp.add_argument("-v", "--verbose", action="store_true", help=VERBOSE_HELP)
    rp.add_argument("--force", action="store_true", help="replace case folders that hold a different run")
    _debug(rp)

    va = sub.add_parser("validate", help="check scene files against the schema without running them")
    va.add_argument("scenes", nargs="+", help="scene YAML files")
    va.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene key before checking (repeatable)",
    )
    sub.add_parser("schema", help="print the JSON Schema of scene files (published as docs/scene.schema.json)")
    return p


def _common(sp) -> None:
    sp.add_argument("-o", "--outdir", default=None, help="output folder (default: out/<scene name>_<command>)")
    sp.add_argument("-j", "--jobs", type=int, default=None, help="parallel processes (default: the number of cores)")
    sp.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene key in every case (repeatable)",
    )
    sp.add_argument("-q", "--quiet", action="store_true", help="print only the final lines")
    sp.add_argument("-v", "--verbose", action="store_true", help=VERBOSE_HELP)
    sp.add_argument(
        "--force",
        action="store_true",
        help="replace case folders that hold a different run (default: refuse; complete matching cases are reused)",
    )
    _debug(sp)


def _debug(sp) -> None:
    sp.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show the traceback of any error")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `tisim` command: parse `argv` (default: sys.argv[1:]), run the subcommand and
    return its exit code (listed in the module docstring); errors are one `error:` line unless --debug."""
    args = _parser().parse_args(argv)
    from .scene import SceneError

    if getattr(args, "verbose", False):
        import logging

        logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)

    previous = signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # also when started in the background (`cmd &`)
    try:
        commands = {
            "run": _run,
            "sweep": _sweep,
            "optimize": _optimize,
            "reproduce": _reproduce,
            "calibrate": _calibrate,
            "validate": _validate,
            "schema": _schema,
        }
        return commands[args.command](args)
    except SceneError as exc:
        if getattr(args, "debug", False):
            raise
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("interrupted: stopped by SIGINT/SIGTERM; rerun the same command to finish", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug, not bad input: one line unless --debug
        if getattr(args, "debug", False):
            raise
        print(
            f"error: internal error ({type(exc).__name__}: {exc}); rerun with --debug for the traceback",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    finally:
        signal.signal(signal.SIGTERM, previous)


def _terminate(signum, frame):
    """SIGTERM stops like Ctrl-C: runs keep their converged increments and mark the output incomplete."""
    raise KeyboardInterrupt


def _say(args):
    return (lambda msg: None) if args.quiet else (lambda msg: print(msg, flush=True))


def _default_out(args, scene_path: str, command: str) -> Path:
    return Path(args.outdir) if args.outdir else Path("out") / f"{Path(scene_path).stem}_{command}"


def _sweep(args) -> int:
    from .sweep import case_reporter, count_complete, parse_param, sweep

    from .progress import Progress

    params = [parse_param(t) for t in args.param]
    out = _default_out(args, args.scene, "sweep")
    n_cases = math.prod(len(v) for _, v in params)
    try:
        with Progress(n_cases, "sweep", args.quiet, unit="case") as bar:
            res = sweep(
                args.scene,
                params,
                out,
                args.jobs,
                args.overrides,
                case_reporter(bar.say, bar.step),
                args.scheduler,
                force=args.force,
            )
    except KeyboardInterrupt:  # run_cases has stopped the workers
        done = count_complete(out)
        print(f"interrupted: {done} of {n_cases} cases complete in {out}; rerun the same command to finish")
        raise
    failed = [c.case.name for c in res.cases if not c.converged]
    print(
        f"sweep: {len(res.cases)} cases -> {out / 'sweep.csv'}"
        + (f"; not converged: {', '.join(failed)}" if failed else "")
    )
    return EXIT_NUMERICAL if failed else EXIT_OK


def _optimize(args) -> int:
    from .optimize import minimize_stiffness
    from .scene import SceneError
    from .sweep import case_reporter

    try:
        lo, hi = (float(v) for v in args.range.split(","))
    except ValueError:
        raise SceneError(f"--range: {args.range}: expected LO,HI (two numbers)") from None
    out = _default_out(args, args.scene, "optimize")
    res = minimize_stiffness(
        args.scene,
        args.param,
        lo,
        hi,
        out,
        tol=args.tol,
        kind=args.stiffness,
        at_force=args.at_force,
        points=args.points,
        increments=args.increments,
        jobs=args.jobs,
        overrides=args.overrides,
        progress=case_reporter(_say(args)),
        force=args.force,
    )
    print(f"optimize: {res.describe()} -> {out / 'optimize.json'}")
    if res.failed:
        print(
            f"error: {len(res.failed)} runs did not converge: " + ", ".join(f"{e.x:g}" for e in res.failed),
            file=sys.stderr,
        )
    return EXIT_OK if res.converged and not res.failed else EXIT_NUMERICAL


def _calibrate(args) -> int:
    from .calibrate import calibrate
    from .scene import SceneError

    if args.trials is not None and args.trials < 1:
        raise SceneError(f"--trials: {args.trials}: expected a whole number >= 1")
    out = _default_out(args, args.spec, "calibrate")
    try:
        res = calibrate(
            args.spec, out, jobs=args.jobs, scheduler=args.scheduler, trials=args.trials, progress=_say(args),
            force=args.force, confirm=not args.no_confirm,
            only_targets=None if args.targets is None else [t.strip() for t in args.targets.split(",")],
        )  # fmt: skip
    except KeyboardInterrupt:
        print(f"interrupted: finished trials are kept in {out}; rerun the same command to continue")
        raise
    failed = sum(r["state"] != "COMPLETE" for r in res.trials)
    if res.best is None:
        print(f"error: calibrate: no trial completed ({failed} failed); see {out / 'calibrate.json'}", file=sys.stderr)
        return EXIT_NUMERICAL
    b = res.best
    qs = ", ".join(f"{q} = {v:.4g}" for q, v in b["quantities"].items())
    vals = ", ".join(f"{k} = {v:.5g}" if isinstance(v, float) else f"{k} = {v}" for k, v in b["values"].items())
    print(
        f"calibrate: {len(res.trials)} trials ({failed} failed), {res.wall_s:.0f} s; best trial {b['number']} "
        f"(objective {b['objective']:.4g}): {vals}; {qs} -> {out / 'calibrate.json'}, {out / 'best'}"
    )
    if res.confirm is not None:
        cq = ", ".join(f"{q} = {v:.4g}" for q, v in res.confirm["quantities"].items())
        print(f"confirmed with {' '.join(res.confirm['overrides'])}: {cq}, objective {res.confirm['objective']:.4g}")
        if res.confirm["failures"]:
            print("warning: the confirmation had failures: " + "; ".join(res.confirm["failures"]), file=sys.stderr)
    return EXIT_OK


def _reproduce(args) -> int:
    from .progress import Progress
    from .reproduce import SCENE_SETS, ReproductionError, reproduce_all

    sets = [c for c in SCENE_SETS if args.scene_set in ("both", c.name)]
    try:
        with Progress(None, "reproduce", args.quiet, unit="run") as bar:  # the search decides the run count
            data = reproduce_all(
                args.outdir, quick=args.quick, jobs=args.jobs, scene_dir=args.scenes, progress=bar.say,
                tick=bar.step, force=args.force, scene_sets=sets,
            )  # fmt: skip
    except ReproductionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_NUMERICAL
    for name, d in data["scene_sets"].items():
        k = data["prediction_counts"][name]
        print(f"{d['scene_set_title']}:")
        for c in d["claims"]:
            print(f"  {c['verdict']:>22}: {c['claim']}  (study {c['study']}; ours {c['ours']})")
        print(
            f"  predictions: {k['agree']} agree, {k['partly']} partly, {k['disagree']} disagree of {k['predictions']}"
        )
    print(
        f"reproduce ({data['resolution']}): {Path(args.outdir) / 'report.md'} "
        f"({', '.join(data['scene_sets'])}), {data['wall_time_s']:.0f} s"
    )
    return EXIT_OK


def _validate(args) -> int:
    """Every file is checked; one line each (ok, or the error); exit 2 if any failed."""
    from .scene import SceneError, load_scene

    failed = 0
    for path in args.scenes:
        try:
            scene = load_scene(path, args.overrides)
            print(f"ok: {path} ({scene.name}, loading.type {scene.loading.type})")
        except SceneError as exc:
            failed += 1
            print(f"error: {exc}")
    return EXIT_INPUT if failed else EXIT_OK


def _schema(args) -> int:
    from .schema import schema_text

    sys.stdout.write(schema_text())
    return EXIT_OK


def _run(args) -> int:
    from .outlock import LOCK_NAME, output_lock
    from .scene import SceneError, load_scene

    scene = load_scene(args.scene, args.overrides)
    outdir = Path(args.outdir) if args.outdir else Path("out") / scene.name
    if outdir.exists() and not outdir.is_dir():
        raise SceneError(f"{outdir}: output folder is a file; choose another folder with -o")
    with output_lock(outdir):  # one writer: a second run into this folder gets exit 2 naming this one
        if any(p.name != LOCK_NAME for p in outdir.iterdir()) and not args.force:
            raise SceneError(
                f"{outdir}: output folder exists and is not empty; use --force to overwrite or -o elsewhere"
            )
        return _run_locked(args, scene, outdir)


def _run_locked(args, scene, outdir: Path) -> int:
    from contextlib import nullcontext

    from .progress import Progress
    from .runs import RUN_KINDS, run

    kind = RUN_KINDS[scene.loading.type]
    if kind.plot_process:
        from .plot_process import PlotProcess

        plots = PlotProcess()  # imports matplotlib on the other core while the kernels compile
    else:
        plots = nullcontext(None)
    with plots as plotter:
        bar = Progress(kind.ticks(scene), scene.name, args.quiet, unit=kind.unit)
        bar.say(f"tisim {__version__}: {scene.source} -> {outdir}{kind.label}")
        with bar:
            outcome = run(scene, outdir, bar.say, bar.step)
        outcome.write(outdir, plotter)
        if plotter is not None:
            plotter.close()  # the figure is written
    if outcome.interrupted:
        print(f"interrupted: {outcome.failure}; partial output in {outdir} (complete: false)", file=sys.stderr)
        return EXIT_INTERRUPTED
    if outcome.console:
        print(outcome.console)
    if not outcome.converged:
        print(f"error: {outcome.failure}", file=sys.stderr)
        return EXIT_NUMERICAL
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
