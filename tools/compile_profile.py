"""Kernel compile time on an empty offline cache: per kernel, per Taichi pass, and what a
function's code costs of it.

    python tools/compile_profile.py                           # first launch of each kernel
    python tools/compile_profile.py --stub solid_forces       # with that function emptied
    python tools/compile_profile.py --passes                  # Taichi's time per IR pass

Runs one increment (0.1 mm) of scenes/single_bubble.yaml on one thread with a fresh,
empty offline cache, and prints the seconds of each kernel's first launch (its compile;
the launch itself is milliseconds). `--stub NAME` replaces a kernel function of
tisim.kernels (step, solid, contact, membrane) by an empty one before compiling: a
diagnostic of how much of the compile that function's code is; the run's numbers are
then meaningless. Only functions whose result the caller does not use can be emptied
(solid_forces, contact_search, contact_forces, membrane_forces, _mode_residuals, ...).
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KERNEL_MODULES = ("step", "solid", "contact", "membrane")


def _stub(names: list[str], folder: Path) -> None:
    """Replace each of `names` in every kernel module that holds it by an empty Taichi function of
    the same signature (written to `folder`: Taichi compiles functions from their source file)."""
    mods = [importlib.import_module(f"tisim.kernels.{m}") for m in KERNEL_MODULES]
    lines = ["import taichi as ti"]
    for name in names:
        owner = next((m for m in mods if hasattr(m, name)), None)
        if owner is None:
            raise SystemExit(f"--stub {name}: no such function in tisim.kernels.{{{','.join(KERNEL_MODULES)}}}")
        params = inspect.signature(getattr(owner, name).func.func).parameters  # ti.func wraps it twice
        typed = {n: p.annotation is not inspect.Parameter.empty for n, p in params.items()}
        args = [n + (": ti.template()" if t else "") for n, t in typed.items()]
        lines += ["", "", "@ti.func", f"def {name}({', '.join(args)}):", "    pass"]
    (folder / "tisim_stubs.py").write_text("\n".join(lines) + "\n")
    sys.path.insert(0, str(folder))
    stubs = importlib.import_module("tisim_stubs")
    for name in names:
        for m in mods:
            if hasattr(m, name):
                setattr(m, name, getattr(stubs, name))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stub", action="append", default=[], metavar="NAME", help="empty this kernel function")
    ap.add_argument("--passes", action="store_true", help="print Taichi's scoped profiler (time per IR pass)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["TI_OFFLINE_CACHE_FILE_PATH"] = str(Path(tmp) / "cache")  # before taichi is imported
        sys.path.insert(0, str(ROOT))
        from tisim import device
        from tisim.quasistatic import simulate
        from tisim.scene import load_scene

        if args.stub:
            _stub(args.stub, Path(tmp))
        first_launch: dict[str, float] = {}
        launch = device.DeviceArrays.call

        def timed(self, kernel, **extra):
            t0 = time.perf_counter()
            out = launch(self, kernel, **extra)
            variant = ", ".join(f"{k}={v}" for k, v in extra.items() if k != "n_steps")
            first_launch.setdefault(f"{kernel.__name__}({variant})", time.perf_counter() - t0)
            return out

        device.DeviceArrays.call = timed
        over = ["solver.threads=1", "loading.increments=1", "loading.max_displacement=0.1e-3"]
        if args.stub:
            over.append("solver.max_steps=100")  # the emptied model need not converge
        t0 = time.perf_counter()
        try:
            simulate(load_scene(ROOT / "scenes" / "single_bubble.yaml", over))
        except Exception as exc:  # an emptied model may fail numerically; the compile is done by then
            print(f"(run stopped: {type(exc).__name__})")
        total = time.perf_counter() - t0
        print(f"stubbed: {', '.join(args.stub) or 'nothing'}; run {total:.2f} s; first launch of each kernel:")
        for name, seconds in sorted(first_launch.items(), key=lambda kv: -kv[1]):
            if seconds >= 0.05:
                print(f"  {seconds:7.2f} s  {name}")
        if args.passes:
            import taichi as ti

            ti.profiler.print_scoped_profiler_info()
    return 0


if __name__ == "__main__":
    sys.exit(main())
