"""Fit scene keys to targets over real runs: `tisim calibrate SPEC.yaml`.

The spec (`tisim.studyspec`) names the scenes, the free keys with bounds, the
quantities computed from the runs of one point and the targets. Each trial is one
point: its quantities (minimum-stiffness pressures through `tisim.optimize`'s
search, forces, strains at a force, summary values, ratios) are computed from runs
in the shared worker pool (or on a Dask cluster), and its objective is

    sum_t  w_t ((q_t - value_t) / tolerance_t)^2

Optuna's TPE sampler proposes the points (a model-based search that copes with a
few continuous and categorical keys, a noisy objective and failed trials; its
SQLite storage makes a calibration resumable). Reproducibility: each trial's
sampler is seeded with (seed, trial number), so a proposal depends only on the
seed and the finished trials, and a calibration interrupted and rerun (its
unfinished trial evaluated again from the runs it left) ends at the same point as
one run straight through.

Outputs in OUTDIR: calibrate.db (the Optuna storage), calibrate.json (spec, best
point, every trial), calibrate.csv, calibrate.png (objective per trial and best so
far), pareto.png (with `pareto:` in the spec), best/<scene>.yaml (the best point as
ready-to-run scene files) and trials/NNNN/ (every trial's runs).
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .result import (  # noqa: F401 (strict_json: tools)
    atomic_write_text,
    draws_figure,
    load_fields,
    save_figure,
    strict_json,
    write_json,
)
from .outlock import locks_output
from .scene import SceneError, load_scene, parse_yaml
from .studyspec import Spec, assignments, load_spec
from .sweep import Case, Workers, run_cases

STORAGE = "calibrate.db"


# ----------------------------------------------------------------------------- one point


@dataclass
class PointResult:
    """The quantities of one point (nan where a run failed) and why any failed."""

    values: dict  # parameter name -> value
    quantities: dict = field(default_factory=dict)  # name -> float
    failures: list = field(default_factory=list)  # one line each
    runs: int = 0
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.failures and all(math.isfinite(v) for v in self.quantities.values())


def evaluate_point(
    spec: Spec,
    values: dict,
    outdir,
    workers: Workers | None = None,
    scheduler: str | None = None,
    overrides: tuple | None = None,
    force: bool = False,
) -> PointResult:
    """Compute every quantity of `spec` at the point `values` (parameter name -> value), with
    runs under `outdir` (complete runs there are reused). The scenes' quantities run side by
    side on `workers`. `overrides`: instead of the spec's overrides (e.g. its confirmation
    resolution). A run that fails makes its quantities nan, with the reason in `failures`."""
    t0 = time.perf_counter()
    outdir = Path(outdir)
    res = PointResult(dict(values))
    base = tuple(spec.overrides if overrides is None else overrides)
    try:
        assigns = assignments(spec, values)
        for sname, a in assigns.items():
            load_scene(spec.scenes[sname], list(base) + a)
    except (SceneError, ValueError, ZeroDivisionError) as exc:  # a point whose geometry is invalid
        res.failures.append(f"scene: {exc}")
        res.quantities = {q: float("nan") for q in spec.quantities}
        return res
    by_scene: dict = {}
    for q in spec.quantities.values():
        if q.kind != "ratio":
            by_scene.setdefault(q.scene, []).append(q)
    with nullcontext(workers) if workers is not None else Workers() as pool:
        with ThreadPoolExecutor(max(1, len(by_scene))) as threads:
            futures = {
                s: threads.submit(
                    _scene_quantities, spec, s, qs, base + tuple(assigns[s]), outdir, pool, scheduler, force
                )
                for s, qs in by_scene.items()
            }
            for fut in futures.values():
                vals, fails, runs = fut.result()
                res.quantities.update(vals)
                res.failures += fails
                res.runs += runs
    for q in spec.quantities.values():  # in dependency order
        if q.kind == "ratio":
            a, b = (res.quantities[n] for n in q.of)
            res.quantities[q.name] = a / b if b != 0 else float("nan")
    res.quantities = {n: res.quantities[n] for n in spec.quantities}
    res.wall_s = time.perf_counter() - t0
    return res


def _scene_quantities(spec: Spec, sname: str, qs: list, overrides: tuple, outdir: Path, pool, scheduler, force):
    """(values, failures, run count) of one scene's quantities: its searches first, then one
    batch of runs at the pressures the other quantities need (a search's run is reused for a
    value at its end state, and for any value when it ran with the scene's own increments)."""
    from .optimize import minimize_stiffness

    scene = str(spec.scenes[sname])
    vals, fails, runs = {}, [], 0
    at_end: dict = {}  # pressure -> CaseResult whose end state is known
    whole: dict = {}  # pressure -> CaseResult run with the scene's own increments (its whole curve)
    for q in qs:
        if q.kind != "min_pressure":
            continue
        increments = _search_increments(scene, overrides)
        try:
            o = minimize_stiffness(
                scene, spec.pressure_key, q.range[0], q.range[1], outdir / q.name, tol=q.tol,
                initial=list(q.initial) or None, overrides=overrides, workers=pool, scheduler=scheduler,
                increments=increments, force=force,
            )  # fmt: skip
        except SceneError as exc:
            vals[q.name] = float("nan")
            fails.append(f"{q.name}: {exc}")
            continue
        runs += len(o.evaluations)
        vals[q.name] = o.best.x if o.found else float("nan")
        if not o.found:
            fails.append(f"{q.name}: no run of the search converged")
        elif o.failed:  # a minimum found among the runs that converged may not be the minimum
            vals[q.name] = float("nan")
            fails.append(f"{q.name}: {len(o.failed)} runs of the search did not converge: " + ", ".join(
                f"{e.x:.4g}" for e in o.failed))  # fmt: skip
        for e in o.evaluations:
            if e.case is not None and e.case.converged:
                at_end.setdefault(round(e.x, 9), e.case)
                if increments is None:
                    whole.setdefault(round(e.x, 9), e.case)
    point_q = [q for q in qs if q.kind != "min_pressure"]
    need = {}
    for q in point_q:
        key = round(q.pressure, 9)
        end_only = q.kind == "summary" or (q.kind == "force" and q.displacement is None)
        if key not in whole and not (end_only and key in at_end):
            need[key] = q.pressure
    done = {}
    if need:
        cases = [
            Case(f"{sname}_p={p:.6g}", scene, ((spec.pressure_key, repr(p)),), overrides, figures=False)
            for p in need.values()
        ]
        for key, r in zip(need, run_cases(cases, outdir / "runs", workers=pool, scheduler=scheduler, force=force)):
            done[key] = r
        runs += len(cases)
    extended = {}
    for q in point_q:
        key = round(q.pressure, 9)
        r = done.get(key) or whole.get(key) or at_end.get(key)
        if r is None or not r.converged:
            vals[q.name] = float("nan")
            fails.append(f"{q.name}: run at {q.pressure:g} did not converge: {r.summary['failure'] if r else ''}")
            continue
        if q.kind == "force":
            d = r.displacement[-1] if q.displacement is None else q.displacement
            if d > r.displacement[-1] * (1 + 1e-9):
                raise SceneError(f"quantities.{q.name}.displacement: {d:g} m beyond the scene's maximum")
            vals[q.name] = float(np.interp(d, r.displacement, r.force))
        elif q.kind == "summary":
            vals[q.name] = summary_value(r.summary, q.key, f"{spec.path}: quantities.{q.name}.key")
        else:  # strain_at_force
            if r.force[-1] < q.force:  # the curve stops short of the force: continue it further
                if key not in extended:
                    extended[key] = _extend(spec, sname, q, r, overrides, outdir, pool, scheduler, force)
                    runs += 1
                r = extended[key]
            try:
                vals[q.name] = strain_at_force(r.outdir, q.force)
            except (ValueError, OSError) as exc:
                vals[q.name] = float("nan")
                fails.append(f"{q.name}: {exc}")
    return vals, fails, runs


def summary_value(summary: dict, key: str, where: str) -> float:
    """A numeric summary.json value by dotted key (list items by index: `cells.0.final_pressure_Pa`)."""
    v = summary
    for part in key.split("."):
        if isinstance(v, list) and part.isdigit() and int(part) < len(v):
            v = v[int(part)]
        elif isinstance(v, dict) and part in v:
            v = v[part]
        else:
            raise SceneError(f"{where}: {key!r}: no such summary.json value")
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        raise SceneError(f"{where}: {key!r}: expected a numeric summary.json value, got {type(v).__name__}")
    return float(v)


def _search_increments(scene: str, overrides: tuple) -> int | None:
    """The searches' runs: 3 load increments when the end state does not depend on the path
    (frictionless; `minimize_stiffness`), else the scene's own."""
    return 3 if load_scene(scene, list(overrides)).contact.friction == 0.0 else None


def _extend(spec, sname, q, r, overrides, outdir, pool, scheduler, force):
    """Rerun `r` beyond its maximum displacement, with its increment size, until it passes `q.force`."""
    d_max = float(r.displacement[-1])
    inc = d_max / max(len(r.displacement) - 1, 1)
    reach = d_max * min(q.force / max(float(r.force[-1]), 1e-9), 3.0) * 1.15
    n = int(math.ceil(reach / inc - 1e-9))
    over = overrides + (f"loading.max_displacement={n * inc!r}", f"loading.increments={n}")
    case = Case(f"{sname}_p={q.pressure:.6g}_to_{n * inc * 1e3:.3g}mm", str(spec.scenes[sname]),
                ((spec.pressure_key, repr(q.pressure)),), over, figures=False)  # fmt: skip
    return run_cases([case], outdir / "runs", workers=pool, scheduler=scheduler, force=force)[0]


def strain_at_force(case_dir, force: float) -> float:
    """Largest |J - 1| over the soft tissue at exactly `force` (N/m), the fields linear in the
    load between the converged increments that bracket it (ValueError if none does)."""
    from .mesh.fingertip import SOFT_TISSUE

    f = load_fields(case_dir)
    _, _, J = f.at_force(force)
    soft = np.isin(f.elem_layer, SOFT_TISSUE)
    return float(np.max(np.abs(J[soft] - 1.0)))


# ----------------------------------------------------------------------------- objective


def objective(spec: Spec, quantities: dict) -> float:
    """sum w ((q - value) / tolerance)^2 over the targets (nan if a target's quantity is nan)."""
    return float(sum(t.weight * ((quantities[t.quantity] - t.value) / t.tolerance) ** 2 for t in spec.targets))


def target_errors(spec: Spec, quantities: dict) -> dict:
    """quantity -> (q - value) / tolerance for every target."""
    return {t.quantity: (quantities[t.quantity] - t.value) / t.tolerance for t in spec.targets}


# ----------------------------------------------------------------------------- the search


@dataclass
class CalibrationResult:
    """A calibration's spec and folder, every finished trial (dicts: study, number, state, values,
    quantities, errors, objective, failures, runs, wall_s), the best one, the confirmation rerun of
    the best point (or None) and this invocation's wall time (s)."""

    spec: Spec
    outdir: Path
    trials: list  # dicts (see `_trial_record`), every study, by study then number
    best: dict | None
    confirm: dict | None = None
    wall_s: float = 0.0


def _studies(spec: Spec) -> list[tuple[str, dict]]:
    """(study name, fixed values): one study, or one per value of each per_value parameter."""
    fixed = [p for p in spec.parameters if p.per_value]
    if not fixed:
        return [(spec.name, {})]
    out = [(spec.name, {})]
    for p in fixed:
        out = [(f"{n}[{p.name}={v}]", {**f, p.name: v}) for n, f in out for v in p.choices]
    return out


def _sampler(spec: Spec, number: int):
    import optuna

    return optuna.samplers.TPESampler(
        seed=spec.seed * 100003 + number, n_startup_trials=spec.startup_trials, multivariate=True, group=True
    )


def _suggest(trial, spec: Spec, fixed: dict) -> dict:
    values = {}
    for p in spec.parameters:
        if p.name in fixed:
            values[p.name] = fixed[p.name]
        elif p.categorical:
            values[p.name] = trial.suggest_categorical(p.name, list(p.choices))
        else:
            values[p.name] = trial.suggest_float(p.name, p.lo, p.hi, log=p.log)
    return values


@locks_output()
def calibrate(
    spec_path,
    outdir,
    jobs: int | None = None,
    scheduler: str | None = None,
    trials: int | None = None,
    progress: Callable[[str], None] | None = None,
    force: bool = False,
    confirm: bool = True,
    only_targets=None,
    workers: Workers | None = None,
) -> CalibrationResult:
    """Run (or resume) the calibration of `spec_path` into `outdir`; see the module docstring.
    `trials` overrides the spec's trial count (per study). `confirm`: rerun the best point
    with the spec's `confirm_overrides` (if any) and record it. `only_targets`: calibrate
    against these targets only (quantity names; parameters of scenes they do not run are
    left out). `workers`: a `sweep.Workers` pool to run on instead of one of its own (e.g. shared
    by several calibrations: Taichi starts once per worker)."""
    import warnings

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    t0 = time.perf_counter()
    spec = load_spec(spec_path, only_targets)
    n_trials = spec.trials if trials is None else int(trials)
    if not spec.targets:
        raise SceneError(f"{spec.path}: targets: expected at least one target to calibrate against")
    say = progress or (lambda msg: None)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    storage = f"sqlite:///{(out / STORAGE).resolve()}"
    digest = spec.digest()
    with nullcontext(workers) if workers is not None else Workers(jobs) as pool:
        for sname, fixed in _studies(spec):
            study = optuna.create_study(study_name=sname, storage=storage, direction="minimize", load_if_exists=True)
            held = study.user_attrs.get("spec_digest")
            if held is None:
                study.set_user_attr("spec_digest", digest)
            elif held != digest and not force:
                raise SceneError(
                    f"{out}: holds a calibration of another spec or scene ({STORAGE} study {sname}); "
                    "use --force to continue it anyway, or another output folder"
                )
            _resume_unfinished(study, spec, fixed, out, pool, scheduler, force, say)
            while True:
                finished = [t for t in study.get_trials(deepcopy=False) if t.state.is_finished()]
                if len(finished) >= n_trials:
                    break
                number = len(study.get_trials(deepcopy=False))
                study.sampler = _sampler(spec, number)
                trial = study.ask()
                values = _suggest(trial, spec, fixed)
                _run_trial(study, trial, values, spec, out, pool, scheduler, force, say, len(finished) + 1, n_trials)
        records = _all_trials(spec, storage)
        best = _best(records)
        conf = None
        if confirm and best is not None and spec.confirm_overrides:
            say(
                f"confirm: the best point (trial {best['study']} #{best['number']}) with {list(spec.confirm_overrides)}"
            )
            pr = evaluate_point(spec, best["values"], out / "confirm", pool, scheduler, spec.confirm_overrides, force)
            conf = _point_record(spec, pr) | {"overrides": list(spec.confirm_overrides)}
    res = CalibrationResult(spec, out, records, best, conf, time.perf_counter() - t0)
    write_outputs(res)
    return res


def _resume_unfinished(study, spec, fixed, out, pool, scheduler, force, say) -> None:
    """A trial left running by an interrupted calibration: evaluate it again (its complete
    runs are reused) and record it under its own number, as if never interrupted."""
    import optuna

    for t in study.get_trials(deepcopy=False):
        if t.state == optuna.trial.TrialState.RUNNING:
            values = {**fixed, **t.params}
            say(f"resume: trial {t.number} was interrupted; evaluating it again")
            trial = optuna.trial.Trial(study, t._trial_id)  # the same trial, so its number stays
            _run_trial(study, trial, values, spec, out, pool, scheduler, force, say, t.number + 1, None)


def _run_trial(study, trial, values, spec, out, pool, scheduler, force, say, k, n) -> None:
    """Evaluate one trial's point, store its values, quantities and failures with it, tell Optuna."""
    from optuna.trial import TrialState

    sname = study.study_name
    folder = out / "trials" / _trial_folder(sname, spec.name, trial.number)
    pr = evaluate_point(spec, values, folder, pool, scheduler, None, force)
    rec = _point_record(spec, pr)
    for key in ("values", "quantities", "failures", "runs", "wall_s"):
        trial.set_user_attr(key, rec[key])
    if pr.ok and math.isfinite(rec["objective"]):
        study.tell(trial, rec["objective"])
    else:  # recorded as failed, not fatal: the sampler learns nothing from it
        study.tell(trial, state=TrialState.FAIL)
    qtxt = ", ".join(f"{q} {v:.4g}" for q, v in pr.quantities.items())
    state = f"objective {rec['objective']:.4g}" if pr.ok else "FAILED: " + "; ".join(pr.failures)[:300]
    say(f"  [{k}/{n or '?'}] {sname} trial {trial.number}: {_fmt_values(values)} -> {qtxt}; {state}; {pr.wall_s:.0f} s")


def _trial_folder(sname: str, name: str, number: int) -> str:
    tag = sname[len(name) :].strip("[]").replace("=", "-").replace(",", "_")
    return (f"{tag}/" if tag else "") + f"{number:04d}"


def _fmt_values(values: dict) -> str:
    return ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in values.items())


def _point_record(spec: Spec, pr: PointResult) -> dict:
    return {
        "values": pr.values,
        "quantities": pr.quantities,
        "errors": target_errors(spec, pr.quantities),
        "objective": objective(spec, pr.quantities) if pr.ok else float("nan"),
        "failures": pr.failures,
        "runs": pr.runs,
        "wall_s": pr.wall_s,
    }


def _all_trials(spec: Spec, storage: str) -> list[dict]:
    import optuna

    out = []
    for sname, _ in _studies(spec):
        try:
            study = optuna.load_study(study_name=sname, storage=storage)
        except KeyError:
            continue
        for t in study.get_trials(deepcopy=False):
            if not t.state.is_finished():
                continue
            q = {k: (float("nan") if v is None else v) for k, v in t.user_attrs.get("quantities", {}).items()}
            out.append(
                {
                    "study": sname,
                    "number": t.number,
                    "state": t.state.name,
                    "values": t.user_attrs.get("values", t.params),
                    "quantities": q,
                    "errors": target_errors(spec, q) if q else {},
                    "objective": t.value if t.value is not None else float("nan"),
                    "failures": t.user_attrs.get("failures", []),
                    "runs": t.user_attrs.get("runs", 0),
                    "wall_s": t.user_attrs.get("wall_s", float("nan")),
                }
            )
    return out


def _best(records: list[dict]) -> dict | None:
    ok = [r for r in records if r["state"] == "COMPLETE" and math.isfinite(r["objective"])]
    return min(ok, key=lambda r: (r["objective"], r["study"], r["number"])) if ok else None


# ----------------------------------------------------------------------------- outputs


def write_outputs(res: CalibrationResult) -> None:
    """calibrate.json, calibrate.csv, calibrate.png, pareto.png (if the spec asks) and best/*.yaml."""
    spec, out = res.spec, res.outdir
    data = {
        "spec": str(spec.path),
        "name": spec.name,
        "seed": spec.seed,
        "spec_digest": spec.digest(),
        "targets": [t.__dict__ for t in spec.targets],
        "parameters": [
            {
                "name": p.name,
                "range": None if p.categorical else [p.lo, p.hi],
                "log": p.log,
                "choices": list(p.choices),
                "per_value": p.per_value,
                "source": p.source,
            }
            for p in spec.parameters
        ],  # fmt: skip
        "trials_finished": len(res.trials),
        "trials_failed": sum(r["state"] != "COMPLETE" for r in res.trials),
        "runs": sum(r.get("runs", 0) for r in res.trials),
        "runs_this_invocation_s": res.wall_s,
        "best": res.best,
        "confirm": res.confirm,
        "trials": res.trials,
    }
    write_json(out / "calibrate.json", data)
    atomic_write_text(out / "calibrate.csv", _csv(spec, res.trials))
    if res.trials:
        plot_convergence(res.trials, out / "calibrate.png")
        if spec.pareto:
            plot_pareto(spec, res.trials, out / "pareto.png")
    if res.best is not None:
        (out / "best").mkdir(exist_ok=True)
        for sname, text in best_scene_texts(spec, res.best).items():
            atomic_write_text(out / "best" / f"{sname}.yaml", text)


def _csv(spec: Spec, trials: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    pn, qn = [p.name for p in spec.parameters], list(spec.quantities)
    w.writerow(["study", "trial", "state"] + pn + qn + ["objective", "wall_s", "failure"])
    for r in trials:
        cells = [r["values"].get(p, "") for p in pn] + [r["quantities"].get(q, float("nan")) for q in qn]
        cells += [r["objective"], r["wall_s"], "; ".join(r["failures"])]
        w.writerow([r["study"], r["number"], r["state"]] + [f"{c:.10g}" if isinstance(c, float) else c for c in cells])
    return buf.getvalue()


@draws_figure
def plot_convergence(trials: list[dict], path) -> None:
    """Objective per trial (log scale; failed trials marked) and the best so far, one line per study."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.0), dpi=120)
    for sname in dict.fromkeys(r["study"] for r in trials):
        rs = sorted((r for r in trials if r["study"] == sname), key=lambda r: r["number"])
        x = [r["number"] for r in rs]
        y = np.array([r["objective"] for r in rs], dtype=float)
        ok = np.isfinite(y)
        pts = ax.semilogy(np.array(x)[ok], y[ok], "o", ms=3, alpha=0.5)[0]
        best = np.fmin.accumulate(np.where(ok, y, np.inf))
        ax.semilogy(x, np.where(np.isfinite(best), best, np.nan), "-", color=pts.get_color(), label=f"{sname}: best")
        bad = [xi for xi, o in zip(x, ok) if not o]
        if bad:
            ax.plot(
                bad, [0.0] * len(bad), "x", color=pts.get_color(), transform=ax.get_xaxis_transform(), clip_on=False
            )
    ax.set_xlabel("trial")
    ax.set_ylabel("objective  sum w ((q - target) / tol)$^2$")
    ax.set_title("calibration (x: failed trials)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of `points` (n, 2), both columns minimised."""
    keep = []
    for i, p in enumerate(points):
        dominated = np.any(np.all(points <= p, axis=1) & np.any(points < p, axis=1))
        if not dominated:
            keep.append(i)
    return np.array(keep, dtype=int)


@draws_figure
def plot_pareto(spec: Spec, trials: list[dict], path) -> None:
    """|error| of the two `pareto` targets for every complete trial, the non-dominated front joined."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b = spec.pareto
    ta = next(t for t in spec.targets if t.quantity == a)
    tb = next(t for t in spec.targets if t.quantity == b)
    rs = [r for r in trials if r["state"] == "COMPLETE"]
    pts = np.array([[r["quantities"][a], r["quantities"][b]] for r in rs], dtype=float).reshape(-1, 2)
    err = np.abs(pts - [ta.value, tb.value])
    fig, ax = plt.subplots(figsize=(5.5, 4.5), dpi=120)
    ax.scatter(pts[:, 0], pts[:, 1], s=12, c="0.6", label="trials")
    if len(pts):
        front = pareto_front(err)
        front = front[np.argsort(pts[front, 0])]
        ax.plot(pts[front, 0], pts[front, 1], "o-", color="C0", label="Pareto front (closest to both targets)")
    ax.plot([ta.value], [tb.value], "r*", ms=14, label="study")
    ax.axvspan(ta.value - ta.tolerance, ta.value + ta.tolerance, color="r", alpha=0.08)
    ax.axhspan(tb.value - tb.tolerance, tb.value + tb.tolerance, color="r", alpha=0.08)
    ax.set_xlabel(a)
    ax.set_ylabel(b)
    ax.set_title("shaded: the targets' tolerance bands", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    save_figure(fig, path)


def best_scene_texts(spec: Spec, best: dict, overrides: tuple = ()) -> dict:
    """scene name -> YAML text of the base scene with the best point's keys set, each
    calibrated key commented with its targets. The spec's run overrides (resolution) are
    not applied: the files run at the scene's own resolution."""
    values = best["values"]
    against = ", ".join(f"{t.quantity} = {t.value:g}" for t in spec.targets)
    out = {}
    for sname, assigns in assignments(spec, values).items():
        data = parse_yaml(Path(spec.scenes[sname]).read_text(), str(spec.scenes[sname]))
        from .scene import apply_override

        keys = []
        for a in list(overrides) + assigns:
            apply_override(data, a, str(spec.path))
            keys.append(tuple(p for p in a.split("=", 1)[0].replace("[", ".").replace("]", "").split(".") if p))
        load_scene(data)  # the file must load as it is written
        head = [
            f"# {spec.name}: {Path(spec.scenes[sname]).name} with the keys of the best point of",
            f"#   tisim calibrate {spec.path.name} (trial {best['study']} #{best['number']}, objective "
            f"{best['objective']:.4g}).",
            f"# CALIBRATED keys (marked below) were fitted jointly against: {against}.",
            "# Every other value is the base scene's; see its comments for their sources.",
        ]
        body = _yaml_lines(data, (), set(keys), f"calibrated against {against}")
        out[sname] = "\n".join(head + body) + "\n"
    return out


def _scalar(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, int):
        return str(v)
    return json.dumps(v) if any(c in str(v) for c in ":#{}[],&*!|>'\"%@`") or str(v) == "" else str(v)


def _yaml_lines(node, path: tuple, marked: set, note: str, indent: int = 0) -> list[str]:
    """Block YAML of plain dicts / lists / scalars, a comment on each `marked` leaf path."""
    pad = " " * indent
    lines = []
    if isinstance(node, dict):
        for k, v in node.items():
            p = path + (str(k),)
            if isinstance(v, (dict, list)) and v:
                lines.append(f"{pad}{k}:")
                lines += _yaml_lines(v, p, marked, note, indent + 2)
            else:
                text = "{}" if isinstance(v, dict) else "[]" if isinstance(v, list) else _scalar(v)
                lines.append(f"{pad}{k}: {text}" + (f"   # CALIBRATED: {note}" if p in marked else ""))
    else:
        for i, v in enumerate(node):
            p = path + (str(i),)
            if isinstance(v, dict) and v:
                sub = _yaml_lines(v, p, marked, note, indent + 2)
                lines.append(f"{pad}- " + sub[0].lstrip())
                lines += sub[1:]
            elif isinstance(v, list):
                lines.append(f"{pad}- [" + ", ".join(_scalar(x) for x in v) + "]")
            else:
                lines.append(f"{pad}- {_scalar(v)}" + (f"   # CALIBRATED: {note}" if p in marked else ""))
    return lines
