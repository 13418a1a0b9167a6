"""The step of another commit against this checkout's, in one process, launches alternated.

    python tools/step_ab.py REV                      # f64, default mesh and 1/4 of its element size
    python tools/step_ab.py REV --precision f32 --rounds 12

This machine's speed drifts by 20-30 % within minutes, and so do separate processes of the two
versions: here both step kernels run on their own models of the same scene in one process, one
launch (~0.3 s of steps) of each in turn (A B, then B A, ...), and the ratio is taken within
each pair. REV's package is exported with `git archive` and imported as `tisim_rev` (the
package imports itself only relatively). Prints ns per element-step of both, the new/old ratio
of each pair and their median, and whether both states are still bitwise the same.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import io
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenes" / "single_bubble.yaml"


def export(rev: str, folder: Path) -> None:
    """REV's tisim/ as folder/tisim_rev."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "tisim"], capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(folder, filter="data")
    (folder / "tisim").rename(folder / "tisim_rev")
    for path in (folder / "tisim_rev").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            absolute = (
                isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("tisim")
            ) or (isinstance(node, ast.Import) and any(a.name.startswith("tisim") for a in node.names))
            if absolute:
                raise SystemExit(
                    f"{rev}: {path.name} imports tisim absolutely; it cannot be loaded beside this checkout"
                )


def launcher(pkg: str):
    """The step launcher of a package version (`kernels.launch`, or `kernels.step` before it)."""
    for module in ("kernels.launch", "kernels.step"):
        try:
            mod = importlib.import_module(f"{pkg}.{module}")
        except ImportError:
            continue
        if hasattr(mod, "launch_advance"):
            return mod.launch_advance
    raise SystemExit(f"{pkg}: no launch_advance")


def setup(pkg: str, h: float, precision: str):
    scene_mod = importlib.import_module(pkg + ".scene")
    model_mod = importlib.import_module(pkg + ".model")
    device_mod = importlib.import_module(pkg + ".device")
    solver_mod = importlib.import_module(pkg + ".solver")
    sets = [f"mesh.element_size={h}", f"solver.precision={precision}", "solver.threads=2"]
    scene = scene_mod.load_scene(SCENE, sets)
    model = model_mod.build_model(scene)
    dev = device_mod.DeviceArrays(model, precision)
    relax = solver_mod.Relaxation(model, dev, scene.solver, solver_mod.configure_device(dev, model, scene))
    relax.reset_motion()
    relax.update_masses()
    return model, dev, relax


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rev", help="the other commit (git revision)")
    ap.add_argument("--precision", default="f64", choices=("f64", "f32"))
    ap.add_argument("--rounds", type=int, default=8, help="pairs of launches per mesh")
    args = ap.parse_args()
    import numpy as np
    import taichi as ti

    with tempfile.TemporaryDirectory() as tmp:
        export(args.rev, Path(tmp))
        sys.path.insert(0, tmp)
        sys.path.insert(0, str(ROOT))
        from tisim.runtime import init_taichi
        from tisim.scene import load_scene

        init_taichi("cpu", args.precision, 2)
        h0 = load_scene(SCENE).mesh.element_size
        launch = {"old": launcher("tisim_rev"), "new": launcher("tisim")}
        for h in (h0, h0 / 4):
            m_old, d_old, _ = setup("tisim_rev", h, args.precision)
            m_new, d_new, relax = setup("tisim", h, args.precision)
            n = max(20, int(3e6 / m_new.n_elems))  # ~0.3 s per launch at 100 ns per element-step
            devs = {"old": d_old, "new": d_new}
            for name in ("old", "new"):  # compile, then a launch that touches the memory
                launch[name](devs[name], n)
                ti.sync()
            ns = {"old": [], "new": []}
            for k in range(args.rounds):
                for name in ("old", "new") if k % 2 == 0 else ("new", "old"):
                    t0 = time.perf_counter()
                    launch[name](devs[name], n)
                    ti.sync()
                    ns[name].append((time.perf_counter() - t0) / n / m_new.n_elems * 1e9)
            ratio = [b / a for a, b in zip(ns["old"], ns["new"])]
            same = np.array_equal(d_old.get("node_u"), d_new.get("node_u"))
            print(f"{m_new.n_elems} elements, {args.precision}, {relax.threads} kernel threads, ns per element-step")
            print(f"  {args.rev}: {' '.join(f'{x:.1f}' for x in ns['old'])}")
            print(f"  checkout: {' '.join(f'{x:.1f}' for x in ns['new'])}")
            print(f"  new/old by pair: {' '.join(f'{r:.3f}' for r in ratio)}; median {statistics.median(ratio):.3f}")
            print(f"  states bitwise the same after {1 + args.rounds} launches each: {same}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
