"""Find the value of one scene key (default: the initial pressure ratio) that
minimises the contact stiffness, by a bracketing search over real runs.

    tisim optimize SCENE.yaml --param gas.initial_pressure_ratio --range 0,0.8

Search: evaluate `points` equally spaced values over the range (in parallel);
then, round by round, take the best value x_b and its sampled neighbours
x_a < x_b < x_c, and evaluate the midpoints of [x_a, x_b] and [x_b, x_c] (the
thirds of the one interval when x_b is a bound of the range). The bracket
halves each round. It stops when both neighbours are within `tol` of x_b: for a
stiffness that is unimodal over the range the minimiser then lies within `tol`
of the reported value. A sampled curve that is not unimodal is reported.
"""

from __future__ import annotations

import csv
import io
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .curves import stiffness
from .outlock import locks_output
from .result import atomic_write_text, draws_figure, save_figure, write_json
from .scene import SceneError, load_scene
from .sweep import Case, CaseResult, SceneSource, Workers, run_cases

MAX_ROUNDS = 12


@dataclass
class Evaluation:
    x: float
    stiffness: float  # N/m^2 (nan if the run did not converge)
    case: CaseResult | None = None
    round: int = 0


@dataclass
class OptimizeResult:
    """Outcome of `minimize_stiffness`: every evaluated value of `param` over [lo, hi] with its stiffness
    (N/m^2), the search rounds, and the best value with its bracket."""

    param: str
    lo: float
    hi: float
    tol: float
    kind: str  # secant | tangent
    at_force: float | None
    evaluations: list = field(default_factory=list)  # Evaluation, sorted by x
    rounds: int = 0

    @property
    def found(self) -> bool:
        """At least one run converged (failed runs have a nan stiffness and are left out)."""
        return any(np.isfinite(e.stiffness) for e in self.evaluations)

    @property
    def best(self) -> Evaluation | None:
        """The converged evaluation with the lowest stiffness (None if no run converged)."""
        ok = [e for e in self.evaluations if np.isfinite(e.stiffness)]
        return min(ok, key=lambda e: e.stiffness) if ok else None

    @property
    def bracket(self) -> tuple[float, float]:
        """(x_a, x_c): the converged sampled values either side of the best one (the best itself at a
        bound of the samples); (lo, hi) if no run converged."""
        if not self.found:
            return self.lo, self.hi
        xs = [e.x for e in self.evaluations if np.isfinite(e.stiffness)]
        b = xs.index(self.best.x)
        return xs[max(b - 1, 0)], xs[min(b + 1, len(xs) - 1)]

    @property
    def converged(self) -> bool:
        """The search met its tolerance: both bracket ends within `tol` of the best value."""
        if not self.found:
            return False
        a, c = self.bracket
        x = self.best.x
        return max(x - a, c - x) <= self.tol * (1 + 1e-9)

    @property
    def at_bound(self) -> bool:
        """The best value is `lo` or `hi`: the minimum may lie outside the searched range."""
        return self.found and self.best.x in (self.lo, self.hi)

    @property
    def unimodal(self) -> bool:
        """Sampled stiffness falls to the best value and rises after it."""
        k = np.array([e.stiffness for e in self.evaluations if np.isfinite(e.stiffness)])
        if len(k) == 0:
            return False
        b = int(np.argmin(k))
        return bool(np.all(np.diff(k[: b + 1]) <= 0) and np.all(np.diff(k[b:]) >= 0))

    @property
    def failed(self) -> list:
        """The evaluations whose run did not converge (nan stiffness)."""
        return [e for e in self.evaluations if not np.isfinite(e.stiffness)]

    def describe(self) -> str:
        """One line: the best value and stiffness, bracket, tolerance, runs and rounds, and any warnings."""
        failed = f"; {len(self.failed)} runs did not converge" if self.failed else ""
        if not self.found:
            return f"{self.param}: no run converged ({len(self.evaluations)} runs; see cases/*/summary.json)"
        b = self.best
        a, c = self.bracket
        where = " (at the bound of the range)" if self.at_bound else ""
        shape = "" if self.unimodal else "; WARNING: the sampled stiffness is not unimodal"
        state = "converged" if self.converged else "NOT converged"
        return (
            f"{self.param} = {b.x:.4g}{where} minimises the {self.kind} stiffness: {b.stiffness:.5g} N/m^2; "
            f"bracket [{a:.4g}, {c:.4g}], tolerance {self.tol:g}, {len(self.evaluations)} runs in "
            f"{self.rounds} rounds, {state}{shape}{failed}"
        )

    def to_dict(self) -> dict:
        """JSON-ready record of the search (what optimize.json holds), including every evaluation."""
        a, c = self.bracket
        return {
            "param": self.param,
            "range": [self.lo, self.hi],
            "tolerance": self.tol,
            "stiffness": self.kind,
            "at_force_N_per_m": self.at_force,
            "best_value": self.best.x if self.found else None,
            "best_stiffness_N_per_m2": self.best.stiffness if self.found else None,
            "bracket": [a, c],
            "converged": self.converged,
            "at_bound": self.at_bound,
            "unimodal": self.unimodal,
            "runs": len(self.evaluations),
            "rounds": self.rounds,
            "evaluations": [
                {
                    "value": e.x,
                    "stiffness_N_per_m2": e.stiffness,
                    "round": e.round,
                    "case": e.case.case.name if e.case else "",
                }
                for e in self.evaluations
            ],
        }


def case_stiffness(case: CaseResult, kind: str, at_force: float | None) -> float:
    """The case's secant or tangent (at `at_force`, N/m) stiffness in N/m^2; nan if its run did not converge."""
    if not case.converged:
        return float("nan")
    return stiffness(case.displacement, case.force, kind, at_force)


@locks_output()
def minimize_stiffness(
    scene: SceneSource,
    param: str,
    lo: float,
    hi: float,
    outdir,
    tol: float = 0.01,
    kind: str = "secant",
    at_force: float | None = None,
    points: int = 5,
    initial: list[float] | None = None,
    jobs: int | None = None,
    overrides=(),
    known: list[tuple[float, CaseResult]] = (),
    progress=None,
    force: bool = False,
    increments: int | None = None,
    workers=None,
    scheduler: str | None = None,
) -> OptimizeResult:
    """Bracketing search (module docstring). The first round runs `initial` (default:
    `points` equally spaced values over [lo, hi]); `known` are (value, CaseResult) pairs
    already run with the same scene and overrides, which replace that round. Each
    run's folder is written under `outdir/cases`. The runs go to `scheduler` (a Dask
    scheduler address, see `sweep.run_cases`), else to `workers` (a `sweep.Workers` pool),
    else to one pool of `jobs` processes kept for the whole search.

    `increments`: loading increments of the search's own runs (default: the scene's). The
    secant stiffness needs only the state at d_max, which for frictionless contact and
    hyperelastic materials does not depend on the load path: fewer, larger increments
    reach it in fewer relaxation steps (the step count per increment hardly grows with
    its size). Their curves then have only that many points; with friction the end state
    depends on the path, so `increments` is refused there, as it is for the tangent
    stiffness, which interpolates the curve."""
    if not hi > lo:
        raise SceneError(f"--range: {lo:g},{hi:g}: expected lo < hi")
    if not tol > 0:
        raise SceneError(f"--tol: {tol:g}: expected a positive tolerance")
    if kind == "tangent" and at_force is None:
        raise SceneError("--stiffness tangent: needs --at-force F (N/m)")
    if increments is not None:
        _check_path_free(scene, overrides, kind, increments)
        overrides = tuple(overrides) + (f"loading.increments={increments}",)
    outdir = Path(outdir)
    res = OptimizeResult(param, lo, hi, tol, kind, at_force)
    for x, c in known:
        res.evaluations.append(Evaluation(float(x), case_stiffness(c, kind, at_force), c, 0))
    with nullcontext(workers) if workers is not None else Workers(jobs) as pool:  # one pool for every round
        if not res.evaluations:
            first = list(np.linspace(lo, hi, max(points, 3))) if initial is None else list(initial)
            _evaluate(res, first, scene, overrides, outdir, jobs, 0, progress, force, pool, scheduler)
        while not _settled(res) and res.rounds < MAX_ROUNDS:
            xs = _next_points(res)
            if not _evaluate(res, xs, scene, overrides, outdir, jobs, res.rounds + 1, progress, force, pool, scheduler):
                break  # every next point already ran (and failed): the search cannot narrow further
            res.rounds += 1
    write_outputs(res, outdir)
    return res


def _check_path_free(scene, overrides, kind: str, increments: int) -> None:
    """`increments` may only change how the search's runs reach d_max, not what they find there."""
    if not (isinstance(increments, int) and increments >= 1):
        raise SceneError(f"--increments: {increments}: expected a whole number >= 1")
    if kind != "secant":
        raise SceneError("--increments: only with --stiffness secant (the tangent stiffness interpolates the curve)")
    friction = load_scene(scene, list(overrides)).contact.friction
    if friction != 0.0:
        raise SceneError(
            f"--increments: contact.friction is {friction:g}: expected 0 (with friction the state at d_max "
            "depends on the load path)"
        )


def _settled(res: OptimizeResult) -> bool:
    return res.converged or not res.found  # nothing converged: nothing to refine


def _next_points(res: OptimizeResult) -> list[float]:
    """Midpoints between the best value and its nearest sampled neighbours, counting runs
    that failed (so the search narrows towards a failed value instead of stalling on it)."""
    b = res.best.x
    xs = sorted(e.x for e in res.evaluations)
    i = xs.index(b)
    a, c = xs[max(i - 1, 0)], xs[min(i + 1, len(xs) - 1)]
    if a == b:  # best at the lower end of the samples
        return [b + (c - b) / 3, b + 2 * (c - b) / 3]
    if c == b:
        return [a + (b - a) / 3, a + 2 * (b - a) / 3]
    return [(a + b) / 2, (b + c) / 2]


def _evaluate(res, xs, scene, overrides, outdir, jobs, rnd, progress, force=False, workers=None, scheduler=None) -> int:
    """Run the values not yet run; returns how many were new."""
    seen = {round(e.x, 12) for e in res.evaluations}
    xs = [float(x) for x in xs if round(float(x), 12) not in seen]
    short = res.param.split(".")[-1]
    cases = [
        Case(
            f"{len(res.evaluations) + i:03d}_{short}={x:.6g}",
            scene,
            ((res.param, repr(round(x, 12))),),
            tuple(overrides),
            figures=False,  # optimize.png draws the searched curve
        )
        for i, x in enumerate(xs)
    ]
    for x, c in zip(
        xs, run_cases(cases, outdir / "cases", jobs, progress, scheduler=scheduler, force=force, workers=workers)
    ):
        res.evaluations.append(Evaluation(x, case_stiffness(c, res.kind, res.at_force), c, rnd))
    res.evaluations.sort(key=lambda e: e.x)
    return len(xs)


def write_outputs(res: OptimizeResult, outdir: Path) -> None:
    """Write optimize.csv (one row per evaluation), optimize.json (`to_dict`) and optimize.png to `outdir`."""
    outdir.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([res.param, f"{res.kind}_stiffness_N_per_m2", "round", "case"])
    for e in res.evaluations:
        w.writerow([f"{e.x:.10g}", f"{e.stiffness:.10g}", e.round, e.case.case.name if e.case else ""])
    atomic_write_text(outdir / "optimize.csv", buf.getvalue())
    write_json(outdir / "optimize.json", res.to_dict())
    plot_search(res, outdir / "optimize.png")


def stiffness_label(kind: str, at_force: float | None) -> str:
    """Axis label naming the stiffness measure (secant, or tangent at `at_force`), with its unit."""
    if kind == "tangent":
        return f"tangent stiffness dF/dd at F = {at_force:g} N/m [N/m$^2$]"
    return "secant stiffness F(d_max)/d_max [N/m$^2$]"


@draws_figure
def plot_search(res: OptimizeResult, path) -> None:
    """Plot stiffness against the parameter for every converged run (coloured by round), star the minimum
    and mark runs that did not converge; saved as a PNG at `path`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [e for e in res.evaluations if np.isfinite(e.stiffness)]
    fig, ax = plt.subplots(figsize=(5.5, 4.0), dpi=120)
    ax.plot([e.x for e in ok], [e.stiffness for e in ok], "-", color="0.6", lw=1)
    sc = ax.scatter([e.x for e in ok], [e.stiffness for e in ok], c=[e.round for e in ok], cmap="viridis", zorder=3)
    fig.colorbar(sc, ax=ax, label="search round")
    b = res.best
    if b is not None:
        ax.plot([b.x], [b.stiffness], "r*", ms=14, zorder=4, label=f"minimum {res.param.split('.')[-1]} = {b.x:.3g}")
    for e in res.failed:  # runs that did not converge: marked on the lower axis
        ax.axvline(e.x, color="r", ls=":", lw=1)
        ax.plot([e.x], [0.0], "rx", transform=ax.get_xaxis_transform(), ms=9, clip_on=False)
    if res.failed:
        ax.plot([], [], "rx", label=f"{len(res.failed)} run(s) not converged")
    if b is not None or res.failed:
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel(res.param)
    ax.set_ylabel(stiffness_label(res.kind, res.at_force))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)
