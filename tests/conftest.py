"""Shared fixtures: Taichi initialised once per session, and a harness that drives
the production kernels on hand-built models (blocks, annuli, loose bubbles)."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tisim.device import DeviceArrays
from tisim.kernels import diag as D
from tisim.model import SolidPart, assemble
from tisim.runtime import init_taichi
from tisim.scene import load_scene
from tisim.solver import Relaxation, configure_device, residual

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"

# A rigid 8 mm probe pressed 1.5 mm into one dome (membrane and gas only: ~0.3 s a run): the cheap
# scene of the calibration and sensitivity tests.
PROBE_SCENE = """
fingertip: null
probe: {radius: 8.0e-3, center_x: 0.0}
symmetry: half
bubbles:
  - {shape: dome, width: 10.0e-3, height: 3.5e-3, center_x: 0.0, base: seams,
     membrane: {thickness: 0.3e-3, material: {model: mooney_rivlin, c10: 0.1e6, c01: 3.8e6}}}
gas: {initial_pressure_ratio: 0.0}
mesh: {element_size: 0.8e-3}
loading: {max_displacement: 1.5e-3, increments: 3}
"""


# The kernels the default suite launches, (kernel, variant bits, laws mask, precision): compiled
# into the offline cache before the tests start (`tisim.precompile`), side by side in two short
# processes, so that the test processes and the pools and clusters they start load them (~0.5 s)
# instead of each compiling them (5-9 s each on an empty cache: the cache is written only when a
# process ends). A key missing here only costs time; the session warns of it (`_kernel_list_check`).
SUITE_KERNELS = [
    *[("advance", v, 3, "f64") for v in (0, 1, 4, 12)],  # the fingertip (Mooney-Rivlin + linear)
    *[("advance", v, 1, "f64") for v in (0, 1, 4, 12)],  # Mooney-Rivlin blocks
    *[("advance", v, 0, "f64") for v in (0, 2, 4, 6)],  # cells alone, probe scenes
    ("advance", 0, 2, "f64"),  # linear blocks
    ("advance", 0, 4, "f64"),  # Ogden blocks
    ("advance", 0, 3, "f32"),
    *[("stiffness_bound", None, laws, "f64") for laws in (0, 1, 2, 3, 4)],
    ("stiffness_bound", None, 3, "f32"),
]


@pytest.hookimpl(trylast=True)  # after the terminal reporter is set up
def pytest_configure(config):
    """Precompile SUITE_KERNELS in the main process before any test process starts, when the whole
    suite runs (no paths, no -k) and TISIM_TEST_PRECOMPILE is not 0; a no-op where the offline
    cache already holds them from these sources (`tisim.precompile`'s marker)."""
    whole = config.args == list(config.getini("testpaths")) and not config.option.keyword
    if hasattr(config, "workerinput") or not whole or os.environ.get("TISIM_TEST_PRECOMPILE", "1") == "0":
        return
    from tisim.precompile import KernelKey, precompile, precompiled

    keys = [KernelKey(*k) for k in SUITE_KERNELS]
    if precompiled(keys):
        return
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:  # a pause of up to a minute on an empty cache: say what it is
        reporter.write_line(f"tisim: compiling the suite's {len(SUITE_KERNELS)} kernels into the offline cache (once)")
    try:
        precompile(keys, jobs=2)
    except RuntimeError as e:  # the tests compile what they need themselves, and show what fails
        config.issue_config_time_warning(pytest.PytestWarning(str(e)), stacklevel=2)


@pytest.fixture(scope="session", autouse=True)
def _kernel_list_check():
    """At the end of a test process: a warning naming the kernels it launched that SUITE_KERNELS
    lacks (so they compiled here, not ahead)."""
    yield
    from tisim.kernels.launch import LAUNCHED

    missing = sorted(LAUNCHED - set(SUITE_KERNELS), key=str)
    if missing:
        import warnings

        warnings.warn(f"kernels launched but not in conftest.SUITE_KERNELS: {missing}", stacklevel=1)


def pytest_collection_modifyitems(items):
    """Tests marked `taichi_reinit` (other precision, threads or optimisation: init_taichi starts a
    new Taichi program, whose kernels compile again) run after the others, in their order: their
    module's remaining tests would otherwise compile their kernels once more (~1.5 s a variant)."""
    items.sort(key=lambda item: item.get_closest_marker("taichi_reinit") is not None)


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    init_taichi("cpu", "f64", 2)


@pytest.fixture(scope="session")
def workers():
    """One pool of two worker processes, shared by the tests that run cases in workers
    (calibrations, the reproduction, sweeps): each worker starts Taichi and loads its kernels
    once instead of once per test (~2 s a worker and variant). The tests that use it are in the
    xdist group "pool", so that the session has one such pool, not one per test process."""
    from tisim.sweep import Workers

    with Workers(2) as pool:
        yield pool


@pytest.fixture(scope="session")
def dask_cluster():
    """One Dask LocalCluster (2 worker processes, 1 thread each) for the tests that run on a
    cluster, all in the xdist group "cluster" (one test process): its workers start Taichi and
    load the kernels once."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        yield c


def tisim_cli(*argv, cwd=None) -> subprocess.CompletedProcess:
    """`tisim ARGV` in this test process (tisim.cli.main, stdout and stderr captured, exit code as
    returncode): the command line without a new interpreter, Taichi start and kernel load (~3 s of
    CPU a call). The tests of the process itself (`python -m tisim`, signals, a terminal) spawn one."""
    from tisim.cli import main

    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main([str(a) for a in argv])
            except SystemExit as exc:  # argparse: usage errors, --help
                rc = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(argv, rc, out.getvalue(), err.getvalue())


def solid_part(X, quads, materials, layer=None, fixed=None, group=None, surface=None, closed=True):
    n = len(X)
    return SolidPart(
        node_X=np.asarray(X, float),
        elem_nodes=np.asarray(quads),
        elem_layer=np.zeros(len(quads), int) if layer is None else layer,
        materials=tuple(materials),
        node_fixed=np.zeros((n, 2), bool) if fixed is None else fixed,
        node_group=np.zeros(n, int) if group is None else group,
        surface_nodes=np.zeros(0, int) if surface is None else np.asarray(surface),
        surface_closed=closed,
        bone_nodes=np.flatnonzero(group == D.GROUP_BONE) if group is not None else np.zeros(0, int),
        elem_depth=np.zeros(len(quads)),
    )


class Harness:
    """Production kernels on a given model: forces, energies and relaxation."""

    def __init__(self, model, scene=None, precision="f64"):
        self.model = model
        self.scene = scene or load_scene({"fingertip": None, "mesh": {"element_size": model.element_size}})
        init_taichi("cpu", precision, self.scene.solver.threads)
        self.dev = DeviceArrays(model, precision)
        self.force_floor = configure_device(self.dev, model, self.scene)
        self.relax = Relaxation(model, self.dev, self.scene.solver, self.force_floor)

    def set_u(self, u):
        self.dev.put("node_u", np.asarray(u, float))

    def residual(self, u):
        """r = f_ext - f_int (N/m per node) and the diag array at displacement u."""
        res = residual(self.dev, u)
        return res.node_r, res.diag

    def potential(self, u) -> float:
        return residual(self.dev, u).potential

    def solve(self, u_start, context="test"):
        self.set_u(u_start)
        stats = self.relax.solve(context)
        return stats, self.dev.get("node_u")


def fd_gradient(h: Harness, u: np.ndarray, dofs, eps: float) -> np.ndarray:
    """Central finite differences of the total potential for the given (node, dir) dofs."""
    g = []
    for node, k in dofs:
        up, um = u.copy(), u.copy()
        up[node, k] += eps
        um[node, k] -= eps
        g.append((h.potential(up) - h.potential(um)) / (2 * eps))
    return np.array(g)


@pytest.fixture
def harness_factory():
    return Harness


def block_model(X, quads, materials, h, **kw):
    return assemble(solid_part(X, quads, materials, **kw), [], element_size=h)


# The pillow: the vibration scene's cell alone (no seams, no wall bending) squeezed between the
# plate and a held flat indenter (a probe of radius 1 m), shaken at 25 Hz; its closed-form gas
# spring is `pillow_stiffness` (tests/test_vibration.py derives it).
PILLOW = [
    "fingertip=null",
    "probe={radius: 1.0, center_x: 0.0}",
    "bubbles.0.base=free",
    "bubbles.0.membrane.bending=false",
    "mesh.element_size=0.25e-3",
    "loading.increments=4",
    "vibration.preload.value=2.5e-3",
    "vibration.bone.condition=fixed",
    "vibration.excitation.type=sine",
    "vibration.excitation.frequency=25",
    "vibration.damping.prony=[]",
]


def preload_tangent(overrides, d0: float) -> float:
    """dF/dd (N/m^2) of the quasi-static curve of vibration_single.yaml (with `overrides`) at the
    preload displacement d0: central difference over the increments next to it (11 increments
    to d0 + 0.1 mm). The heavy-bone tests' spring."""
    import tisim

    curve = ["loading.type=quasi_static", f"loading.max_displacement={d0 + 0.1e-3}", "loading.increments=11"]
    qs = tisim.simulate(load_scene(SCENES / "vibration_single.yaml", list(overrides) + curve))
    d, f = qs.displacement, qs.force
    i = int(np.argmin(np.abs(d - d0)))
    return float((f[i + 1] - f[i - 1]) / (d[i + 1] - d[i - 1]))


def pillow_stiffness(shaker) -> tuple[float, float]:
    """(k = gamma p_abs w^2 / V + pi p / 2 in N/m^2, the flat contact's force p w in N/m) of a
    prepared pillow: w from the wall's mid-line length L = 2 w + pi h, h the cell's height."""
    import math

    m, dev, gas = shaker.model, shaker.dev, shaker.scene.gas
    x = m.node_X + dev.get("node_u")
    seg = m.seg_nodes
    L = 2.0 * np.sum(np.linalg.norm(x[seg[:, 1]] - x[seg[:, 0]], axis=1))  # half model
    y = x[m.bubble_nodes(0), 1]
    h = y.max() - y.min()
    p = dev.get("cell_pressure")[0]
    V = dev.get("cell_area")[0] * m.cell_report_factor[0]
    w = 0.5 * (L - math.pi * h)
    return gas.gamma * (p + gas.atmospheric_pressure) * w * w / V + 0.5 * math.pi * p, p * w
