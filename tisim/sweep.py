"""Parameter sweeps: a grid over scene keys, each case a full run in its own process.

    tisim sweep SCENE.yaml --param gas.initial_pressure_ratio=0,0.3,0.7 --param bubbles.0.base=free,seams

Every case writes its own folder (history.csv, fields.npz, summary.json, plot; a
vibration scene: spectrum.csv, dynamics.csv, summary.json, transmissibility.png);
the sweep adds `sweep.csv` (one row per case: its parameters and summary values)
and overlay plots (force-displacement and stiffness, or the spectra). Cases run in
a pool of spawned worker processes; a worker initialises Taichi once and reuses its
compiled kernels for the cases it gets.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import json
import multiprocessing
import os
import re
import threading
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np

from .result import CurveAccess, atomic_write_text, plot_force_displacement, save_figure, write_json
from .outlock import locks_output
from . import __version__
from .scene import Scene, SceneError, load_scene, parse_yaml, scene_to_dict

SceneSource = Union[str, Path, dict]

# summary.json values copied into sweep.csv (per cell values follow, suffixed _<cell>)
SUMMARY_COLUMNS = (
    "converged",
    "force_at_max_displacement_N_per_m",
    "secant_stiffness_N_per_m2",
    "tangent_stiffness_at_max_N_per_m2",
    "max_volumetric_strain_soft_tissue",
    "max_penetration_over_element_size",
    "increments_converged",
    "total_steps",
    "wall_time_s",
)
CELL_COLUMNS = ("inflated_area_m2", "inflated_pressure_Pa", "final_pressure_Pa")
# vibration cases: band values (summary.json "band_values"; glove columns need compare_bare)
VIBRATION_COLUMNS = (
    "TR_M",
    "TR_H",
    "TR_M_glove",
    "TR_H_glove",
    "peak_frequency_Hz",
    "peak_transmissibility",
)


@dataclass(frozen=True)
class Case:
    """One run: a scene source plus `key=value` overrides; `params` are the swept ones."""

    name: str  # folder name under the sweep's output folder
    scene: SceneSource
    params: tuple  # ((dotted key, value text), ...)
    overrides: tuple = ()  # further `key=value` strings applied before the params
    figures: bool = True  # draw the run's figure; a search's or calibration's trial runs write data only

    @property
    def assignments(self) -> list[str]:
        """All `key=value` strings for `load_scene`: the overrides first, then the swept params."""
        return list(self.overrides) + [f"{k}={v}" for k, v in self.params]


@dataclass
class CaseResult(CurveAccess):
    """One finished case: its folder and the summary.json and history it wrote (or an earlier run left)."""

    case: Case
    outdir: Path
    summary: dict
    history: dict  # column -> (K,) array
    reused: bool = False  # read back from a complete earlier run instead of run now

    @property
    def converged(self) -> bool:
        """True if the case's run completed (summary.json "converged")."""
        return bool(self.summary["converged"])

    @property
    def vibration(self) -> bool:
        """True for a vibration case (band values and spectra instead of a force-displacement curve)."""
        return self.summary.get("mode") == "vibration"


@dataclass
class SweepResult:
    """A sweep's output folder, its parameter grid and the `CaseResult` of every case, in case order."""

    outdir: Path
    params: list  # [(key, [value text, ...]), ...]
    cases: list = field(default_factory=list)  # CaseResult, in case order

    @property
    def converged(self) -> bool:
        """True if every case converged."""
        return all(c.converged for c in self.cases)


Progress = Optional[Callable[[int, int, CaseResult], None]]


def case_reporter(say: Callable[[str], None], tick: Callable[[], None] | None = None):
    """A `progress` callback printing one line per finished case through `say` (and calling
    `tick`, e.g. a progress bar's step)."""

    def report(k: int, n: int, r: CaseResult) -> None:
        if tick is not None:
            tick()
        s = r.summary
        if r.vibration:
            bands = ", ".join(f"{c} = {s['band_values'][c]:.4g}" for c in VIBRATION_COLUMNS if c in s["band_values"])
            say(
                f"  [{k}/{n}] {r.case.name}: {bands or 'no band values'}, {s['total_steps']} steps, "
                f"{s['wall_time_s']:.0f} s" + ("" if r.converged else f", FAILED: {s['failure']}")
            )
            return
        say(
            f"  [{k}/{n}] {r.case.name}: F = {s['force_at_max_displacement_N_per_m']:.4g} N/m at "
            f"{s['max_displacement_m'] * 1e3:.3g} mm, stiffness {s['secant_stiffness_N_per_m2']:.4g} N/m^2, "
            f"{s['total_steps']} steps, {s['wall_time_s']:.0f} s"
            + ("" if r.converged else f", NOT CONVERGED: {s['failure']}")
        )

    return report


def parse_param(text: str, source: str = "--param") -> tuple[str, list[str]]:
    """`dotted.key=v1,v2,...` -> (key, [value text, ...]); values are YAML scalars."""
    if "=" not in text:
        raise SceneError(f"{source}: {text}: expected dotted.key=v1,v2,...")
    key, raw = text.split("=", 1)
    key = key.strip()
    values = [v.strip() for v in raw.split(",")]
    if not key or not values or any(v == "" for v in values):
        raise SceneError(f"{source}: {text}: expected dotted.key=v1,v2,... with non-empty values")
    for v in values:
        parse_yaml(v, source)
    return key, values


def case_name(index: int, params) -> str:
    """Folder name of case `index`: zero-padded index, then `leaf=value` for each param, made file-name safe."""
    label = "_".join(f"{k.split('.')[-1]}={v}" for k, v in params)
    return f"{index:03d}_" + re.sub(r"[^A-Za-z0-9_.=+-]", "-", label)


def grid_cases(scene: SceneSource, params: list, overrides=()) -> list[Case]:
    """The full grid (first parameter varies slowest)."""
    keys = [k for k, _ in params]
    combos = itertools.product(*[vals for _, vals in params])
    cases = []
    for i, values in enumerate(combos):
        p = tuple(zip(keys, values))
        cases.append(Case(case_name(i, p), scene, p, tuple(overrides)))
    return cases


def threads_per_case(jobs: int) -> int:
    """Taichi CPU threads for each of `jobs` concurrent cases, sharing the machine's cores (at least 1)."""
    return max(1, (os.cpu_count() or 1) // jobs)


def run_cases(
    cases: list[Case],
    outdir,
    jobs: int | None = None,
    progress: Progress = None,
    resume: bool = True,
    scheduler: str | None = None,
    force: bool = False,
    workers: "Workers | None" = None,
) -> list[CaseResult]:
    """Validate every case (SceneError before anything runs), then run them in `jobs`
    worker processes (default: the number of cores), or with `scheduler` (a Dask
    distributed scheduler address, e.g. tcp://host:8786) on that cluster's workers. Each
    case gets solver.threads = cores // jobs (1 on a cluster) unless it sets
    solver.threads itself. A cluster's workers need not see this disk: each case goes to
    them as data (`case_payload`) and its folder comes back as data. With `resume`, a case
    whose folder already holds a complete run of the same scene is read back instead of
    rerun (interrupted sweeps continue where they stopped); a folder holding a complete run
    of anything else raises SceneError unless `force`. `workers`: a `Workers` pool to run
    on instead of a pool of this call's own (its size then sets the threads per case, as
    other calls may share it)."""
    outdir = Path(outdir)
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(cases))) if cases else 1
    threads = 1 if scheduler else threads_per_case(workers.jobs if workers is not None else jobs)
    plans = []
    for case in cases:
        assigns = case.assignments
        if not any(a.split("=", 1)[0].strip() == "solver.threads" for a in assigns):
            assigns = assigns + [f"solver.threads={threads}"]
        plans.append((case, assigns, load_scene(case.scene, assigns)))  # SceneError names the case's key
    outdir.mkdir(parents=True, exist_ok=True)
    results: list[CaseResult | None] = [None] * len(cases)
    todo = []
    for i, (case, _, scene) in enumerate(plans):
        prior = load_complete(outdir / case.name, scene) if resume else None
        if prior is not None:
            results[i] = CaseResult(case, outdir / case.name, *prior, reused=True)
            if progress:
                progress(i + 1 - len(todo), len(cases), results[i])
        else:
            if not force and holds_other_run(outdir / case.name, scene):
                raise SceneError(
                    f"{outdir / case.name}: holds a complete run of another scene or tisim version; "
                    "use --force to replace it, or another output folder"
                )
            todo.append(i)
    if not todo:
        return results

    def finished(done, i, summary, history):
        results[i] = CaseResult(cases[i], outdir / cases[i].name, summary, history)
        if progress:
            progress(done, len(cases), results[i])

    first = len(cases) - len(todo) + 1
    if scheduler:
        # the cluster's workers need not share this disk: each case goes as data (the validated
        # scene and the files it reads) and comes back as data, written here
        payloads = {i: case_payload(plans[i][2], cases[i].figures) for i in todo}

        def written(done, i, summary, history, files):
            finished(done, i, *write_case(outdir / cases[i].name, summary, history, files))

        _run_on_cluster(scheduler, payloads, first, written)
        return results
    args = {
        i: (_picklable(plans[i][0].scene), plans[i][1], str((outdir / plans[i][0].name).resolve()), cases[i].figures)
        for i in todo
    }
    if workers is not None:
        _collect(workers, args, first, finished)
    else:
        with Workers(min(jobs, len(todo))) as own:
            _collect(own, args, first, finished)
    return results


class Workers:
    """`jobs` spawned worker processes kept for several `run_cases` calls: each starts
    Taichi and loads its kernels once (~3 s) instead of once per call. A context manager;
    the processes start with the first case. Safe to share between threads (e.g. two
    searches submitting at once); each case then gets cores // jobs Taichi threads."""

    def __init__(self, jobs: int | None = None):
        self.jobs = max(1, jobs or os.cpu_count() or 1)
        self._pool: ProcessPoolExecutor | None = None
        self._lock = threading.Lock()
        self._closed = False

    def submit(self, *args):
        """Queue one case (`_run_case` arguments); returns its future. After `terminate` or the
        end of the `with` block it raises RuntimeError (a thread still submitting must stop)."""
        with self._lock:
            if self._closed:
                raise RuntimeError("tisim.sweep.Workers: the pool was stopped")
            if self._pool is None:
                ctx = multiprocessing.get_context("spawn")
                self._pool = ProcessPoolExecutor(max_workers=self.jobs, mp_context=ctx)
            return self._pool.submit(_run_case, *args)

    def terminate(self) -> None:
        """Stop now: running cases leave folders without summary.json, which a rerun repeats."""
        with self._lock:
            self._closed = True
        if self._pool is not None:
            for proc in list(getattr(self._pool, "_processes", {}).values()):
                proc.terminate()
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> "Workers":
        return self

    def __exit__(self, kind, *exc) -> None:
        with self._lock:
            self._closed = True
        if kind is not None and issubclass(kind, KeyboardInterrupt):
            self.terminate()
        elif self._pool is not None:
            self._pool.shutdown(cancel_futures=kind is not None)  # an error: drop the queued cases
            self._pool = None


def _collect(workers: Workers, args: dict, first: int, finished) -> None:
    futures = {workers.submit(*a): i for i, a in args.items()}
    for done, fut in enumerate(as_completed(futures), first):
        finished(done, futures[fut], *fut.result())


SCHEDULER_TIMEOUT_S = 10.0  # how long to try to reach a Dask scheduler (it retries a refused connection)


def _run_on_cluster(address: str, args: dict, first: int, finished) -> None:
    """The cases on a Dask distributed cluster (`pip install tisim[dask]`)."""
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise SceneError(
            f"--scheduler {address}: Dask distributed is not installed (pip install 'tisim[dask]')"
        ) from None
    try:
        client = Client(address, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise SceneError(f"--scheduler {address}: cannot connect to a Dask scheduler there ({exc})") from None
    with client:
        futures = {client.submit(_run_case_remote, a, pure=False, key=f"tisim-case-{i}"): i for i, a in args.items()}
        for done, fut in enumerate(dask_completed(futures), first):
            finished(done, futures[fut], *fut.result())


def _read_summary(case_dir: Path) -> dict | None:
    """The case's summary.json, or None if there is none (yet) or it is unreadable."""
    try:
        summary = json.loads((case_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict):
        return None
    # strict JSON holds an undefined number as null; a summary's top-level null is always one of
    # its quantities (the others are strings, flags and blocks): back to NaN, as a fresh run has it
    return {k: float("nan") if v is None else v for k, v in summary.items()}


def count_complete(outdir: Path) -> int:
    """Case folders in `outdir` holding a complete (not interrupted) run."""
    summaries = (_read_summary(d) for d in Path(outdir).iterdir() if d.is_dir()) if Path(outdir).is_dir() else ()
    return sum(1 for s in summaries if s is not None and s.get("complete", True) is not False)


def holds_other_run(case_dir: Path, scene) -> bool:
    """`case_dir` holds a complete run (summary.json, not interrupted) of another scene or
    tisim version: replacing it would destroy someone's results."""
    summary = _read_summary(case_dir)
    if summary is None or summary.get("complete", True) is False:
        return False  # nothing, a run killed before its summary, or an interrupted one: safe to redo
    same = summary.get("tisim_version") == __version__ and _same_scene(summary.get("scene_parameters"), scene)
    return not same


def _same_scene(recorded, scene) -> bool:
    return json.dumps(recorded, sort_keys=True) == json.dumps(
        json.loads(json.dumps(scene_to_dict(scene))), sort_keys=True
    )


def load_complete(case_dir: Path, scene) -> tuple[dict, dict] | None:
    """(summary, history) of a finished run of exactly this scene by this tisim version in
    `case_dir`, else None. summary.json is written last, so its presence marks a complete
    folder; the scene parameters must match exactly."""
    summary = _read_summary(case_dir)
    if summary is None:
        return None
    try:
        vib = summary.get("mode") == "vibration"
        table, marker = ("spectrum.csv", "spectrum.csv") if vib else ("history.csv", "fields.npz")
        if summary.get("tisim_version") != __version__ or not (case_dir / marker).is_file():
            return None
        if summary.get("complete", True) is False:  # interrupted: rerun
            return None
        if not _same_scene(summary["scene_parameters"], scene):
            return None
        return summary, _read_columns(case_dir / table)
    except (OSError, ValueError, KeyError, IndexError):
        return None


def _read_columns(path: Path) -> dict:
    """CSV -> {column: array}; non-numeric columns stay strings."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    out = {}
    for j, c in enumerate(rows[0]):
        col = [r[j] for r in rows[1:]]
        try:
            out[c] = np.array([float(v) for v in col])
        except ValueError:
            out[c] = np.array(col)
    return out


def _picklable(scene: SceneSource):
    return str(scene) if isinstance(scene, Path) else scene


def case_payload(scene: Scene, figures: bool = True) -> dict:
    """A validated case as data for a worker that may not see this disk: the scene and the bytes
    of every file it reads (an own mesh, a measured excitation), keyed by the path the scene names."""
    files = {}
    if scene.fingertip is not None and scene.fingertip.mesh_file is not None:
        files[scene.fingertip.mesh_file] = Path(scene.fingertip.mesh_file).read_bytes()
    ex = scene.vibration.excitation  # read only by a run that shakes the plate with it
    if ex.type == "time_series" and ex.file:
        path = Path(ex.file) if Path(ex.file).is_absolute() else Path(scene.source).parent / ex.file
        files["excitation"] = path.read_bytes()
    return {"scene": scene, "files": files, "figures": figures}


def _run_case_remote(payload: dict):
    """Cluster worker: run one case from its payload in a private temporary folder and return
    (summary, history, the folder's files as {relative path: bytes}); nothing of the client's
    disk is read or written here."""
    import tempfile

    from .runs import run

    scene = payload["scene"]
    with tempfile.TemporaryDirectory(prefix="tisim-case-") as tmp:
        tmp = Path(tmp)
        ft, vib = scene.fingertip, scene.vibration
        if ft is not None and ft.mesh_file is not None:
            local = tmp / "input" / Path(ft.mesh_file).name
            local.parent.mkdir()
            local.write_bytes(payload["files"][ft.mesh_file])
            ft = dataclasses.replace(ft, mesh_file=str(local))
        if "excitation" in payload["files"]:
            local = tmp / "input" / "excitation.csv"
            local.parent.mkdir(exist_ok=True)
            local.write_bytes(payload["files"]["excitation"])
            vib = dataclasses.replace(vib, excitation=dataclasses.replace(vib.excitation, file=str(local)))
        out = tmp / "case"
        outcome = run(dataclasses.replace(scene, fingertip=ft, vibration=vib), out)
        outcome.write(out, figures=payload.get("figures", True))
        # the record names the client's files, not the worker's copies (a rerun compares them)
        summary = {**outcome.summary, "scene_parameters": scene_to_dict(scene)}
        write_json(out / "summary.json", summary)
        files = {str(f.relative_to(out)): f.read_bytes() for f in sorted(out.rglob("*")) if f.is_file()}
    return summary, outcome.history, files


def write_case(folder: Path, summary: dict, history: dict, files: dict) -> tuple[dict, dict]:
    """Write a case a cluster worker ran into `folder` (summary.json last: its presence marks a
    complete case) and return (summary, history)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").unlink(missing_ok=True)
    for rel, data in files.items():
        if rel != "summary.json":
            target = folder / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            tmp = target.with_name(f".{target.name}.tmp{os.getpid()}")
            tmp.write_bytes(data)
            os.replace(tmp, target)
    if "summary.json" in files:
        target = folder / "summary.json"
        tmp = target.with_name(f".summary.json.tmp{os.getpid()}")
        tmp.write_bytes(files["summary.json"])
        os.replace(tmp, target)
    return summary, history


def _run_case(scene: SceneSource, assignments: list[str], outdir: str, figures: bool = True):
    """Worker: run one case of any kind, write its folder (its figure with `figures`), return
    (summary, history); for a vibration scene the history is the spectrum (spectrum.csv columns)."""
    from .runs import run

    outcome = run(load_scene(scene, assignments), outdir)
    outcome.write(outdir, figures=figures)
    return outcome.summary, outcome.history


@locks_output()
def sweep(
    scene: SceneSource,
    params: list,
    outdir,
    jobs: int | None = None,
    overrides=(),
    progress=None,
    scheduler=None,
    force: bool = False,
    workers: "Workers | None" = None,
):
    """Run the grid over `params` ([(key, [values])]) and write sweep.csv and overlay plots;
    `scheduler`: a Dask distributed scheduler address to run the cases on, `workers`: a
    `Workers` pool to run them on (see run_cases)."""
    cases = grid_cases(scene, params, overrides)
    results = run_cases(cases, outdir, jobs, progress, scheduler=scheduler, force=force, workers=workers)
    out = SweepResult(Path(outdir), params, results)
    write_table(out.outdir / "sweep.csv", results)
    plot_overlays(out)
    return out


def table_rows(results: list[CaseResult]) -> tuple[list[str], list[list]]:
    """(header, rows) of sweep.csv: one row per case with its swept values and summary columns
    (per-cell columns suffixed _<cell>; band values for vibration sweeps) and the failure text."""
    keys = []
    for r in results:
        for k, _ in r.case.params:
            if k not in keys:
                keys.append(k)
    if results and results[0].vibration:
        cols = VIBRATION_COLUMNS + ("total_steps", "wall_time_s")
        head = ["case"] + keys + list(cols) + ["failure"]
        rows = []
        for r in results:
            p, s = dict(r.case.params), r.summary
            vals = [s["band_values"].get(c, "") if c in VIBRATION_COLUMNS else s[c] for c in cols]
            rows.append([r.case.name] + [p.get(k, "") for k in keys] + vals + [s.get("failure", "")])
        return head, rows
    n_cells = max((len(r.summary["cells"]) for r in results), default=0)
    head = ["case"] + keys + list(SUMMARY_COLUMNS)
    head += [f"{c}_{i}" for i in range(n_cells) for c in CELL_COLUMNS] + ["failure"]
    rows = []
    for r in results:
        p = dict(r.case.params)
        s = r.summary
        row = [r.case.name] + [p.get(k, "") for k in keys] + [s[c] for c in SUMMARY_COLUMNS]
        for i in range(n_cells):
            cell = s["cells"][i] if i < len(s["cells"]) else {}
            row += [cell.get(c, "") for c in CELL_COLUMNS]
        row.append(s["failure"])
        rows.append(row)
    return head, rows


def write_table(path: Path, results: list[CaseResult]) -> None:
    """Write `table_rows(results)` as CSV to `path` (sweep.csv), atomically."""
    head, rows = table_rows(results)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for row in rows:
        w.writerow([_cell(v) for v in row])
    atomic_write_text(Path(path), buf.getvalue())


def _cell(v):
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:.10g}"
    return v


def plot_overlays(sweep_result: SweepResult) -> None:
    """force_displacement.png (every case) and, when the first swept key is numeric,
    stiffness.png: secant stiffness against it, one line per combination of the others.
    Vibration sweeps: transmissibility.png, one spectrum per case."""
    if sweep_result.cases and sweep_result.cases[0].vibration:
        _plot_spectra_overlay(sweep_result)
        return
    res = [r for r in sweep_result.cases if len(r.displacement)]
    if not res:
        return
    labels = [", ".join(f"{k.split('.')[-1]} = {v}" for k, v in r.case.params) for r in res]
    plot_force_displacement(
        res, sweep_result.outdir / "force_displacement.png", title=f"sweep of {res[0].summary['scene']}", labels=labels
    )
    key, values = sweep_result.params[0]
    try:
        xs = {v: float(parse_yaml(v)) for v in values}
    except (TypeError, ValueError):
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines: dict = {}
    for r in res:
        p = dict(r.case.params)
        rest = ", ".join(f"{k.split('.')[-1]} = {v}" for k, v in r.case.params[1:])
        lines.setdefault(rest, []).append((xs[p[key]], r.summary["secant_stiffness_N_per_m2"]))
    fig, ax = plt.subplots(figsize=(5.5, 4.0), dpi=120)
    for rest, pts in lines.items():
        pts.sort()
        ax.plot([x for x, _ in pts], [y for _, y in pts], "o-", label=rest or None)
    ax.set_xlabel(key)
    ax.set_ylabel("secant stiffness F(d_max)/d_max [N/m$^2$]")
    ax.grid(alpha=0.3)
    if any(lines.keys()):
        ax.legend()
    fig.tight_layout()
    save_figure(fig, sweep_result.outdir / "stiffness.png")


def _plot_spectra_overlay(sweep_result: SweepResult) -> None:
    from .vibration import plot_spectra

    curves = []
    for r in sweep_result.cases:
        h = r.history
        if not r.converged or "frequency_Hz" not in h:
            continue
        label = ", ".join(f"{k.split('.')[-1]} = {v}" for k, v in r.case.params)
        if "transmissibility" in h:
            val = h["transmissibility"] * np.exp(1j * np.radians(h["phase_deg"]))
        else:
            val = h["apparent_mass_kg_per_m"] * np.exp(1j * np.radians(h["force_phase_deg"]))
        curves.append((label, h["frequency_Hz"], val))
    if curves:
        rigid = "transmissibility" in sweep_result.cases[0].history
        title = f"sweep of {sweep_result.cases[0].summary['scene']}"
        plot_spectra(curves, sweep_result.outdir / "transmissibility.png", rigid, title)
