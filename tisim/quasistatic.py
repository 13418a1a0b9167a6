"""Quasi-static run of a scene: inflate, place touching, press in increments.

Stage 1 inflates every gas cell to dp0 = initial_pressure_ratio * p_at with the
fingertip (or probe) out of the way; the gas amount is then fixed:
p = (p_at + dp0) (A_inflated / A)^gamma per cell (or per connected group).
The fingertip is then translated rigidly until it just touches the bubbles
(or the plate), and stage 2 moves the bone down by loading.max_displacement
in equal increments, relaxing each to equilibrium; an increment that fails
numerically is restored and retried in halves.
"""

from __future__ import annotations

import logging
import time
from typing import Callable, Optional

import numpy as np

from .device import DeviceArrays
from .enums import GAS_ISENTROPIC, GAS_PRESCRIBED
from .kernels import diag as D
from .mesh.fingertip import SOFT_TISSUE
from .model import Model, build_model
from .placement import gap_to_membranes, probe_gap
from .result import Result
from .runtime import init_taichi
from .scene import Scene, load_scene, wall_pressure_limit
from .solver import (
    BALANCE_BONE,
    BALANCE_NONE,
    BALANCE_PROBE,
    IncrementStats,
    NumericalFailure,
    Relaxation,
    configure_device,
)

Progress = Optional[Callable[[int, int, dict], None]]
log = logging.getLogger("tisim.quasistatic")
MAX_CUTS = 4  # an increment that fails numerically or does not converge is retried in up to 2^4 sub-steps


def simulate(scene, progress: Progress = None) -> Result:
    """Run a scene (path, dict or Scene) and return its `Result` (numpy arrays).
    A run that fails numerically or does not converge returns with
    `result.converged == False` and the reason; the history up to the last
    converged increment is kept."""
    scene = load_scene(scene) if not isinstance(scene, Scene) else scene
    t0 = time.perf_counter()
    arch = init_taichi(
        scene.solver.arch, scene.solver.precision, scene.solver.threads, scene.solver.kernel_optimization
    )
    model = build_model(scene)
    run = QuasiStaticRun(scene, model, DeviceArrays(model, scene.solver.precision), progress)
    run.execute()
    return run.result(time.perf_counter() - t0, arch)


def held_force(model, diag: np.ndarray) -> float:
    """Downward force on the loaded body (bone, or probe without a fingertip), full model, N/m."""
    if model.has_solid:
        return -diag[D.D_REACT + 2 * D.GROUP_BONE + 1] * model.force_factor
    return -diag[D.D_PROBE_FY] * model.force_factor


def _lagrange_weight(states: list, i: int, t: float) -> float:
    """Weight of states[i] in the Lagrange polynomial through the (d, u) `states` at d = t."""
    w = 1.0
    for j, (dj, _) in enumerate(states):
        if j != i:
            w *= (t - dj) / (states[i][0] - dj)
    return w


WALL_STRETCH_LIMIT = 3.0  # wall stretch beyond which a failed inflation is the wall giving way (200 % strain)


class QuasiStaticRun:
    """State of one quasi-static run on the device: the stages (inflate, place, load) and the converged
    rows and frames they record, turned into a `Result` at the end."""

    def __init__(self, scene: Scene, model: Model, dev: DeviceArrays, progress: Progress):
        self.scene, self.model, self.dev, self.progress = scene, model, dev, progress
        m, s = model, scene
        force_floor = configure_device(dev, m, s)
        balance = BALANCE_BONE if m.has_solid else (BALANCE_PROBE if s.probe is not None else BALANCE_NONE)
        self.relax = Relaxation(m, dev, s.solver, force_floor, balance)
        self.rows: list[dict] = []
        self.frames_u: list[np.ndarray] = []
        self.frames_J: list[np.ndarray] = []
        self.total_steps = 0
        self.inflation_steps = 0
        self.converged = True
        self.interrupted = False
        self.failure = ""
        self.u_touch = np.zeros((m.n_nodes, 2))
        self.inflated_area = np.zeros(m.n_cells)
        self.inflated_pressure = np.zeros(m.n_cells)
        self.initial_area = self._cell_areas_reference()
        self.probe_y0 = 0.0
        self.placement = 0.0

    # ------------------------------------------------------------------ stages
    def execute(self) -> None:
        """Run inflation, placement and loading; a `NumericalFailure` stops the run with `converged` False
        and `failure` set, keeping what converged so far."""
        try:
            self.inflate()
            self.place()
            self.load()
        except NumericalFailure as exc:
            self.converged = False
            self.failure = str(exc)
        except KeyboardInterrupt:  # Ctrl-C, or SIGTERM through the CLI's handler: keep what converged
            self.converged = False
            self.interrupted = True
            self.failure = (
                f"interrupted (SIGINT/SIGTERM) after {max(len(self.rows) - 1, 0)} converged increments; "
                "the output is incomplete: rerun to finish"
            )

    def inflate(self) -> None:
        """Stage 1: inflate every gas cell to dp0 = initial_pressure_ratio * p_at (Pa) with the fingertip lifted
        out of the way, then fix each cell's (or group's) gas amount for the isentropic law."""
        m, s, dev = self.model, self.scene, self.dev
        if m.n_cells == 0:
            return
        dp0 = s.gas.initial_pressure_ratio * s.gas.atmospheric_pressure
        groups = np.zeros((m.n_cells, 4))
        groups[:, 0] = GAS_PRESCRIBED
        groups[:, 3] = dp0
        dev.put("group_params", groups)
        u = np.zeros((m.n_nodes, 2))
        finger_y = m.node_X[: m.n_finger_nodes, 1]
        u[: m.n_finger_nodes, 1] = 10.0 * np.ptp(finger_y) if len(finger_y) else 0.0  # finger out of the way
        dev.put("node_u", u)
        dev.set_params(ELEMS=0, PROBE=0)
        try:
            stats = self._inflate_in(1, groups, dp0, self._save())
        except NumericalFailure as exc:
            raise self._wall_failure(dp0) or exc from None
        if not stats.converged:
            raise self._wall_failure(dp0) or NumericalFailure(self._not_converged("inflation", stats))
        area = dev.get("cell_area")
        self.inflated_area = area * m.cell_report_factor
        self.inflated_pressure = dev.get("cell_pressure")
        for c in range(m.n_cells):
            g = m.cell_group[c]
            groups[c] = [GAS_ISENTROPIC, s.gas.atmospheric_pressure + dp0, area[m.cell_group == g].sum(), 0.0]
        dev.put("group_params", groups)
        dev.set_params(ELEMS=m.n_elems)

    def _wall_failure(self, dp0: float) -> NumericalFailure | None:
        """An inflation that failed with a wall stretched beyond WALL_STRETCH_LIMIT: the wall cannot
        hold the pressure (a membrane's tension saturates, T -> k_T, while the load dp R grows with
        the radius), said as such, with the closed-form limit of a circular cell; else None."""
        m, s = self.model, self.scene
        if not len(m.seg_nodes):
            return None
        x = m.node_X + self.dev.get("node_u")
        stretch = np.linalg.norm(x[m.seg_nodes[:, 1]] - x[m.seg_nodes[:, 0]], axis=1) / m.seg_rest_length
        stretch = np.where(np.isfinite(stretch), stretch, np.inf)
        k = int(np.argmax(stretch))
        if stretch[k] <= WALL_STRETCH_LIMIT:
            return None
        i = int(m.seg_cell[k])
        b = s.bubbles[i]
        limit = wall_pressure_limit(b)
        known = (
            f"; a free circular cell of this wall holds at most dp = 2 (c10 + c01) t0 / R0 = {limit:.4g} Pa "
            f"({limit / s.gas.atmospheric_pressure:.3g} p_at)"
            if limit is not None
            else ""
        )
        return NumericalFailure(
            f"{s.source}: bubbles[{i}]: the wall cannot hold dp0 = {dp0:.4g} Pa "
            f"({s.gas.initial_pressure_ratio:g} p_at): its stretch grew without bound during inflation "
            f"(to {stretch[k]:.3g})"
            f"{known}; hint: lower gas.initial_pressure_ratio or stiffen bubbles[{i}].membrane"
        )

    def _inflate_in(self, n: int, groups: np.ndarray, dp0: float, start: dict) -> IncrementStats:
        """Relax the cells at dp0 reached in n equal pressure steps. On a numerical failure
        (e.g. a free base film folding through its cell in the transient of a sudden
        pressure) the start state is restored and the pressure ramped in twice as many
        steps, at most 2^MAX_CUTS."""
        try:
            for k in range(1, n + 1):
                groups[:, 3] = dp0 * k / n
                self.dev.put("group_params", groups)
                stats = self.relax.solve("inflation" + (f", pressure step {k}/{n}" if n > 1 else ""))
                self.inflation_steps += stats.steps
                self.total_steps += stats.steps
                if not stats.converged:
                    return stats
            return stats
        except NumericalFailure:
            self.inflation_steps += self.relax.last_steps
            self.total_steps += self.relax.last_steps
            if n >= 2**MAX_CUTS:
                raise
            self._restore(start)
            return self._inflate_in(2 * n, groups, dp0, start)

    def _membranes(self, u: np.ndarray) -> list:
        m = self.model
        out = []
        for i, g in enumerate(m.bubbles):
            idx = m.bubble_nodes(i)
            out.append((m.node_X[idx] + u[idx], g.closed, self.scene.bubbles[i].membrane.thickness / 2))
        return out

    def place(self) -> None:
        """Translate the fingertip (or set the probe) to just touch: the geometric vertical gap
        to the walls' outer faces (or the plate) minus a clearance of 0.002 element sizes, so
        the touching state carries no contact force (the study asks for < 0.1 N/m)."""
        m, s, dev = self.model, self.scene, self.dev
        clearance = 2e-3 * m.element_size
        u = dev.get("node_u")
        u[: m.n_finger_nodes] = 0.0
        membranes = self._membranes(u)
        if m.has_solid:
            skin = m.node_X[m.solid_surface_nodes]
            gap = min(gap_to_membranes(skin, m.solid_surface_closed, membranes), float(skin[:, 1].min()))
            gap -= clearance
            self.placement = -gap
            u[: m.n_finger_nodes, 1] = -gap
        elif s.probe is not None:
            c0 = np.array([s.probe.center_x, 1.0])
            self.probe_y0 = 1.0 - probe_gap(c0, s.probe.radius, membranes) + clearance
            dev.set_params(PROBE=1, PROBE_Y=self.probe_y0)
        dev.put("node_u", u)
        self.u_touch = u.copy()

    def load(self) -> None:
        """Stage 2: move the bone (or probe) down in `loading.increments` equal steps to `loading.max_displacement`
        (m), recording each converged increment; stops at the first increment that fails."""
        m, s, dev = self.model, self.scene, self.dev
        has_loading = m.has_solid or s.probe is not None
        n_inc = s.loading.increments if has_loading else 0
        dd = s.loading.max_displacement / max(n_inc, 1)
        self.reached = [(0.0, dev.get("node_u"))]  # converged (displacement, node_u), for the start guesses
        for k in range(n_inc + 1):
            label = f"increment {k}/{n_inc} (d = {k * dd * 1e3:.4g} mm)"
            stats, steps = self.reach(k * dd, label, 0)
            if stats is None:
                return
            self.record(k * dd, stats, steps)
            if self.progress is not None:
                self.progress(k, n_inc, self.rows[-1])

    def reach(self, target: float, label: str, level: int):
        """Relax at bone (or probe) displacement `target` from the last converged state. On a
        numerical failure (non-finite values, an element that stays inverted, a collapsed cell)
        or no convergence within solver.max_steps (e.g. contacts switching between stick and
        slip over a large step) that state is restored and the step is taken in two halves,
        at most MAX_CUTS times. Returns (stats, steps spent) or (None, steps) after recording
        the failure."""
        saved = self._save()
        d0 = self.reached[-1][0]
        self._start_from(target)
        can_cut = level < MAX_CUTS and target != d0
        try:
            stats = self.relax.solve(label + (f", sub-step {level}" if level else ""))
        except NumericalFailure:
            self.total_steps += self.relax.last_steps
            if not can_cut:
                raise
            return self._halves(saved, d0, target, label, level, self.relax.last_steps)
        self.total_steps += stats.steps
        if not stats.converged:
            if can_cut:
                log.info("%s: not converged in %d steps; restored and retried in two halves", label, stats.steps)
                return self._halves(saved, d0, target, label, level, stats.steps)
            self.converged = False
            self.failure = self._not_converged(label, stats)
            return None, stats.steps
        too_deep = self.relax.penetration_failure(stats.diag, label, self.scene.contact)
        if too_deep:
            self.converged = False
            self.failure = too_deep
            return None, stats.steps
        self.reached.append((target, self.dev.get("node_u")))
        return stats, stats.steps

    def _halves(self, saved: dict, d0: float, target: float, label: str, level: int, spent: int):
        """The step d0 -> target again from the restored state `saved`, in two halves."""
        self._restore(saved)
        first, n1 = self.reach(0.5 * (d0 + target), label, level + 1)
        if first is None:
            return None, spent + n1
        second, n2 = self.reach(target, label, level + 1)
        return second, spent + n1 + n2

    def _start_from(self, target: float) -> None:
        """Start guess: the polynomial (solver.extrapolation_order) through the last converged
        states at distinct displacements, evaluated at `target`; with only one, the fingertip
        below the bone is shifted by the step times w, w falling linearly from 1 at the bone to
        0 at the lowest skin point (moving only the bone would crush the first ring of tissue
        when the step exceeds the element size)."""
        m, s, dev = self.model, self.scene, self.dev
        d0, u = self.reached[-1]
        step = target - d0
        guess = u.copy()
        states = self._last_distinct(s.solver.extrapolation_order + 1) if s.solver.extrapolate else []
        if len(states) >= 2:
            guess = sum(_lagrange_weight(states, i, target) * ui for i, (_, ui) in enumerate(states))
            guess[m.node_fixed] = u[m.node_fixed]
        elif m.has_solid and step != 0.0:
            y = m.node_X[: m.n_finger_nodes, 1] + u[: m.n_finger_nodes, 1]
            y_bone = y[m.bone_nodes].min()
            y_low = y[m.solid_surface_nodes].min()
            w = np.clip((y - y_low) / max(y_bone - y_low, 1e-12), 0.0, 1.0)
            guess[: m.n_finger_nodes, 1] -= step * w * ~m.node_fixed[: m.n_finger_nodes, 1]
        bone = m.bone_nodes
        guess[bone, 0] = 0.0
        guess[bone, 1] = self.placement - target
        dev.put("node_u", guess)
        if s.probe is not None:
            dev.set_params(PROBE_Y=self.probe_y0 - target)

    def _last_distinct(self, n: int) -> list:
        """Up to n latest converged (displacement, node_u) at distinct displacements, newest first."""
        out: list = []
        for d, u in reversed(self.reached):
            if all(d != e for e, _ in out):
                out.append((d, u))
            if len(out) == n:
                break
        return out

    _STATE = ("node_u", "slave_friction", "slave_candidate")

    def _save(self) -> dict:
        return {name: self.dev.get(name) for name in self._STATE}

    def _restore(self, saved: dict) -> None:
        for name, value in saved.items():
            self.dev.put(name, value if name != "slave_candidate" else value.astype(np.int64))

    def _not_converged(self, what: str, stats: IncrementStats) -> str:
        sp = self.scene.solver
        return (
            f"{what} did not converge within solver.max_steps = {sp.max_steps}: residual ratio "
            f"{stats.residual_ratio:.3g} (tolerance {sp.tolerance:g}), kinetic/strain energy "
            f"{stats.kinetic_ratio:.3g} (tolerance {sp.kinetic_tolerance:g}), force imbalance "
            f"{self.relax.force_imbalance(stats.diag):.3g} (tolerance {sp.force_tolerance:g}); hint: "
            + (
                f"the motion does not settle (kinetic energy {stats.kinetic_ratio:.2g} of the strain energy): "
                f"raise solver.mass_safety (now {sp.mass_safety:g})"
                if stats.kinetic_ratio > 1e-2
                else "raise solver.max_steps, use more loading.increments or a coarser mesh.element_size"
            )
        )

    # ------------------------------------------------------------------ records
    def record(self, d: float, stats: IncrementStats, steps: int) -> None:
        m, dev, dg = self.model, self.dev, stats.diag
        f = m.force_factor
        force = held_force(m, dg)
        row = {
            "displacement_m": d,
            "force_N_per_m": force,
            "contact_force_N_per_m": dg[D.D_FINGER_FY] * f if m.has_solid else force,
            "plate_force_N_per_m": (dg[D.D_PLATE_FY] + dg[D.D_REACT + 2 * D.GROUP_SUPPORT + 1]) * f,
        }
        area = dev.get("cell_area") * m.cell_report_factor
        pressure = dev.get("cell_pressure")
        for c in range(m.n_cells):
            row[f"pressure_Pa_{c}"] = pressure[c]
            row[f"area_m2_{c}"] = area[c]
        J = dev.get("elem_J")[: m.n_elems]
        soft = np.isin(m.elem_layer, SOFT_TISSUE)
        ev = J[soft] - 1.0 if soft.any() else np.zeros(1)
        row["max_volumetric_strain"] = float(np.max(np.abs(ev)))
        row["volumetric_strain_min"] = float(ev.min())
        row["volumetric_strain_max"] = float(ev.max())
        row["penetration_m"] = dg[D.D_PENETRATION]
        row["steps"] = steps
        row["residual_ratio"] = stats.residual_ratio
        row["kinetic_ratio"] = stats.kinetic_ratio
        self.rows.append(row)
        self.frames_u.append(dev.get("node_u"))
        self.frames_J.append(J.copy())

    def _cell_areas_reference(self) -> np.ndarray:
        m = self.model
        out = np.zeros(m.n_cells)
        for c, (s0, s1) in enumerate(m.cell_seg_range):
            seg = m.seg_nodes[s0:s1]
            xi, xj = m.node_X[seg[:, 0]], m.node_X[seg[:, 1]]
            out[c] = 0.5 * np.sum(xi[:, 0] * xj[:, 1] - xj[:, 0] * xi[:, 1]) * m.cell_report_factor[c]
        return out

    def result(self, wall_time: float, arch: str) -> Result:
        """The run's `Result` (history, summary with `wall_time` in s and the Taichi `arch`, frames)."""
        return Result.from_run(self, wall_time, arch)
