"""The step kernel on several threads (`kernels.step`): the threads split each step's elements,
slaves and nodes and meet at barriers. Checked here: the barrier orders memory between the
threads, two threads give the one-thread state to round-off (forces bitwise), a launch whose
threads cannot meet ends with a diagnostic instead of hanging, and the host turns that into
a NumericalFailure."""

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import taichi as ti

from barrier_probe import run_probe
from conftest import SCENES, Harness
from tisim.kernels import diag as D
from tisim.kernels import launch as L
from tisim.kernels import params as P
from tisim.model import build_model
from tisim.scene import load_scene
from tisim.solver import NumericalFailure, check_threads

# under pytest-xdist all of the module on one worker: the module's pair of harnesses, built once
pytestmark = pytest.mark.xdist_group("threads")


def test_barrier_orders_the_threads_memory():
    """2 threads, 2,000 rounds of write-own-half, barrier, read-all: no stale value, the
    counters back at 0 after the launch and no lost thread."""
    assert ti.lang.impl.current_cfg().cpu_max_num_threads >= 2  # the session's runtime (conftest)
    wrong, ip, diag = run_probe(2, 2000)
    assert wrong.tolist() == [0, 0]
    assert ip[P.I_BARRIER] == ip[P.I_BARRIER_OUT] == 0
    assert diag[D.D_THREADS_LOST] == 0.0


def test_threads_that_cannot_meet_end_with_a_diagnostic():
    """Two kernel threads on a one-thread Taichi pool run one after the other: the first waits
    SPIN_LIMIT rounds at its barrier (lowered here), then the launch goes on without barriers and flags
    D_THREADS_LOST (in a fresh process: its runtime has one thread)."""
    script = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        import taichi as ti
        from barrier_probe import run_probe
        from tisim.kernels import diag as D
        from tisim.kernels import parallel as T
        T.SPIN_LIMIT = 1 << 22  # read when the probe compiles: the same code, seconds less waiting
        ti.init(arch=ti.cpu, cpu_max_num_threads=1, offline_cache=False, log_level=ti.ERROR)
        wrong, ip, diag = run_probe(2, 1, n=64)
        print(int(diag[D.D_THREADS_LOST]))
        """
    )
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.strip().splitlines()[-1] == "1"


def test_host_raises_on_a_lost_thread_and_resets_the_flag():
    class Dev:
        iparams = np.zeros(P.N_IPARAMS, np.int32)
        arrays = {}

        def set_params(self):
            self.uploaded = True

        def put(self, name, value):
            self.arrays[name] = value

    dev = Dev()
    dev.iparams[P.I_THREADS] = 2
    diag = np.zeros(D.DIAG_SIZE)
    check_threads(dev, diag)  # nothing lost: nothing done
    assert not hasattr(dev, "uploaded")
    diag[D.D_THREADS_LOST] = 1.0
    with pytest.raises(NumericalFailure, match="2 threads did not run at once"):
        check_threads(dev, diag)
    assert dev.uploaded and dev.arrays["diag"][D.D_THREADS_LOST] == 0.0


@pytest.fixture(scope="module")
def pair():
    """Two harnesses on the single-bubble model (1.2 mm elements), one and two kernel threads,
    both from the same perturbed state with the relaxation's masses."""
    scene = load_scene(SCENES / "single_bubble.yaml", ["mesh.element_size=1.2e-3"])
    model = build_model(scene)
    u = np.random.default_rng(3).normal(scale=2e-5, size=(model.n_nodes, 2)) * ~model.node_fixed
    out = []
    for threads in (1, 2):
        h = Harness(model, scene)
        h.dev.set_params(THREADS=threads)
        h.set_u(u)
        h.relax.reset_motion()
        h.relax.update_masses()
        out.append(h)
    return out, u


def test_two_threads_give_the_same_forces_bitwise(pair):
    (one, two), u = pair
    r1, d1 = one.residual(u)
    r2, d2 = two.residual(u)
    assert np.abs(r1).max() > 0.0
    np.testing.assert_array_equal(r2, r1)  # gathered per node: no sum depends on the threads
    for k in (D.D_SE, D.D_REF2, D.D_CONTACT_E, D.D_GAS_E):
        assert d2[k] == pytest.approx(d1[k], rel=1e-12, abs=0.0)


def test_two_threads_follow_the_one_thread_relaxation_to_round_off(pair):
    """300 steps of the relaxation (adaptive damping, contact, gas, coarse modes): the state
    and the step's sums of both agree to 1e-10 relative."""
    (one, two), u = pair
    for h in (one, two):
        h.set_u(u)
        h.relax.reset_motion()
        h.relax.update_masses()
        L.launch_advance(h.dev, 300)
    d1, d2 = one.dev.get("diag"), two.dev.get("diag")
    assert d1[D.D_STEPS] == d2[D.D_STEPS] == 300.0
    assert d1[D.D_THREADS_LOST] == d2[D.D_THREADS_LOST] == 0.0
    u1, u2 = one.dev.get("node_u"), two.dev.get("node_u")
    assert np.abs(u1 - u).max() > 1e-7  # it moved
    np.testing.assert_allclose(u2, u1, rtol=0, atol=1e-10 * np.abs(u1).max())
    for k in (D.D_RES2, D.D_KE, D.D_KE_MID, D.D_SE, D.D_DAMP, *range(D.D_REACT, D.D_REACT + 8)):
        assert d2[k] == pytest.approx(d1[k], rel=1e-8, abs=1e-14 * max(abs(d1[k]), 1.0)), k
