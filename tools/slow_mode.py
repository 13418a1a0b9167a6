"""What the dynamic relaxation converges slowly: the error field late in one increment.

    python tools/slow_mode.py [--increment 7] [--set KEY=VALUE ...] [-o docs/performance/slow_mode.png]

Runs scenes/single_bubble.yaml up to the given increment, then relaxes that increment
for a fixed number of steps (well past convergence), keeping the displacements every
100 steps. The last state stands in for the exact solution; for earlier snapshots the
script prints how much of the remaining error lies in the fingertip and which fraction
of it bilinear functions on a coarse grid over the fingertip can represent, and plots the
error field (docs/performance.md, "Why the relaxation needs ...").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def coarse_basis(X: np.ndarray, n_nodes: int, free: np.ndarray, cell: float) -> np.ndarray:
    """Bilinear hat functions on a grid of `cell` (m) over the points X (the fingertip's first
    nodes), one column per grid node and direction, restricted to the free dofs: (2 n_nodes, k)."""
    lo, hi = X.min(0) - 1e-9, X.max(0) + 1e-9
    n = np.maximum(np.ceil((hi - lo) / cell).astype(int), 1)
    fx, fy = ((X - lo) / ((hi - lo) / n)).T
    cols = []
    for a in range(n[0] + 1):
        for b in range(n[1] + 1):
            w = np.clip(1 - np.abs(fx - a), 0, None) * np.clip(1 - np.abs(fy - b), 0, None)
            for d in range(2):
                col = np.zeros(2 * n_nodes)
                col[2 * np.arange(len(X)) + d] = w
                col *= free
                if np.abs(col).max() > 1e-3:
                    cols.append(col)
    return np.array(cols).T


def converged_run(overrides: list[str], n_increments: int):
    """scenes/single_bubble.yaml (with `overrides`) inflated, placed and relaxed through its first
    `n_increments` increments (0 = the touching state), f64 on one thread: (scene, model, device
    arrays, QuasiStaticRun), the state that of the last of them."""
    from tisim.device import DeviceArrays
    from tisim.model import build_model
    from tisim.quasistatic import QuasiStaticRun
    from tisim.runtime import init_taichi
    from tisim.scene import load_scene

    scene = load_scene(ROOT / "scenes" / "single_bubble.yaml", overrides)
    init_taichi("cpu", "f64", 1)
    m = build_model(scene)
    dev = DeviceArrays(m, "f64")
    run = QuasiStaticRun(scene, m, dev, None)
    run.inflate()
    run.place()
    dd = scene.loading.max_displacement / scene.loading.increments
    run.reached = [(0.0, dev.get("node_u"))]
    for k in range(n_increments):
        stats, _ = run.reach(k * dd, f"increment {k}", 0)
        if stats is None:
            raise SystemExit(f"increment {k} failed: {run.failure}")
    return scene, m, dev, run


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--increment", type=int, default=7)
    ap.add_argument("--steps", type=int, default=12000, help="steps of the reference relaxation")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene override, repeatable")
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "performance" / "slow_mode.png"))
    args = ap.parse_args(argv)
    if args.steps < 2200:
        ap.error(f"--steps: expected >= 2200 (the snapshot at step 2,100 needs a later reference), got {args.steps}")

    from tisim.kernels import launch as L

    scene, m, dev, run = converged_run(args.set, args.increment)
    dd = scene.loading.max_displacement / scene.loading.increments
    run._start_from(args.increment * dd)
    run.relax.reset_motion()
    run.relax.update_masses()
    snaps = []
    for _ in range(args.steps // 100):
        L.launch_advance(dev, 100)
        snaps.append(dev.get("node_u"))
    exact = snaps[-1]
    nf = m.n_finger_nodes
    free = ~m.node_fixed.ravel()
    bases = {cell: coarse_basis(m.node_X[:nf], m.n_nodes, free, cell) for cell in (4e-3, 2e-3, 1e-3)}
    shown = [k for k in (20, 40) if k < len(snaps) - 1]
    for k in shown:
        e = exact - snaps[k]
        share = np.linalg.norm(e[:nf]) ** 2 / np.linalg.norm(e) ** 2
        line = (
            f"step {100 * (k + 1)}: |error| {np.linalg.norm(e):.3e} m, {100 * share:.1f} % (squared) in the fingertip"
        )
        for cell, P in bases.items():
            c = np.linalg.lstsq(P, e.ravel(), rcond=None)[0]
            kept = 1 - np.linalg.norm(e.ravel() - P @ c) / np.linalg.norm(e)
            line += f"; {cell * 1e3:g} mm grid ({P.shape[1]} functions) represents {100 * kept:.0f} %"
        print(line)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(shown), figsize=(6 * len(shown), 5.5))
    for ax, k in zip(np.atleast_1d(axes), shown):
        e = exact - snaps[k]
        x = (m.node_X + exact) * 1e3
        ax.quiver(x[:, 0], x[:, 1], e[:, 0], e[:, 1], np.linalg.norm(e, axis=1))
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(
            f"increment {args.increment}: error left at step {100 * (k + 1)}" + "".join(f"\n{o}" for o in args.set)
        )
    fig.tight_layout()
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=80)
    print(f"-> {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
