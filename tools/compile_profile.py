"""Kernel compile time on an empty offline cache: per kernel, per Taichi pass, and what a
function's code costs of it.

    python tools/compile_profile.py                           # first launch of each kernel
    python tools/compile_profile.py --stub solid_forces       # with that function emptied
    python tools/compile_profile.py --passes                  # Taichi's time per IR pass
    python tools/compile_profile.py --ir                      # the step kernel's IR size, pass by pass

Runs one increment (0.1 mm) of scenes/single_bubble.yaml on one thread with a fresh,
empty offline cache, and prints the seconds of each kernel's first launch (its compile;
the launch itself is milliseconds). `--stub NAME` replaces a kernel function of
tisim.kernels (KERNEL_MODULES) by an empty one before compiling: a
diagnostic of how much of the compile that function's code is; the run's numbers are
then meaningless. Only functions whose result the caller does not use can be emptied
(solid_forces, contact_search, contact_forces, membrane_forces, _mode_residuals, ...).

`--ir` counts the step kernel's IR instead of timing it: statements, global pointer
statements, branches and loops after each of Taichi's passes that changed them, and which
functions the final IR's statements and global pointers come from. The counts do not drift
with the machine, as times here do, and Taichi's CFG passes cost about (CFG nodes + loads) x
(global pointers) (docs/performance.md): a deterministic proxy for the compile time of a change.
"""

from __future__ import annotations

import argparse
import collections
import importlib
import inspect
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KERNEL_MODULES = ("step", "forces", "relaxation", "true_dynamics", "update", "bound", "solid", "contact", "membrane")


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


_STMT = re.compile(r"\s*(<[^>]*> )?\$\d+")
_CONTROL = re.compile(r"\s*\$\d+ : (if|for|while)")
_WHERE = re.compile(r'\s*File ".*", line \d+, in (\w+):')


def _ir_counts(lines) -> tuple[collections.Counter, collections.Counter]:
    """Statement counts of one printed kernel IR, and statements and global pointers per Taichi
    function (keys (name, "statements") and (name, "pointers"), from the source location Taichi
    prints under each statement)."""
    total, per_func, pending = collections.Counter(), collections.Counter(), None
    for line in lines:
        if _STMT.match(line):
            pointer = "external_ptr" in line or "global ptr" in line
            total["statements"] += 1
            total["global pointers"] += pointer
            total["branches and loops"] += bool(_CONTROL.match(line))
            total["loads"] += " load " in line
            pending = pointer
        elif pending is not None and (m := _WHERE.match(line)):
            per_func[m.group(1), "statements"] += 1
            per_func[m.group(1), "pointers"] += pending
            pending = None
    return total, per_func


def ir_report(stub: list[str]) -> int:
    """Run the compile with Taichi's print_ir in a child process and count the step kernel's IR
    after each pass (streamed: the printout is a few hundred MB)."""
    cmd = [sys.executable, __file__, "--ir-child"] + [a for n in stub for a in ("--stub", n)]
    child = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, errors="replace")
    seen, dump, final_funcs = [], None, None
    for line in child.stdout:
        line = line.rstrip("\n")
        if line == "kernel {":
            dump = []
        elif dump is not None and line == "}":
            if any("in advance:" in x or "in advance_threads:" in x for x in dump[:400]):  # its body
                total, final_funcs = _ir_counts(dump)
                if not seen or total != seen[-1][1]:
                    seen.append((len(seen), total))
            dump = None
        elif dump is not None:
            dump.append(line)
    if child.wait() != 0 or not seen:
        print("the child run failed or printed no IR of `advance`")
        return 1
    keys = ("statements", "global pointers", "branches and loops", "loads")
    print("step kernel `advance`, its IR after each pass that changed these counts:")
    print("  " + " | ".join(keys))
    for _, total in seen:
        print("  " + " | ".join(f"{total[k]:>{len(k)}d}" for k in keys))
    print("final IR, statements and global pointers by function (top 20 by statements):")
    names = sorted({n for n, _ in final_funcs}, key=lambda n: -final_funcs[n, "statements"])
    for name in names[:20]:
        print(f"  {final_funcs[name, 'statements']:6d} {final_funcs[name, 'pointers']:5d}  {name}")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stub", action="append", default=[], metavar="NAME", help="empty this kernel function")
    ap.add_argument("--passes", action="store_true", help="print Taichi's scoped profiler (time per IR pass)")
    ap.add_argument("--ir", action="store_true", help="count the step kernel's IR pass by pass instead of timing")
    ap.add_argument("--ir-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.ir:
        return ir_report(args.stub)
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["TI_OFFLINE_CACHE_FILE_PATH"] = str(Path(tmp) / "cache")  # before taichi is imported
        sys.path.insert(0, str(ROOT))
        from tisim import device
        from tisim.quasistatic import simulate
        from tisim.scene import load_scene

        if args.stub:
            _stub(args.stub, Path(tmp))
        if args.ir_child:
            import taichi as ti

            init = ti.init
            ti.init = lambda *a, **kw: init(*a, **{**kw, "print_ir": True})
        first_launch: dict[str, float] = {}
        launch = device.DeviceArrays.call

        def timed(self, kernel, **extra):
            t0 = time.perf_counter()
            out = launch(self, kernel, **extra)
            if args.ir_child and kernel.__name__ == "advance":
                sys.stdout.flush()
                os._exit(0)  # its IR is printed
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
