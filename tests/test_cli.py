"""`tisim run` end to end: outputs, exit codes, overrides. A subprocess (`python -m tisim`) where
the process is the point (the entry point, --version, a terminal); the rest in process."""

import csv
import json
import subprocess
import sys

from conftest import SCENES, tisim_cli


COARSE_RUN = [
    "--set",
    "mesh.element_size=1e-3",
    "--set",
    "loading.increments=2",
    "--set",
    "loading.max_displacement=1e-3",
]


def tisim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "tisim", *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def test_run_writes_history_summary_and_plot(tmp_path):
    out = tmp_path / "out"
    p = tisim(
        "run",
        str(SCENES / "single_bubble.yaml"),
        "-o",
        str(out),
        *COARSE_RUN,
        "--set",
        "gas.initial_pressure_ratio=0.5",
    )
    assert p.returncode == 0, p.stderr
    with open(out / "history.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3
    for col in (
        "displacement_m",
        "force_N_per_m",
        "pressure_Pa_0",
        "area_m2_0",
        "max_volumetric_strain",
        "penetration_m",
        "steps",
    ):
        assert col in rows[0]
    s = json.loads((out / "summary.json").read_text())
    for key in (
        "force_at_max_displacement_N_per_m",
        "secant_stiffness_N_per_m2",
        "initial_pressure_ratio",
        "max_volumetric_strain_soft_tissue",
        "converged",
        "total_steps",
        "wall_time_s",
    ):
        assert key in s
    assert s["initial_pressure_ratio"] == 0.5 and s["converged"] is True
    assert {"initial_area_m2", "inflated_area_m2", "final_pressure_Pa"} <= set(s["cells"][0])
    assert (out / "force_displacement.png").stat().st_size > 1000
    assert not list(out.glob(".*tmp*"))


def test_bad_input_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("gas: {gamma: 0.9}\n")
    p = tisim_cli("run", bad, "-o", tmp_path / "never")
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(bad) in lines[0] and "gas.gamma" in lines[0]
    assert not (tmp_path / "never").exists()


def test_not_converged_exits_3_and_keeps_history(tmp_path):
    out = tmp_path / "out"
    p = tisim_cli(
        "run",
        str(SCENES / "bare_finger.yaml"),
        "-o",
        str(out),
        "--set",
        "mesh.element_size=1e-3",
        "--set",
        "loading.increments=6",
        "--set",
        "solver.max_steps=200",
    )
    assert p.returncode == 3
    s = json.loads((out / "summary.json").read_text())
    assert s["converged"] is False and "did not converge" in s["failure"]


def test_version_and_help():
    assert tisim("--version").stdout.startswith("tisim ")
    h = tisim("run", "--help").stdout
    assert "--set" in h and "exit codes" in h


def test_study_commands_reject_bad_arguments_with_one_line_and_exit_2(tmp_path):
    scene = str(SCENES / "single_bubble.yaml")
    for args, expect in (
        (("sweep", scene, "--param", "gas.initial_pressure_ratio"), "expected dotted.key=v1,v2"),
        (("sweep", scene, "--param", "gas.initial_pressure_ratio=0,-1"), "gas.initial_pressure_ratio"),
        (("optimize", scene, "--range", "0.8"), "expected LO,HI"),
        (("optimize", scene, "--range", "0.8,0"), "expected lo < hi"),
        (("optimize", scene, "--stiffness", "tangent"), "needs --at-force"),
        (("optimize", scene, "--increments", "3", "--set", "contact.friction=0.3"), "contact.friction is 0.3"),
        (("reproduce", "--scenes", str(tmp_path)), "expected a folder with single_bubble.yaml"),
    ):
        p = tisim_cli(*args, "-o", tmp_path / "out", cwd=tmp_path)
        assert p.returncode == 2, (args, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and expect in lines[0], (args, p.stderr)
    assert not (tmp_path / "out").exists()


def test_progress_bar_on_a_terminal_only_and_verbose_history(tmp_path):
    """stderr a terminal: a tqdm bar ('%|') with the increments; a pipe: no bar. -v logs the
    check history of every increment (header and 'converged after')."""
    import os
    import select

    master, slave = os.openpty()
    cmd = [sys.executable, "-m", "tisim", "run", str(SCENES / "single_bubble.yaml"), "-o", str(tmp_path / "a")]
    p = subprocess.Popen(cmd + COARSE_RUN, stdout=subprocess.PIPE, stderr=slave, text=True)
    chunks = []
    while p.poll() is None or select.select([master], [], [], 0.1)[0]:
        if select.select([master], [], [], 0.1)[0]:
            try:
                chunks.append(os.read(master, 65536).decode(errors="replace"))
            except OSError:
                break
    os.close(slave)
    os.close(master)
    assert p.returncode == 0
    assert "%|" in "".join(chunks) and "increment" in "".join(chunks)
    q = tisim("run", str(SCENES / "single_bubble.yaml"), "-o", str(tmp_path / "b"), "-v", *COARSE_RUN)
    assert q.returncode == 0
    assert "%|" not in q.stderr
    assert "increment 1/2 (d = 0.5 mm): converged after" in q.stderr and "imbalance" in q.stderr


def _strict_load(path):
    """json.loads that refuses NaN / Infinity (as jq, JavaScript and most parsers do)."""

    def refuse(token):
        raise ValueError(f"{path}: non-standard JSON token {token}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_an_undefined_stiffness_is_null_in_summary_json_and_not_nan_on_the_console(tmp_path):
    """With loading.max_displacement 0 the secant and tangent stiffness are undefined: strict JSON
    has null for them (a NaN token would break jq and JavaScript), the console says undefined."""
    out = tmp_path / "out"
    p = tisim_cli(
        "run",
        str(SCENES / "single_bubble.yaml"),
        "-o",
        str(out),
        "--set",
        "mesh.element_size=1.5e-3",
        "--set",
        "loading.increments=2",
        "--set",
        "loading.max_displacement=0",
    )
    assert p.returncode == 0, p.stderr
    s = _strict_load(out / "summary.json")
    assert s["secant_stiffness_N_per_m2"] is None and s["tangent_stiffness_at_max_N_per_m2"] is None
    assert "nan" not in p.stdout.lower() and "secant stiffness undefined," in p.stdout  # no unit after it
    assert "= -0 " not in p.stdout  # the force at d = 0 (a negative zero) prints as 0
    assert "RuntimeWarning" not in p.stderr
