"""Dynamic relaxation driver: runs the explicit step to a quasi-static equilibrium.

Per increment: fictitious masses from the Gershgorin bound of the current
tangent stiffness (m_i = safety * k_i / 4, so dt = 1 is stable), velocities
reset, then batches of `check_interval` steps in one kernel call until

    |r|_free <= tolerance * |reference load|,   KE <= kinetic_tolerance * strain energy,
    |F_bone - F_contact| <= force_tolerance * |F|,

where the reference load collects the support reactions, the gas pressure loads
and the contact forces, and the last line asks the reported force (the bone
reaction, or the probe force) to balance the contact force it comes from (the
norm criterion alone is loose for it when pressure loads dominate the norm).
Non-finite values, an element that stays inverted, a collapsed gas cell or a
runaway kinetic energy raise `NumericalFailure` with a diagnostic.
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass

import numpy as np
import taichi as ti

from .coarse import CoarseMassBound, hat_modes
from .device import DeviceArrays
from .enums import N_KINDS, VISCO_OFF
from .kernels import diag as D
from .kernels import launch as L
from .kernels import params as P
from .kernels import relaxation as R
from .mesh.fingertip import LAYER_NAMES
from .model import Model
from .runtime import without_ir_optimisation
from .scene import Solver as SolverSpec

# `parallel: auto` runs the step kernel on `threads` threads from this many elements, on one
# below. Measured on a 2-vCPU machine (docs/performance_tried.md), ns per element-step, one / two
# kernel threads: relaxation at 2,242 elements 145.6 / 89.3 (medians, alternating runs), at
# 580 elements 17 % faster on two; the vibration scene (580 elements, ~60-600 steps per launch)
# 130 s on one thread against 134-142 s on two. Below it one thread also spares the spinning.
THREADS_FROM_ELEMENTS = 1_000


def kernel_threads(spec: SolverSpec, n_elems: int) -> int:
    """Threads for the step kernel: `threads`, but never more than the Taichi runtime's thread
    pool, the cores this process may use or diag.MAX_THREADS (the kernel's threads wait for each
    other at barriers, so each needs a core of its own); 1 off the CPU, with `parallel: serial`
    and with `parallel: auto` below THREADS_FROM_ELEMENTS elements."""
    cfg = ti.lang.impl.current_cfg()
    if cfg.arch != ti.cpu or spec.parallel == "serial":
        return 1
    if spec.parallel == "auto" and n_elems < THREADS_FROM_ELEMENTS:
        return 1
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(spec.threads, cfg.cpu_max_num_threads, cores, D.MAX_THREADS))


def check_threads(dev: DeviceArrays, diag: np.ndarray) -> None:
    """NumericalFailure if a thread of the step kernel waited in vain at a barrier: the state is
    not to be trusted then. The counters and the flag are set back first."""
    if diag[D.D_THREADS_LOST]:
        dev.set_params()  # uploads iparams with its barrier counters at 0
        fresh = diag.copy()
        fresh[D.D_THREADS_LOST] = 0.0
        dev.put("diag", fresh)
        raise NumericalFailure(
            f"the step kernel's {int(dev.iparams[P.I_THREADS])} threads did not run at once (a barrier "
            "waited in vain); hint: set solver.threads: 1 or solver.parallel: serial, or leave the other cores free"
        )


def self_exclusion(s) -> int:
    """Chain distance (in segments) below which a membrane does not contact itself: near a seam
    the dome and the base film are closer than the wall thickness by construction (they are
    welded there), so pairs within an arc length of 3 wall thicknesses are left out."""
    t0 = max([b.membrane.thickness for b in s.bubbles] + [0.0])
    return max(3, int(np.ceil(3.0 * t0 / s.mesh.element_size)))


def configure_device(dev: DeviceArrays, m: Model, s) -> float:
    """Set every kernel scalar for model `m` and scene `s`; returns the force floor (N/m)
    added to the reference load so that an unloaded state counts as converged."""
    h = s.mesh.element_size
    probe = s.probe
    dev.set_params(
        DT=1.0,
        P_AT=s.gas.atmospheric_pressure,
        GAMMA=s.gas.gamma,
        PENALTY=m.penalty,
        MU=s.contact.friction,
        PROBE_X=probe.center_x if probe else 0.0,
        PROBE_Y=0.0,
        PROBE_R=probe.radius if probe else 0.0,
        SEARCH_R=3.0 * h,
        DEPTH_MAX=h,
        DAMP_MAX=1.9,
        DAMP_FIXED=0.0,
        CONTACT_SMOOTH=0.01 * h,
        NODES=m.n_nodes,
        ELEMS=m.n_elems,
        SEGS=len(m.seg_nodes),
        HINGES=len(m.hinge_nodes),
        CELLS=m.n_cells,
        SLAVES=len(m.slave_node),
        SKIN_SEGS=m.n_skin_seg,
        SURF_SEGS=len(m.surf_seg_nodes),
        FINGER_NODES=m.n_finger_nodes,
        SEARCH_INTERVAL=s.contact.search_interval,
        SEGMENT_NORMALS=int(s.contact.normals == "segment"),
        DAMPING=P.DAMP_ADAPTIVE,
        PROBE=0,
        SELF_EXCLUDE=self_exclusion(s),
        SLOT_SEG=m.slot_seg_base,
        SLOT_HINGE=m.slot_hinge_base,
        MOVE=1,
        THREADS=kernel_threads(s.solver, m.n_elems),
    )
    moduli = list(np.abs(m.material_params[:, :3]).ravel()) + [kt / 0.3e-3 for kt in m.seg_tension_coeff[:1]]
    return 1e-9 * max(moduli + [1.0]) * h


def stiffness_bound(dev: DeviceArrays) -> None:
    """Launch the stiffness bound kernel (into node_stiffness and elem_tangent), compiled
    without Taichi's IR optimisations: launched once per increment, it runs as fast either
    way, and they are 1.1 of its 1.9 s compile on an empty offline cache (measured)."""
    with without_ir_optimisation():
        L.launch_stiffness_bound(dev)


def evaluate(dev: DeviceArrays, viscous: bool = False) -> np.ndarray:
    """Residual (into node_r), energies and contact sums at the current state; returns diag.
    A contact search runs if the step counter in diag is a multiple of the search interval.
    `viscous`: with the Prony terms (the step kernel variant of true dynamics)."""
    dev.set_params(MOVE=0)
    L.launch_advance(dev, 1, viscous)
    dev.set_params(MOVE=1)
    diag = dev.get("diag")
    check_threads(dev, diag)
    return diag


@dataclass(frozen=True)
class Residual:
    """The force evaluation at a state (`kernels.forces`)."""

    node_r: np.ndarray  # (N, 2) N/m: f_ext - f_int; at fixed dofs the support reaction
    strain_energy: float  # J/m: solids, membranes and bending
    gas_energy: float  # J/m: -int (p - p_at) dA of the gas cells
    contact_energy: float  # J/m: penalty energy
    diag: np.ndarray  # the diagnostics buffer (`kernels.diag`): contact sums, reactions, ...

    @property
    def potential(self) -> float:
        """Total potential energy, J/m: its gradient is -node_r where the forces are conservative."""
        return self.strain_energy + self.contact_energy + self.gas_energy


def residual(dev: DeviceArrays, u: np.ndarray | None = None, viscous: bool = False) -> Residual:
    """The residual and energies at displacement `u` (N, 2) m, or at the current state; the
    contact search runs first (the step counter is reset)."""
    if u is not None:
        dev.put("node_u", np.asarray(u, float))
    dev.put("diag", np.zeros(D.DIAG_SIZE))
    diag = evaluate(dev, viscous)
    return Residual(dev.get("node_r"), diag[D.D_SE], diag[D.D_GAS_E], diag[D.D_CONTACT_E], diag)


class NumericalFailure(RuntimeError):
    """The explicit solution broke down; the message says what, where and what to try."""


@dataclass
class IncrementStats:
    steps: int
    converged: bool
    residual_ratio: float
    kinetic_ratio: float
    diag: np.ndarray
    history: list  # (steps, residual ratio, kinetic ratio, force imbalance, damping c) at every check


BALANCE_NONE, BALANCE_BONE, BALANCE_PROBE = "none", "bone", "probe"
log = logging.getLogger("tisim.solver")


def _log_history(context: str, stats: "IncrementStats") -> None:
    """One INFO record per increment (`tisim run -v`): the check history of the relaxation."""
    if not log.isEnabledFor(logging.INFO):
        return
    rows = "\n".join(f"    {s:8d} {r:10.3e} {k:10.3e} {b:10.3e} {c:9.3g}" for s, r, k, b, c in stats.history)
    log.info(
        "%s: %s after %d steps\n    %8s %10s %10s %10s %9s\n%s",
        context,
        "converged" if stats.converged else "NOT converged",
        stats.steps,
        "steps",
        "residual",
        "KE/SE",
        "imbalance",
        "damping",
        rows,
    )


class Relaxation:
    """`balance` names the reported force whose balance is part of convergence: the bone
    reaction against the contact force on the finger, the probe force against the plate,
    or none (models loaded otherwise, e.g. by prescribed displacements only)."""

    def __init__(
        self, model: Model, dev: DeviceArrays, spec: SolverSpec, force_floor: float, balance: str = BALANCE_NONE
    ):
        self.model, self.dev, self.spec = model, dev, spec
        self.balance = balance
        self.last_steps = 0  # steps of the latest solve, also when it raised
        self.threads = int(dev.iparams[P.I_THREADS])  # the step kernel's (`configure_device`)
        self.force_floor = force_floor
        self.free = ~model.node_fixed
        self.coarse = None  # the augmented rows of the coarse modes' masses (`tisim.coarse`), if any
        if spec.coarse_spacing > 0.0 and model.n_finger_nodes > 0:
            modes = hat_modes(model, spec.coarse_spacing)
            if modes.n_modes:
                dev.put_modes(modes.entry_start, modes.entry_dof, modes.entry_weight)
                self.coarse = CoarseMassBound(model, modes)
                # the contact rows (`contact_forces`) take sum_j |Phi_lj| <= 1 at every dof: one level of hats
                assert np.abs(self.coarse.phi).sum(axis=1).max() <= 1.0 + 1e-9

    # -- masses
    def update_masses(self) -> None:
        """Set fictitious nodal masses from the Gershgorin bound of the current tangent stiffness
        (m_i = mass_safety * k_i / 4), so that the unit pseudo-time step stays stable; with coarse
        modes the rows are those of the augmented system (`tisim.coarse`) and the modes get their
        masses too. The contact penalty's share is added by the step kernel at the nodes (and
        modes) in contact, as the contacts act."""
        dev = self.dev
        evaluate(dev)  # current areas, pressures and contact candidates
        stiffness_bound(dev)
        k = dev.get("node_stiffness")
        n_modes = 0
        if self.coarse is not None and dev.iparams[P.I_ELEMS] > 0:  # (no modes while the solids are off)
            node_extra, mode_row = self.coarse.rows(dev.get("elem_tangent"))
            k = k + node_extra
            state = np.zeros((self.coarse.n_modes, R.N_MODE_STATE))  # at rest, no contact share yet
            state[:, R.MODE_INV_MASS] = np.where(mode_row > 0.0, 4.0 / (self.spec.mass_safety * mode_row), 0.0)
            dev.put("mode_state", state)
            n_modes = self.coarse.n_modes
        dev.set_params(MODES=n_modes)
        k = np.where(k > 0.0, k, max(float(k.max(initial=0.0)), 1.0))
        mass = self.spec.mass_safety * k / 4.0
        dev.put("node_inv_mass", self.free / mass[:, None])
        # the contact penalty's share joins a node's mass in the step kernel, as far as the node feels it
        dev.put("node_contact_mass", np.zeros(self.model.n_nodes))
        dev.set_params(CONTACT_MASS=self.spec.mass_safety / 4.0)

    def reset_motion(self) -> None:
        """Start an increment from rest; the friction state of the previous one is committed."""
        dev = self.dev
        dev.put("slave_friction_start", dev.get("slave_friction"))
        dev.put("slave_slip", np.zeros((len(self.model.slave_node), N_KINDS)))
        dev.put("node_v", np.zeros((self.model.n_nodes, 2)))
        dev.put("node_r_prev", np.zeros((self.model.n_nodes, 2)))
        diag = np.zeros(D.DIAG_SIZE)
        dev.put("diag", diag)

    # -- one increment
    def solve(self, context: str) -> IncrementStats:
        """Relax the current state from rest to equilibrium (residual, kinetic energy and force balance within
        tolerance); the `IncrementStats` say converged False if `max_steps` ran out first. `NumericalFailure`
        (naming `context`) if the state breaks down."""
        spec, dev = self.spec, self.dev
        if dev.iparams[P.I_VISCO_MODE] != VISCO_OFF:  # the relaxation's kernel variant has no Prony terms
            raise RuntimeError("Relaxation.solve: the Prony terms are on (VISCO_MODE); switch them off first")
        self.reset_motion()
        self.update_masses()
        steps = 0
        n = spec.check_interval
        history = []
        ke_trend: list[float] = []  # kinetic energy at the last three checks
        inverted_checks = 0
        while True:
            L.launch_advance(dev, n)
            diag = dev.get("diag")
            check_threads(dev, diag)
            steps = int(diag[D.D_STEPS])
            self.last_steps = steps
            inverted_checks = inverted_checks + 1 if diag[D.D_BAD_ELEM] else 0
            self._check_failure(diag, context, steps, inverted_checks)
            ref = math.sqrt(diag[D.D_REF2]) + self.force_floor
            res_ratio = math.sqrt(diag[D.D_RES2]) / ref
            energy = diag[D.D_SE] + diag[D.D_CONTACT_E]
            ke_ratio = diag[D.D_KE] / max(energy, self.force_floor * self.model.element_size)
            balance = self.force_imbalance(diag)
            history.append((steps, res_ratio, ke_ratio, balance, diag[D.D_DAMP]))
            ok = (
                res_ratio <= spec.tolerance
                and ke_ratio <= spec.kinetic_tolerance
                and balance <= spec.force_tolerance
                and not diag[D.D_BAD_ELEM]
            )
            if ok or steps >= spec.max_steps:
                stats = IncrementStats(steps, bool(ok), res_ratio, ke_ratio, diag, history)
                _log_history(context, stats)
                return stats
            ke_trend = (ke_trend + [diag[D.D_KE]])[-3:]
            growing = len(ke_trend) == 3 and ke_trend[2] > 10.0 * ke_trend[1] > 100.0 * ke_trend[0] > 0.0
            runaway = diag[D.D_KE] > 100.0 * max(energy, self.force_floor * self.model.element_size)
            if runaway and (growing or (steps > 20 * n and energy > 0)):  # growing 10x per check: unstable step
                raise NumericalFailure(
                    f"explicit instability during {context}, step {steps}: kinetic energy {diag[D.D_KE]:.3g} J/m "
                    f"exceeds 100x the elastic energy {energy:.3g} J/m; hint: raise solver.mass_safety (now "
                    f"{spec.mass_safety:g}) or lower contact.penalty_scale"
                )
            if n < 4 * spec.check_interval and steps > 10 * n:
                n *= 2  # fewer host round trips once the transient has settled

    def force_imbalance(self, diag: np.ndarray) -> float:
        """Relative mismatch between the reported force and the contact force balancing it."""
        if self.balance == BALANCE_BONE:
            f = -diag[D.D_REACT + 2 * D.GROUP_BONE + 1]
            g = diag[D.D_FINGER_FY]
        elif self.balance == BALANCE_PROBE and self.dev.iparams[P.I_PROBE]:
            f = -diag[D.D_PROBE_FY]
            g = diag[D.D_PLATE_FY] + diag[D.D_REACT + 2 * D.GROUP_SUPPORT + 1]
        else:
            return 0.0
        return abs(f - g) / max(abs(f), abs(g), self.force_floor * 1e3)

    def _check_failure(self, diag: np.ndarray, context: str, steps: int, inverted_checks: int) -> None:
        """Non-finite values and collapsed cells stop at once; an element inverted by the
        relaxation transient may recover, so it stops the run only if still inverted at two
        successive checks."""
        m = self.model
        if diag[D.D_NONFINITE]:
            node = int(diag[D.D_NONFINITE]) - 1
            raise NumericalFailure(
                f"non-finite displacement or force at node {node} ({self.describe_node(node)}) "
                f"during {context}, step {steps}; hint: raise solver.mass_safety or refine "
                f"mesh.element_size"
            )
        if inverted_checks >= 2:
            e = int(diag[D.D_BAD_ELEM]) - 1
            layer = LAYER_NAMES[m.elem_layer[e]]
            X = m.node_X[m.elem_nodes[e]].mean(axis=0) * 1e3
            raise NumericalFailure(
                f"inverted element {e} (layer {layer}, J <= 0, reference centre ({X[0]:.2f}, {X[1]:.2f}) mm) "
                f"during {context}, step {steps}; "
                f"hint: use more loading.increments or a finer mesh.element_size"
            )
        if diag[D.D_BAD_CELL]:
            c = int(diag[D.D_BAD_CELL]) - 1
            raise NumericalFailure(
                f"gas cell {c} collapsed (area <= 0) during {context}, step {steps}; hint: "
                + (
                    "the wall folds through its cell while inflating: try another bubbles[i].base "
                    "(a free base film is the usual cause) or a finer mesh.element_size"
                    if context.startswith("inflation")
                    else "a smaller loading.max_displacement or more loading.increments"
                )
            )

    def penetration_failure(self, diag: np.ndarray, context: str, contact) -> str | None:
        """The diagnostic for a converged state whose deepest contact exceeds
        contact.max_penetration x mesh.element_size, else None."""
        h = self.model.element_size
        depth = float(diag[D.D_PENETRATION])
        if depth <= contact.max_penetration * h:
            return None
        node = int(diag[D.D_PEN_NODE]) - 1
        into = ("the plate", "the symmetry line", "the probe", "the skin", "a membrane")[int(diag[D.D_PEN_KIND])]
        return (
            f"penetration {depth:.3g} m ({depth / h:.2f} x mesh.element_size, limit contact.max_penetration = "
            f"{contact.max_penetration:g}) at node {node} ({self.describe_node(node)}) into {into} during {context}, "
            f"step {int(diag[D.D_STEPS])}; hint: raise contact.penalty_scale (now {contact.penalty_scale:g}) "
            f"or refine mesh.element_size"
        )

    def describe_node(self, node: int) -> str:
        """Where node `node` is, for messages: fingertip or bubble i, and its reference position in mm."""
        m = self.model
        X = m.node_X[node] * 1e3
        where = f"reference position ({X[0]:.2f}, {X[1]:.2f}) mm"
        if node < m.n_finger_nodes:
            return f"fingertip, {where}"
        for i, s in enumerate(m.bubble_node_start):
            if s <= node < s + len(m.bubbles[i].node_X):
                return f"bubble {i}, {where}"
        return where
