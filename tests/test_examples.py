"""The examples under examples/ run as documented (coarse settings)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_sweep_in_python_example(tmp_path):
    out = tmp_path / "sweep"
    p = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "sweep_in_python.py"), "--coarse", "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    assert (out / "example_stiffness.png").stat().st_size > 0
    assert (out / "sweep.csv").read_text().count("\n") == 7  # header + 2 x 3 cases
    assert p.stdout.count(" N/m^2") == 6
