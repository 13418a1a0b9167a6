"""Reproduce the study (Med. Eng. Phys. 34(3):386-393, 2012) with one command.

    tisim reproduce [-o OUTDIR] [--quick] [-j N]

1. runs both configurations of a scene set (literature default: scenes/single_bubble.yaml,
   scenes/double_bubble.yaml; study-calibrated: scenes/study_single.yaml, study_double.yaml)
   at the study's initial pressures to its 3 mm displacement;
2. finds each one's minimum-stiffness pressure with the bracketing search of
   `tisim.optimize`, seeded with those curves; without friction the search's own
   runs take 3 load increments (the secant stiffness needs only the end state,
   which then does not depend on the path: `minimize_stiffness`), with friction
   the curves' increments;
3. evaluates the fields at exactly the reference force F = 104 N/m (linear in the
   load between the two converged increments that bracket it; a curve that stops
   below it, or a search run, is rerun with the curves' increment size) for
   dp0 = 0, the study's minimum-stiffness pressure and ours;
4. writes the figures, `reproduction.json` (every number) and `report.md` (one
   row per claim of the study, with its value, ours and a verdict). The setups, scene
   sets, claims and verdict rules are data: tisim/studies/wu2012_claims.yaml
   (`tisim.claims`).

Both configurations run as half models (the single bubble is centred on the
symmetry line; the full model gives the same force within 0.04 %, see
tests/test_scenarios.py). `--quick` uses 0.8 mm elements and 0.5 mm increments.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from . import __version__
from .curves import displacement_at_force, secant_stiffness
from .mesh.fingertip import INNER_SKIN, LAYER_NAMES, OUTER_SKIN, SOFT_TISSUE
from .optimize import minimize_stiffness
from .outlock import locks_output
from .result import Fields, atomic_write_text, load_fields, write_json
from .claims import BONE_ZONE, SceneSet, Setup, claims, default_study, prediction_counts
from .scene import SceneError, load_scene
from .sweep import Case, CaseResult, Workers, case_reporter, run_cases


class ReproductionError(RuntimeError):
    """A run the comparison needs did not converge (its summary.json says why)."""


STUDY = default_study()  # tisim/studies/wu2012_claims.yaml: setups, scene sets, claims
REFERENCE_FORCE = STUDY.reference_force  # N/m
SETUPS = STUDY.setups  # Setup: the literature scene files
SCENE_SETS = STUDY.scene_sets
PRESSURE_KEY = "gas.initial_pressure_ratio"


@dataclass(frozen=True)
class Resolution:
    name: str
    overrides: tuple
    tol: float  # minimum-stiffness pressure tolerance (in dp0 / p_at)
    search_increments: int  # loading increments of the search's own runs (see `minimize_stiffness`)


RESOLUTIONS = {
    "full": Resolution("full", ("symmetry=half",), 0.01, 3),
    "quick": Resolution("quick", ("symmetry=half", "mesh.element_size=0.8e-3", "loading.increments=6"), 0.025, 3),
}


def find_scene_dir(scene_dir=None, setups=SETUPS) -> Path:
    """The folder with the shipped scenes: the one given, else ./scenes, else the checkout's."""
    cands = (
        [Path(scene_dir)]
        if scene_dir is not None
        else [Path.cwd() / "scenes", Path(__file__).resolve().parents[1] / "scenes"]
    )
    for cand in cands:
        if all((cand / s.scene_file).is_file() for s in setups):
            return cand
    raise SceneError(
        f"--scenes: {scene_dir or './scenes'}: expected a folder with "
        + " and ".join(s.scene_file for s in setups)
        + " (run from the tisim checkout or pass --scenes)"
    )


@dataclass(frozen=True)
class _Runs:
    """Where and how one reproduction's runs go: resolution, scene and output folders, the
    shared worker pool and the progress callbacks."""

    res: Resolution
    scene_dir: Path
    out: Path
    jobs: int | None
    workers: Workers | None
    say: Callable[[str], None]
    report: Callable | None  # case_reporter: one line per finished case
    force: bool

    def scene(self, s: Setup) -> str:
        return str(self.scene_dir / s.scene_file)

    def case(self, name: str, s: Setup, p: float, extra: tuple = ()) -> Case:
        """One run of configuration `s` at dp0 / p_at = p with the resolution's overrides (+ `extra`)."""
        return Case(name, self.scene(s), ((PRESSURE_KEY, repr(p)),), self.res.overrides + tuple(extra))

    def run(self, cases: list[Case], folder: str) -> list[CaseResult]:
        """`run_cases` into out/folder on the shared pool; ReproductionError if any did not converge."""
        done = run_cases(cases, self.out / folder, self.jobs, self.report, force=self.force, workers=self.workers)
        _require_converged(done)
        return done


@locks_output()
def reproduce(
    outdir,
    quick: bool = False,
    jobs: int | None = None,
    scene_dir=None,
    progress=None,
    tick=None,
    force=False,
    scene_set: SceneSet = SCENE_SETS[0],
    workers: Workers | None = None,
) -> dict:
    """Run the whole reproduction of one scene set (default: the literature scenes) into
    `outdir`; returns the reproduction.json content. Every run goes to one pool of `jobs`
    worker processes (Taichi starts once per worker; or `workers`), and the single and the
    double setup go on side by side."""
    t0 = time.perf_counter()
    res = RESOLUTIONS["quick" if quick else "full"]
    out = Path(outdir)
    setups = scene_set.setups()
    sdir = find_scene_dir(scene_dir, setups)
    say = progress or (lambda msg: None)
    report = case_reporter(say, tick)

    for s in setups:  # every scene error before anything runs
        for p in s.pressures:
            load_scene(str(sdir / s.scene_file), list(res.overrides) + [f"{PRESSURE_KEY}={p!r}"])
    # 1.-3. per configuration (its curves, its search, its reference states), both side by side:
    # their runs share one pool of worker processes, which never waits for the other's stage
    threads = ThreadPoolExecutor(len(setups))
    with nullcontext(workers) if workers is not None else Workers(jobs) as workers:
        runs = _Runs(res, sdir, out, jobs, workers, say, report, force)
        try:
            futures = [threads.submit(_configuration, s, runs) for s in setups]
            wait(futures, return_when=FIRST_EXCEPTION)  # an error in one configuration stops both
            failed = [f.exception() for f in futures if f.done() and f.exception() is not None]
            if failed:
                raise failed[0]
            found = [f.result() for f in futures]
        except BaseException:
            workers.terminate()  # the other configuration's runs stop too
            raise
        finally:
            threads.shutdown()
    family = {s.name: fam for s, (fam, _, _) in zip(setups, found)}
    optimum = {s.name: opt for s, (_, opt, _) in zip(setups, found)}
    states = [st for _, _, sts in found for st in sts]
    curves = [c for s in setups for c in family[s.name]]

    # 4. outputs
    data = _collect(res, family, optimum, states, time.perf_counter() - t0, setups, scene_set)
    from . import figures

    figures.write_all(out, data, family, optimum, states, REFERENCE_FORCE)
    done = (
        curves
        + [e.case for o in optimum.values() for e in o.evaluations if e.round > 0]
        + [s.source for s in states if s.rerun]
    )
    data["runs"] = len(done)
    data["runs_reused"] = sum(r.reused for r in done)
    data["run_time_sum_s"] = sum(r.summary["wall_time_s"] for r in done)
    data["figures"] = sorted(p.name for p in out.glob("*.png"))
    data["wall_time_s"] = time.perf_counter() - t0
    write_json(out / "reproduction.json", data)
    atomic_write_text(out / "report.md", report_markdown(data))
    return data


@locks_output()
def reproduce_all(
    outdir, quick: bool = False, jobs: int | None = None, scene_dir=None, progress=None, tick=None, force=False,
    scene_sets=SCENE_SETS, workers: Workers | None = None,
) -> dict:  # fmt: skip
    """`reproduce` for each scene set into outdir/<name>/, the sets side by side on one worker
    pool (its own, or `workers`: one set's sequential search leaves a worker free, which the
    other's runs take), then the combined `report.md` (claims table with one column per scene
    set, prediction counts) and `reproduction.json` ({"scene_sets": {name: that set's record}})."""
    t0 = time.perf_counter()
    out = Path(outdir)
    for c in scene_sets:  # every scene error before anything runs
        find_scene_dir(scene_dir, c.setups())
    say = progress or (lambda m: None)
    for c in scene_sets:
        say(f"scene set {c.name} ({c.title}): {', '.join(c.scene_files)}")
    threads = ThreadPoolExecutor(len(scene_sets))
    with nullcontext(workers) if workers is not None else Workers(jobs) as workers:
        try:
            futures = [
                threads.submit(reproduce, out / c.name, quick, jobs, scene_dir, progress, tick, force, c, workers)
                for c in scene_sets
            ]
            wait(futures, return_when=FIRST_EXCEPTION)  # an error in one set stops the other
            failed = [f.exception() for f in futures if f.done() and f.exception() is not None]
            if failed:
                raise failed[0]
            found = {c.name: f.result() for c, f in zip(scene_sets, futures)}
        except BaseException:
            workers.terminate()
            raise
        finally:
            threads.shutdown()
    data = {
        "tisim_version": __version__,
        "resolution": next(iter(found.values()))["resolution"],
        "scene_sets": found,
        "prediction_counts": {n: prediction_counts(d["claims"]) for n, d in found.items()},
        "wall_time_s": time.perf_counter() - t0,
    }
    write_json(out / "reproduction.json", data)
    atomic_write_text(out / "report.md", combined_report_markdown(data, scene_sets))
    return data


def combined_report_markdown(data, scene_sets=SCENE_SETS) -> str:
    """The claims table with one column per scene set, the prediction counts per set, and
    links to each set's own report and figures."""
    found = data["scene_sets"]
    names = [c.name for c in scene_sets if c.name in found]
    titles = {c.name: c.title for c in scene_sets}
    lines = [
        "# Reproduction of the air-cushioned glove study: literature-default and study-calibrated scenes",
        "",
        f"tisim {data['tisim_version']}, resolution `{data['resolution']}`, wall time {data['wall_time_s']:.0f} s. "
        "Each scene set's own report (its tables, strains and figures): "
        + ", ".join(f"[{titles[n]}]({n}/report.md)" for n in names)
        + ". Rows marked *(calibrated)* were fitted in that scene set: they are not predictions.",
        "",
        "| claim | study | " + " | ".join(titles[n] for n in names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    first = found[names[0]]["claims"]
    for i, c in enumerate(first):
        cells = []
        for n in names:
            r = found[n]["claims"][i]
            cells.append(f"**{r['verdict']}**: {r['ours']}")
        lines.append(f"| {c['claim']} | {c['study']} | " + " | ".join(cells) + " |")
    lines += ["", "Predictions (rows not calibrated in that scene set):", ""]
    for n in names:
        k = data["prediction_counts"][n]
        lines.append(
            f"- {titles[n]}: {k['agree']} agree, {k['partly']} partly agree, {k['disagree']} disagree "
            f"of {k['predictions']} predictions"
        )
    lines += ["", "Verdict rules and explanations: each scene set's report.", ""]
    return "\n".join(lines)


def _frictionless(scene: str, overrides: tuple) -> bool:
    """The search's runs may take fewer increments only where the end state does not depend on the path."""
    return load_scene(scene, list(overrides)).contact.friction == 0.0


def _configuration(s: Setup, runs: _Runs):
    """Steps 1-3 for one configuration: (its curves, OptimizeResult, [ReferenceState])."""
    cases = [runs.case(f"{s.name}_dp0={p:g}", s, p) for p in s.pressures]
    runs.say(f"curves {s.name}: {len(cases)} runs")
    family = runs.run(cases, "curves")
    runs.say(f"optimize {s.name}: search over dp0/p_at in [0, {max(s.pressures):g}]")
    opt = minimize_stiffness(
        runs.scene(s),
        PRESSURE_KEY,
        0.0,
        max(s.pressures),
        runs.out / f"optimize_{s.name}",
        tol=runs.res.tol,
        jobs=runs.jobs,
        overrides=runs.res.overrides,
        known=list(zip(s.pressures, family)),
        progress=runs.report,
        force=runs.force,
        increments=runs.res.search_increments if _frictionless(runs.scene(s), runs.res.overrides) else None,
        workers=runs.workers,
    )
    runs.say(f"  {s.name}: " + opt.describe())
    if not opt.found:
        raise ReproductionError(f"{s.name}: {opt.describe()}")
    return family, opt, _reference_states(s, opt, family, runs)


@dataclass
class ReferenceState:
    """A configuration at one pressure, interpolated to exactly the reference force."""

    setup: str
    pressure: float
    role: str  # "zero", "study minimum", "our minimum" (joined when they coincide)
    source: CaseResult  # the run the fields come from
    fields: Fields
    d_ref: float  # m: bone displacement at the reference force
    u: np.ndarray  # (N, 2) m
    J: np.ndarray  # (E,)
    rerun: bool  # True: the fields come from a rerun (beyond d_max to reach the force, or of a search run)


def _require_converged(cases) -> None:
    failed = [c for c in cases if not c.converged]
    if failed:
        raise ReproductionError(
            "not converged: " + "; ".join(f"{c.case.name} ({c.summary['failure']})" for c in failed)
        )


def _reference_states(s: Setup, opt, family, runs: _Runs) -> list[ReferenceState]:
    """The states of configuration `s` at the reference force for dp0 = 0, the study's
    minimum-stiffness pressure and ours. A curve that stops below the force is rerun
    further, and a search run (fewer, larger increments) is rerun, both with the family
    curves' increment size, so that every state is interpolated over the same load step."""
    by_x = {round(e.x, 9): e for e in opt.evaluations}
    roles: dict = {}
    for p, role in ((0.0, "zero"), (s.study_min, "study minimum"), (opt.best.x, "our minimum")):
        roles.setdefault(round(p, 9), []).append(role)
    inc = float(family[0].displacement[-1]) / (len(family[0].displacement) - 1)
    wanted, reruns = [], {}
    for p, rl in roles.items():
        e = by_x[p]
        wanted.append((p, " / ".join(rl), e.case))
        short = e.case.force[-1] < REFERENCE_FORCE
        if not (short or e.round > 0):
            continue
        d_max = float(e.case.displacement[-1])
        reach = d_max * min(REFERENCE_FORCE / max(e.case.force[-1], 1e-9), 3.0) * 1.15 if short else d_max
        n_ext = int(math.ceil(reach / inc - 1e-9))
        over = (f"loading.max_displacement={n_ext * inc!r}", f"loading.increments={n_ext}")
        reruns[p] = runs.case(f"{s.name}_dp0={p:.6g}_to_{n_ext * inc * 1e3:.3g}mm", s, p, over)
    rerun = {}
    if reruns:
        runs.say(f"reference force: {s.name}: {len(reruns)} curves rerun at the curves' increment size")
        rerun = dict(zip(reruns, runs.run(list(reruns.values()), "reference")))
    states = []
    for p, role, c in wanted:
        src = rerun.get(p, c)
        f = load_fields(src.outdir)
        try:
            d_ref, u, J = f.at_force(REFERENCE_FORCE)
        except ValueError as exc:
            raise RuntimeError(f"{s.name} dp0/p_at = {p:g}: {exc}") from None
        states.append(ReferenceState(s.name, p, role, src, f, d_ref, u, J, p in rerun))
    return states


# ----------------------------------------------------------------------------- measures


def strain_maximum(st: ReferenceState, min_bone_distance: float = 0.0) -> dict:
    """Largest |J - 1| in the soft tissue among elements whose centre lies at least
    `min_bone_distance` from the bone: value, layer, depth below the surface, and the
    relative position between the skin / subcutaneous junction (0) and the bone (1).
    With BONE_ZONE it finds the study's second, interior maximum."""
    f = st.fields
    centre = f.node_X[f.elem_nodes].mean(axis=1)
    if len(f.bone_nodes):
        bone = f.node_X[f.bone_nodes]
        to_bone = np.sqrt(((centre[:, None, :] - bone[None, :, :]) ** 2).sum(-1)).min(axis=1)
    else:
        to_bone = np.full(len(centre), np.inf)
    pick = np.isin(f.elem_layer, SOFT_TISSUE) & (to_bone >= min_bone_distance)
    ev = st.J - 1.0
    idx = np.flatnonzero(pick)[np.argmax(np.abs(ev[pick]))]
    skin = float(np.max(f.elem_depth[np.isin(f.elem_layer, (OUTER_SKIN, INNER_SKIN))]))  # skin layers' depth
    depth = float(f.elem_depth[idx])
    rel = (depth - skin) / (depth - skin + to_bone[idx]) if depth > skin else 0.0
    here = (f.node_X + st.u)[f.elem_nodes[idx]].mean(axis=0)
    return {
        "value": float(ev[idx]),
        "abs": float(abs(ev[idx])),
        "layer": LAYER_NAMES[f.elem_layer[idx]],
        "depth_mm": depth * 1e3,
        "distance_to_bone_mm": float(to_bone[idx]) * 1e3,
        "position_skin0_bone1": float(rel),
        "x_mm": float(here[0] * 1e3),
        "y_mm": float(here[1] * 1e3),
    }


def displacement_maximum(st: ReferenceState) -> dict:
    """Where the tissue moves most vertically relative to the bone (the displacement in
    the bone's frame, as if the plate rose into a held finger), and the largest vertical
    displacement from touch in the plate's frame."""
    f = st.fields
    nf = f.n_finger_nodes
    uy = st.u[:nf, 1] - f.u_touch[:nf, 1]
    rel = np.abs(uy - uy[f.bone_nodes].mean())
    k = int(np.argmax(rel))
    outer = set(np.unique(f.elem_nodes[f.elem_layer == OUTER_SKIN]).tolist())
    return {
        "relative_max_mm": float(rel[k] * 1e3),
        "relative_max_on_skin_surface": k in outer,
        "relative_max_x_mm": float((f.node_X[k, 0] + st.u[k, 0]) * 1e3),
        "relative_max_y_mm": float((f.node_X[k, 1] + st.u[k, 1]) * 1e3),
        "vertical_max_mm": float(np.max(np.abs(uy)) * 1e3),
    }


def skin_plate_clearance(fields: Fields, u: np.ndarray) -> float:
    """m: lowest point of the skin above the plate (y = 0). Close to two wall thicknesses
    means the bubble under the finger has collapsed onto its base film."""
    outer = np.unique(fields.elem_nodes[fields.elem_layer == OUTER_SKIN])
    return float(np.min(fields.node_X[outer, 1] + u[outer, 1]))


# ----------------------------------------------------------------------------- collect + report


def _collect(res, family, optimum, states, wall, setups=SETUPS, scene_set=SCENE_SETS[0]) -> dict:
    data = {
        "tisim_version": __version__,
        "scene_set": scene_set.name,
        "scene_set_title": scene_set.title,
        "calibrated_claims": sorted(scene_set.calibrated),
        "resolution": res.name,
        "overrides": list(res.overrides),
        "reference_force_N_per_m": REFERENCE_FORCE,
        "setups": {},
        "reference_states": [],
    }
    for s in setups:
        curves = []
        for p, c in zip(s.pressures, family[s.name]):
            f = load_fields(c.outdir)
            curves.append(
                {
                    "initial_pressure_ratio": p,
                    "converged": c.converged,
                    "force_at_3mm_N_per_m": float(c.force[-1]),
                    "secant_stiffness_N_per_m2": secant_stiffness(c.displacement, c.force),
                    "displacement_at_reference_force_mm": displacement_at_force(
                        c.displacement, c.force, REFERENCE_FORCE
                    )
                    * 1e3,
                    "initial_area_m2": [x["initial_area_m2"] for x in c.summary["cells"]],
                    "inflated_area_m2": [x["inflated_area_m2"] for x in c.summary["cells"]],
                    "skin_plate_clearance_at_3mm_mm": skin_plate_clearance(f, f.frames_u[-1]) * 1e3,
                    "max_penetration_over_element_size": c.summary["max_penetration_over_element_size"],
                    "elements": c.summary["mesh"]["elements"],
                    "total_steps": c.summary["total_steps"],
                    "wall_time_s": c.summary["wall_time_s"],
                    "case": c.case.name,
                }
            )
        data["setups"][s.name] = {
            "scene": s.scene_file,
            "study_pressures": list(s.pressures),
            "study_minimum": s.study_min,
            "curves": curves,
            "optimize": optimum[s.name].to_dict(),
        }
    for st in states:
        data["reference_states"].append(
            {
                "setup": st.setup,
                "initial_pressure_ratio": st.pressure,
                "role": st.role,
                "displacement_at_reference_force_mm": st.d_ref * 1e3,
                "rerun": st.rerun,
                "case_dir": str(st.source.outdir),
                "volumetric_strain_max": strain_maximum(st),
                "volumetric_strain_interior_max": strain_maximum(st, BONE_ZONE),
                "displacement": displacement_maximum(st),
            }
        )
    data["claims"] = claims(data, scene_set.calibrated)
    data["wall_time_s"] = wall
    return data


def report_markdown(data) -> str:
    """report.md from the reproduction record (`reproduction.json`'s data): the study's claims with our values
    and verdicts, stiffness against pressure, the optimum searches, the peak volumetric strains, the figures."""
    S, D = data["setups"]["single"], data["setups"]["double"]
    lines = [
        f"# Reproduction of the air-cushioned glove study: {data.get('scene_set_title', 'literature default')}",
        "",
        f"tisim {data['tisim_version']}, resolution `{data['resolution']}` "
        f"(overrides: {', '.join(data['overrides'])}), "
        f"wall time {data['wall_time_s']:.0f} s for {data['runs']} runs ({data['runs_reused']} reused from an earlier "
        f"invocation; {data['run_time_sum_s']:.0f} s summed over the runs). "
        f"Reference force {data['reference_force_N_per_m']:g} N/m. "
        "Stiffness = secant F(3 mm) / 3 mm. Fields at the reference force are interpolated linearly in the load "
        "between the two converged increments that bracket it.",
        "",
        "## Claims",
        "",
        "| claim | study | ours | verdict | why it differs |",
        "|---|---|---|---|---|",
    ]
    for c in data["claims"]:
        lines.append(f"| {c['claim']} | {c['study']} | {c['ours']} | **{c['verdict']}** | {c['explanation']} |")
    lines += [
        "",
        STUDY.verdict_rules,
        "",
        "## Stiffness against initial pressure",
        "",
        "| dp0 / p_at | single F(3 mm) [N/m] | single stiffness [N/m^2] "
        "| double F(3 mm) [N/m] | double stiffness [N/m^2] |",
        "|---|---|---|---|---|",
    ]
    ps = sorted(set(S["study_pressures"]) | set(D["study_pressures"]))
    for p in ps:
        cells = []
        for s in (S, D):
            c = next((c for c in s["curves"] if abs(c["initial_pressure_ratio"] - p) < 1e-9), None)
            cells += [f"{c['force_at_3mm_N_per_m']:.1f}", f"{c['secant_stiffness_N_per_m2']:.4g}"] if c else ["", ""]
        lines.append(f"| {p:g} | " + " | ".join(cells) + " |")
    lines += ["", "Minimum-stiffness pressure (`tisim optimize`, bracketing search over real runs):", ""]
    for name, s in (("single", S), ("double", D)):
        o = s["optimize"]
        lines.append(
            f"- {name}: dp0/p_at = {o['best_value']:.4g}, bracket [{o['bracket'][0]:.4g}, {o['bracket'][1]:.4g}], "
            f"tolerance {o['tolerance']:g}, stiffness {o['best_stiffness_N_per_m2']:.5g} N/m^2, {o['runs']} runs"
            + ("" if o["converged"] else " (NOT converged)")
            + ("" if o["unimodal"] else " (sampled curve not unimodal)")
        )
    lines += [
        "",
        "## Maximum volumetric strain |J - 1| of the soft tissue at the reference force",
        "",
        f"`global`: over all soft tissue; `interior`: over elements more than {BONE_ZONE * 1e3:g} mm from the bone "
        "(the study's second peak). Position: 0 at the skin / subcutaneous junction, 1 at the bone.",
        "",
        "| configuration | dp0 / p_at | role | d at 104 N/m [mm] | peak | J - 1 | layer | depth [mm] "
        "| position | to bone [mm] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for st in data["reference_states"]:
        for peak, key in (("global", "volumetric_strain_max"), ("interior", "volumetric_strain_interior_max")):
            e = st[key]
            lines.append(
                f"| {st['setup']} | {st['initial_pressure_ratio']:.3g} | {st['role']} | "
                f"{st['displacement_at_reference_force_mm']:.3f}{' (rerun)' if st['rerun'] else ''} | "
                f"{peak} | {e['value']:+.4f} | {e['layer']} | {e['depth_mm']:.2f} | {e['position_skin0_bone1']:.2f} | "
                f"{e['distance_to_bone_mm']:.2f} |"
            )
    lines += ["", "## Figures", ""] + [f"![{p}]({p})" for p in data.get("figures", [])] + [""]
    return "\n".join(lines)
