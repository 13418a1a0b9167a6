"""Result of a run (numpy arrays) and its files: history.csv, summary.json, fields.npz
(mesh and per-increment fields, read back with `load_fields`), force-displacement PNG.

Files are written under a temporary name and renamed into place, so an
interrupted run never leaves a half-written file behind.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import json
import math
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .curves import force_bracket
from .mesh.fingertip import LAYER_NAMES, SOFT_TISSUE
from .model import Model
from .scene import Scene, scene_to_dict


class CurveAccess:
    """The force-displacement curve of anything with a `history` of columns."""

    history: dict

    @property
    def displacement(self) -> np.ndarray:
        """(K,) m: bone displacement of each converged increment."""
        return self.history["displacement_m"]

    @property
    def force(self) -> np.ndarray:
        """(K,) N/m (per unit depth): contact force of each converged increment."""
        return self.history["force_N_per_m"]


@dataclass
class Result(CurveAccess):
    scene: Scene
    model: Model
    history: dict  # column name -> (K,) array, one entry per converged increment
    summary: dict  # scalar results (also written to summary.json)
    frames_u: np.ndarray  # (K, N, 2) m: node displacements from the reference mesh
    frames_J: np.ndarray  # (K, E): element mean volume ratio J (J - 1 = volumetric strain)
    u_touch: np.ndarray  # (N, 2) m: displacements at first touch (after inflation and placement)
    converged: bool
    failure: str = ""
    columns: list = field(default_factory=list)

    @classmethod
    def from_run(cls, run, wall_time: float, arch: str) -> "Result":
        rows = run.rows
        columns = list(rows[0].keys()) if rows else ["displacement_m", "force_N_per_m"]
        history = {c: np.array([r[c] for r in rows], dtype=float) for c in columns}
        m, s = run.model, run.scene
        n_frames = len(rows)
        frames_u = np.array(run.frames_u) if n_frames else np.zeros((0, m.n_nodes, 2))
        frames_J = np.array(run.frames_J) if n_frames else np.zeros((0, m.n_elems))
        summary = _summary(run, history, wall_time, arch)
        return cls(
            scene=s,
            model=m,
            history=history,
            summary=summary,
            frames_u=frames_u,
            frames_J=frames_J,
            u_touch=run.u_touch,
            converged=run.converged,
            failure=run.failure,
            columns=columns,
        )

    def node_positions(self, frame: int = -1) -> np.ndarray:
        """(N, 2) m: deformed node positions at increment `frame` (default: the last)."""
        return self.model.node_X + self.frames_u[frame]

    def volumetric_strain(self, frame: int = -1) -> np.ndarray:
        """(E,) J - 1 of every solid element (mean dilatation)."""
        return self.frames_J[frame] - 1.0

    def fields(self) -> "Fields":
        """The mesh and per-increment fields of this run as a `Fields` (what fields.npz holds)."""
        m = self.model
        return Fields(
            node_X=m.node_X,
            elem_nodes=m.elem_nodes,
            elem_layer=m.elem_layer,
            elem_depth=m.elem_depth,
            seg_nodes=m.seg_nodes,
            bone_nodes=m.bone_nodes,
            n_finger_nodes=m.n_finger_nodes,
            force_factor=m.force_factor,
            displacement=self.displacement,
            force=self.force,
            frames_u=self.frames_u,
            frames_J=self.frames_J,
            u_touch=self.u_touch,
        )

    def write(self, outdir, plots=None, figures: bool = True) -> Path:
        """Write history.csv, fields.npz, paraview/ (fields.pvd + one .vtu per increment),
        summary.json (its presence marks a complete output) and, with `figures`, the
        force-displacement PNG into `outdir`. With `plots` (a `plot_process.PlotProcess`) the PNG
        is drawn by that helper, alongside the other files; it is written when the helper is closed."""
        out = Path(outdir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").unlink(missing_ok=True)  # a stale summary would mark a half-rewritten folder complete
        if figures and len(self.displacement):
            args = ([_curve(self)], out / "force_displacement.png", self.scene.name)
            if plots is None:
                draw_curves(*args)
            else:
                plots.submit(draw_curves, *args)
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.columns)
        for k in range(len(self.displacement)):
            w.writerow([_fmt(self.history[c][k]) for c in self.columns])
        atomic_write_text(out / "history.csv", buf.getvalue())
        self.fields().save(out / "fields.npz")
        if len(self.displacement):
            from .paraview import write_result

            write_result(self, out / "paraview")
        write_json(out / "summary.json", self.summary)
        return out


@dataclass(frozen=True)
class Fields:
    """Mesh and per-increment fields of a run, enough to draw and interpolate maps.
    Row k of `frames_u`/`frames_J` is converged increment k (k = 0: touching, d = 0)."""

    node_X: np.ndarray  # (N, 2) m: reference positions (fingertip nodes first, then membranes)
    elem_nodes: np.ndarray  # (E, 4) int
    elem_layer: np.ndarray  # (E,) int: LAYER_NAMES index
    elem_depth: np.ndarray  # (E,) m: element centre depth below the outer surface
    seg_nodes: np.ndarray  # (S, 2) int: membrane segments
    bone_nodes: np.ndarray  # (Nb,) int
    n_finger_nodes: int
    force_factor: float  # 2 for a half model
    displacement: np.ndarray  # (K,) m: bone displacement per increment
    force: np.ndarray  # (K,) N/m
    frames_u: np.ndarray  # (K, N, 2) m: node displacements from node_X
    frames_J: np.ndarray  # (K, E): element volume ratio
    u_touch: np.ndarray  # (N, 2) m: displacements after inflation and placement

    def save(self, path) -> None:
        """Write every field to the compressed .npz `path`, atomically (temporary name, then rename)."""
        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)})
        os.replace(tmp, path)

    @classmethod
    def load(cls, path) -> "Fields":
        with np.load(path) as z:
            kw = {f.name: z[f.name] for f in dataclasses.fields(cls)}
        kw["n_finger_nodes"] = int(kw["n_finger_nodes"])
        kw["force_factor"] = float(kw["force_factor"])
        return cls(**kw)

    def at_force(self, force: float) -> tuple[float, np.ndarray, np.ndarray]:
        """(d, u, J) at exactly `force`, linear in the load between the two converged
        increments that bracket it (ValueError if the curve never reaches it)."""
        F = self.force
        b = force_bracket(F, force)
        if b is None:
            raise ValueError(f"force {force:g} N/m is not bracketed by the curve (range {F.min():.4g}..{F.max():.4g})")
        k, t = b
        lerp = lambda a: (1.0 - t) * a[k - 1] + t * a[k]  # noqa: E731
        return float(lerp(self.displacement)), lerp(self.frames_u), lerp(self.frames_J)


def load_fields(outdir) -> Fields:
    """Read back the `Fields` a run wrote to `outdir`/fields.npz."""
    return Fields.load(Path(outdir) / "fields.npz")


def _fmt(v: float) -> str:
    return repr(int(v)) if float(v).is_integer() and abs(v) < 1e15 else f"{v:.10g}"


def strict_json(o):
    """JSON-ready data: NaN and inf -> None (strict JSON has no NaN: jq, JavaScript and most
    parsers reject it), NumPy scalars and arrays -> Python numbers and lists."""
    if isinstance(o, np.ndarray):
        o = o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        o = o.item()
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: strict_json(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [strict_json(v) for v in o]
    return o


def json_text(data) -> str:
    """Strict JSON of `data` (`strict_json`; a value JSON cannot hold raises instead of writing NaN)."""
    return json.dumps(strict_json(data), indent=2, allow_nan=False) + "\n"


def write_json(path: Path, data) -> None:
    """`data` as strict JSON, written atomically: every JSON file tisim writes goes through here."""
    atomic_write_text(Path(path), json_text(data))


def atomic_write_text(path: Path, text: str) -> None:
    """Write `text` to `path` under a temporary name and rename it into place, so a reader never sees half a file."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def _summary(run, history: dict, wall_time: float, arch: str) -> dict:
    m, s = run.model, run.scene
    d = history.get("displacement_m", np.zeros(0))
    F = history.get("force_N_per_m", np.zeros(0))
    has = len(d) > 0
    d_max = float(d[-1]) if has else 0.0
    f_max = float(F[-1]) if has else 0.0
    # undefined (NaN, null in summary.json) without two distinct displacements
    tangent = float((F[-1] - F[-2]) / (d[-1] - d[-2])) if len(d) >= 2 and d[-1] != d[-2] else float("nan")
    J = run.frames_J[-1] if run.frames_J else np.ones(m.n_elems)
    soft = np.isin(m.elem_layer, SOFT_TISSUE)
    ev = J - 1.0
    where = {}
    if soft.any():
        idx = np.flatnonzero(soft)[np.argmax(np.abs(ev[soft]))]
        where = {
            "element": int(idx),
            "layer": LAYER_NAMES[m.elem_layer[idx]],
            "depth_m": float(m.elem_depth[idx]),
            "value": float(ev[idx]),
        }
    cells = []
    for c in range(m.n_cells):
        cells.append(
            {
                "index": c,
                "initial_area_m2": float(run.initial_area[c]),
                "inflated_area_m2": float(run.inflated_area[c]),
                "inflated_pressure_Pa": float(run.inflated_pressure[c]),
                "final_pressure_Pa": float(history[f"pressure_Pa_{c}"][-1]) if has else float("nan"),
                "final_area_m2": float(history[f"area_m2_{c}"][-1]) if has else float("nan"),
            }
        )
    pen = history.get("penetration_m", np.zeros(1))
    from . import __version__

    return {
        "tisim_version": __version__,
        "scene": s.name,
        "converged": bool(run.converged),
        "complete": not run.interrupted,  # false: stopped by SIGINT/SIGTERM; resumed sweeps rerun it
        "failure": run.failure,
        "increments_converged": int(max(len(d) - 1, 0)),
        "max_displacement_m": d_max,
        "force_at_max_displacement_N_per_m": f_max,
        "secant_stiffness_N_per_m2": f_max / d_max if d_max > 0 else float("nan"),
        "tangent_stiffness_at_max_N_per_m2": tangent,
        "initial_pressure_ratio": s.gas.initial_pressure_ratio,
        "cells": cells,
        "max_volumetric_strain_soft_tissue": float(np.max(np.abs(ev[soft]))) if soft.any() else 0.0,
        "max_volumetric_strain_location": where,
        "max_penetration_m": float(np.max(pen)) if len(pen) else 0.0,
        "max_penetration_over_element_size": float(np.max(pen)) / m.element_size if len(pen) else 0.0,
        "total_steps": int(run.total_steps),
        "inflation_steps": int(run.inflation_steps),
        "wall_time_s": wall_time,
        "mesh": {
            "elements": int(m.n_elems),
            "nodes": int(m.n_nodes),
            "membrane_segments": int(len(m.seg_nodes)),
            "element_size_m": m.element_size,
        },
        "solver": {
            "arch": arch,
            "precision": s.solver.precision,
            "threads": s.solver.threads,
            "kernel_threads": run.relax.threads,
        },
        "force_factor": m.force_factor,
        "scene_parameters": scene_to_dict(s),
    }


def _curve(result, label: str | None = None) -> tuple:
    """(bone displacement in mm, force in N/m, label) of a result; the label defaults to its initial
    pressure ratio dp0/p_at."""
    label = label or f"dp0/p_at = {result.scene.gas.initial_pressure_ratio:g}"
    return np.asarray(result.displacement) * 1e3, np.asarray(result.force), label


def plot_force_displacement(results: list, path, title: str = "", labels: list | None = None) -> None:
    """Plot the force (N/m) against bone displacement (mm) of one or more results into one PNG at `path`;
    curves are labelled by `labels` or else by their initial pressure ratio dp0/p_at."""
    draw_curves([_curve(r, labels[i] if labels else None) for i, r in enumerate(results)], path, title)


# pyplot keeps global state and matplotlib's mathtext parser is not thread-safe: `tisim reproduce`
# runs its two configurations in threads, each drawing its search figure, so every function that
# draws holds this lock (seen: "ParseException ... at char 0" for an axis label with $^2$)
_PYPLOT_LOCK = threading.RLock()


def draws_figure(func):
    """Decorator: run a figure-drawing function under the one pyplot lock of the process."""

    @functools.wraps(func)
    def locked(*args, **kwargs):
        with _PYPLOT_LOCK:
            return func(*args, **kwargs)

    return locked


@draws_figure
def draw_curves(curves: list, path, title: str = "") -> None:
    """Force-displacement curves [(d in mm, F in N/m, label), ...] into one PNG at `path`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.0), dpi=120)
    for d_mm, force, label in curves:
        ax.plot(d_mm, force, "o-", ms=3, label=label)
    ax.set_xlabel("bone displacement d [mm]")
    ax.set_ylabel("contact force F [N/m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path)


def save_figure(fig, path) -> None:
    """Save a matplotlib figure under a temporary name, rename it into place, close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}{path.suffix}")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)
