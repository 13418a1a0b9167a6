"""One writer per output folder (`tisim/outlock.py`): a second run, sweep, optimize, calibrate or
reproduce into a folder in use gets exit 2 naming the holder; a dead holder's lock is taken over."""

import os
import socket
import subprocess
import sys
import time

import pytest

from conftest import SCENES, tisim_cli
from tisim.outlock import LOCK_NAME, output_lock
from tisim.scene import SceneError

HOLD = (
    "import sys, time; from tisim.outlock import output_lock\n"
    "with output_lock(sys.argv[1]):\n    print('held', flush=True); time.sleep(60)\n"
)


@pytest.fixture
def held(tmp_path):
    """A folder whose lock another process holds (for up to a minute)."""
    folder = tmp_path / "busy"
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    yield folder, proc.pid
    proc.kill()
    proc.wait()


@pytest.mark.parametrize(
    "command",
    [
        ["run", str(SCENES / "single_bubble.yaml"), "--force"],
        ["sweep", str(SCENES / "single_bubble.yaml"), "--param", "gas.initial_pressure_ratio=0,0.3"],
        ["optimize", str(SCENES / "single_bubble.yaml"), "--range", "0,0.5"],
        ["reproduce", "--quick"],
    ],
    ids=["run", "sweep", "optimize", "reproduce"],
)
def test_a_second_writer_gets_exit_2_naming_the_holder(held, command):
    folder, pid = held
    p = tisim_cli(*command, "-o", folder)
    assert p.returncode == 2, p.stderr
    assert f"{folder}: output folder in use by another tisim run (pid {pid} on {socket.gethostname()})" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    assert sorted(x.name for x in folder.iterdir()) == [LOCK_NAME]  # nothing else written


def test_a_dead_holders_lock_is_taken_over(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    folder = tmp_path / "stale"
    folder.mkdir()
    (folder / LOCK_NAME).write_text(f"{socket.gethostname()} {dead.pid}")
    with output_lock(folder):
        assert (folder / LOCK_NAME).read_text() == f"{socket.gethostname()} {os.getpid()}"
    assert not (folder / LOCK_NAME).exists()


def test_a_lock_from_another_host_is_not_taken_over(tmp_path):
    folder = tmp_path / "shared"
    folder.mkdir()
    (folder / LOCK_NAME).write_text("some-other-node 12345")
    with pytest.raises(SceneError, match=r"in use by another tisim run \(pid 12345 on some-other-node\)"):
        with output_lock(folder):
            pass


def test_the_lock_is_reentrant_and_leaves_no_trace(tmp_path):
    folder = tmp_path / "new"
    with output_lock(folder):
        with output_lock(folder):  # e.g. tisim reproduce and the function it calls
            assert (folder / LOCK_NAME).exists()
        assert (folder / LOCK_NAME).exists()
    assert not folder.exists()  # created by the lock and left empty: removed
    t0 = time.perf_counter()
    with output_lock(tmp_path / "kept"):
        (tmp_path / "kept" / "result.txt").write_text("x")
    assert (tmp_path / "kept" / "result.txt").exists() and not (tmp_path / "kept" / LOCK_NAME).exists()
    assert time.perf_counter() - t0 < 1.0
