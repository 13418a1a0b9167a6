"""Build a scene in Python, sweep two parameters, plot the secant stiffness.

    python examples/sweep_in_python.py [--coarse] [-o out/example_sweep]

The scene is the shipped single bubble with its wall thickness and inflation pressure
swept (2 x 3 cases, run in parallel processes); the plot shows the secant stiffness
F(d_max) / d_max against the pressure, one line per thickness. `--coarse` (used in CI)
takes a 1 mm mesh and 1 mm of travel so that it runs in about a minute.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import tisim
from tisim.scene import parse_yaml


ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--coarse", action="store_true", help="coarse mesh and short travel (CI)")
    ap.add_argument("-o", "--outdir", default="out/example_sweep")
    args = ap.parse_args(argv)

    # a scene is a plain dict: start from a shipped file and change what the study needs
    # (parse_yaml reads 1e-3-style numbers as floats, as scene files do; yaml.safe_load would not)
    scene = parse_yaml((ROOT / "scenes" / "single_bubble.yaml").read_text())
    scene["name"] = "example"
    if args.coarse:
        scene["mesh"]["element_size"] = 1.0e-3
        scene["loading"].update(max_displacement=1.0e-3, increments=2)
    tisim.load_scene(scene)  # validates now: a bad key fails before any case runs

    params = [
        ("bubbles.0.membrane.thickness", ["0.2e-3", "0.3e-3"]),
        ("gas.initial_pressure_ratio", ["0", "0.3", "0.7"]),
    ]
    res = tisim.run_sweep(scene, params, args.outdir, jobs=2)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5), dpi=120)
    for t in params[0][1]:
        cases = [c for c in res.cases if dict(c.case.params)["bubbles.0.membrane.thickness"] == t]
        x = [float(dict(c.case.params)["gas.initial_pressure_ratio"]) for c in cases]
        y = [c.summary["secant_stiffness_N_per_m2"] for c in cases]
        ax.plot(x, y, "o-", label=f"wall {float(t) * 1e3:g} mm")
    ax.set_xlabel("dp0 / p_at")
    ax.set_ylabel("secant stiffness [N/m$^2$]")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(args.outdir) / "example_stiffness.png"
    fig.savefig(path)
    for c in res.cases:
        print(c.case.name, f"{c.summary['secant_stiffness_N_per_m2']:.4g} N/m^2")
    print(f"-> {path}")
    return path


if __name__ == "__main__":
    main()
