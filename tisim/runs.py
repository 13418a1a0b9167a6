"""One interface for every run kind: `run(scene, outdir, ...)` -> `RunOutcome`.

A run kind (the scene's `loading.type`) is an entry of RUN_KINDS: how many progress ticks it
takes and how it runs. Every kind returns the same `RunOutcome` (its summary.json record, its
history columns, whether it converged or was interrupted, why not, one console line, and
`write(outdir)`), so that the command line, sweeps, searches and the reproduction run any
scene without asking what kind it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .scene import Scene
from .spectrum import frequency_plan


@dataclass
class RunOutcome:
    """What a run of any kind gives back."""

    kind: str  # loading.type
    summary: dict  # the summary.json record
    history: dict  # columns: the force-displacement history, or the spectrum (spectrum.csv columns)
    converged: bool
    interrupted: bool  # stopped by SIGINT/SIGTERM: the output is partial
    failure: str  # why it did not converge or finish ("" if it did)
    console: str  # one line for the console: the run's headline numbers
    _writer: Callable = field(repr=False)
    result: object = field(default=None, repr=False)  # the kind's own result (quasistatic.Result, ...)

    def write(self, outdir, plots=None, figures: bool = True) -> Path:
        """Write the run's folder (summary.json last); `plots`: a `plot_process.PlotProcess` to draw
        a figure in, where the kind has one; `figures=False`: the data files only (a search's or a
        calibration's trial runs: the figure costs more than the run of a small scene)."""
        return self._writer(Path(outdir), plots, figures)


@dataclass(frozen=True)
class RunKind:
    ticks: Callable[[Scene], int | None]  # progress ticks the run will take (None: not known)
    unit: str  # what a tick is
    execute: Callable  # (scene, outdir, say, tick) -> RunOutcome
    label: str = ""  # shown after the output folder in the run's first console line
    plot_process: bool = False  # its figure is drawn in a helper process (`plot_process`) while it runs


def _num(v, unit: str = "", fmt: str = ".4g") -> str:
    """A number and its unit for the console; "undefined" (no unit) where it has none (e.g. a
    stiffness at d = 0)."""
    if v is None or not math.isfinite(v):
        return "undefined"
    return format(v + 0.0, fmt) + (f" {unit}" if unit else "")  # + 0.0: no "-0"


def _quasistatic(scene: Scene, outdir, say, tick) -> RunOutcome:
    from .quasistatic import simulate

    def progress(k, n, row):
        tick()
        say(
            f"  increment {k:3d}/{n}: d = {row['displacement_m'] * 1e3:6.3f} mm  "
            f"F = {row['force_N_per_m']:9.3f} N/m  steps = {int(row['steps'])}"
        )

    result = simulate(scene, progress=progress)
    s = result.summary
    console = (
        f"{scene.name}: F(d = {s['max_displacement_m'] * 1e3:.3g} mm) = "
        f"{_num(s['force_at_max_displacement_N_per_m'], 'N/m')}, "
        f"secant stiffness {_num(s['secant_stiffness_N_per_m2'], 'N/m^2')}, {s['total_steps']} steps, "
        f"{s['wall_time_s']:.1f} s, converged: {str(s['converged']).lower()}"
    )
    return RunOutcome(
        "quasi_static",
        s,
        result.history,
        result.converged,
        not s["complete"],
        result.failure or "",
        console,
        lambda out, plots, figures: result.write(out, plots, figures),
        result,
    )


def _vibration_ticks(scene: Scene) -> int | None:
    if scene.vibration.excitation.type in ("time_series", "multisine"):
        return None
    n = len(frequency_plan(scene.vibration).frequencies)
    if n is not None and scene.vibration.compare_bare and scene.bubbles:
        n *= 2
    return n


def _vibration(scene: Scene, outdir, say, tick) -> RunOutcome:
    from .solver import NumericalFailure
    from .vibration import band_values, simulate_vibration, spectrum_rows, summary, write, write_failed_summary

    try:
        res = simulate_vibration(scene, outdir, say, tick)
    except NumericalFailure as exc:  # in the preload: nothing to report but the reason
        failure = str(exc)
        record = {}

        def write_failed(out, plots, figures):
            record.update(write_failed_summary(scene, out, failure))
            return out

        return RunOutcome("vibration", record, {}, False, False, failure, "", write_failed)
    rows = spectrum_rows(res)
    bands = ", ".join(f"{k} = {_num(v)}" for k, v in band_values(res).items())
    if res.method == "explicit":
        cost = f"{res.total_steps} steps, dt {res.time_step.dt:.3g} s"
    else:
        cost = f"{res.method}, {len(res.modes)} modes from {res.modes[0].frequency:.4g} Hz" if res.modes else res.method
    console = f"{scene.name}: {len(res.frequencies)} frequencies, {cost}, {res.wall_time:.1f} s" + (
        f"; {bands}" if bands else ""
    )
    return RunOutcome(
        "vibration",
        summary(res),
        {k: np.array([r[k] for r in rows]) for k in (rows[0] if rows else {})},
        res.converged,
        res.interrupted,
        res.failure or (res.bare.failure if res.bare is not None else ""),
        console,
        lambda out, plots, figures: write(res, out, figures),
        res,
    )


RUN_KINDS = {
    "quasi_static": RunKind(lambda scene: scene.loading.increments + 1, "increment", _quasistatic, plot_process=True),
    "vibration": RunKind(_vibration_ticks, "frequency", _vibration, label=" (vibration)"),
}


def run(scene: Scene, outdir=None, say=lambda msg: None, tick=lambda: None) -> RunOutcome:
    """Run `scene` by its kind; `say(line)` gets progress lines, `tick()` is called per progress
    unit (`RUN_KINDS[kind].unit`). A run that fails numerically returns an outcome that says so
    (converged False, failure) rather than raising; bad input raises `SceneError` before it runs."""
    return RUN_KINDS[scene.loading.type].execute(scene, outdir, say, tick)
