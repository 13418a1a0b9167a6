"""What the CPU runs for the step kernel: its instruction mix, loop by loop.

    python tools/kernel_asm.py                 # the relaxation's step kernel, f64
    python tools/kernel_asm.py --precision f32
    python tools/kernel_asm.py --keep DIR      # also keep the LLVM IR and the assembly in DIR

Compiles the step kernel `advance` once (scenes/single_bubble.yaml, a fresh empty offline
cache) with Taichi's `print_kernel_llvm_ir_optimized`, which writes the optimised LLVM IR
that Taichi hands to its JIT, and turns that IR into x86 assembly with LLVM's `llc` for
the host CPU (`-mcpu=native`, `-fp-contract=fast`: Taichi's fast math lets the JIT fuse
multiply-adds). `llc` is not Taichi's JIT (another LLVM version, its own defaults), so the
code is close to, not the same as, what runs; the counts are for reading the code, not
for timing. Without `llc` on the PATH (Debian: `apt install llvm`) only the IR counts are
printed.

Printed:
- from the IR: the kernel's vector and scalar floating-point operations, its stores, and
  its loads of ndarray data pointers from the kernel's argument buffer. Taichi loads an
  ndarray's data pointer for every access, and nothing tells LLVM that the arrays do not
  overlap that buffer, so after each store the next access loads the pointer again and
  LLVM cannot merge neighbouring scalar stores into one vector store;
- from the assembly: the loops (by header, as `llc` annotates them), largest first, each
  with its inner loops, and their instructions by kind: floating-point arithmetic (fused multiply-adds apart),
  vector moves and shuffles, loads and stores of spilled registers (stack), integer and
  address arithmetic, branches. Counts are of the code, not of executed instructions.
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FMA = ("vfmadd", "vfmsub", "vfnmadd", "vfnmsub")
FP_ARITH = re.compile(r"^v(add|sub|mul|div|sqrt|max|min)[ps][sd]$")
VECTOR_MOVE = re.compile(r"^v(mov|broadcast|insert|extract|perm|unpck|shuf|blend|xor|and|or|p[a-z]+|cmp|cvt)")


def _child(precision: str) -> None:
    """Compile `advance` with the IR printout on, in the current folder, and exit."""
    import taichi as ti

    init = ti.init
    ti.init = lambda *a, **kw: init(*a, **{**kw, "print_kernel_llvm_ir_optimized": True, "offline_cache": False})
    sys.path.insert(0, str(ROOT))
    from tisim import device
    from tisim.quasistatic import simulate
    from tisim.scene import load_scene

    launch = device.DeviceArrays.call

    def first(self, kernel, **extra):
        out = launch(self, kernel, **extra)
        if kernel.__name__ == "advance":
            sys.stdout.flush()
            os._exit(0)
        return out

    device.DeviceArrays.call = first
    over = ["loading.increments=1", "loading.max_displacement=0.1e-3", f"solver.precision={precision}"]
    simulate(load_scene(ROOT / "scenes" / "single_bubble.yaml", over))
    raise SystemExit("the run ended before the step kernel was launched")


def ir_counts(text: str) -> dict[str, int]:
    """Floating-point operations, stores and ndarray pointer loads of one LLVM IR module."""
    ops = re.findall(r"= (fadd|fsub|fmul|fdiv|fneg)\b[^<\n]*?(<\d+ x (?:double|float)>|double|float)", text)
    return {
        "vector fp operations": sum(1 for _, t in ops if t.startswith("<")),
        "scalar fp operations": sum(1 for _, t in ops if not t.startswith("<")),
        "vector stores": len(re.findall(r"^\s*store <\d+ x", text, re.M)),
        "scalar stores": len(re.findall(r"^\s*store (?:double|float|i32|i64|i8) ", text, re.M)),
        "ndarray pointer loads": len(
            re.findall(r"= load (?:double|float|i32|i64|i8)\*, (?:double|float|i32|i64|i8)\*\*", text)
        ),
    }


def _kind(line: str) -> str:
    op = line.split()[0]
    if op.startswith(("vmov", "vbroadcast")) and "(%rsp)" in line:
        return "spill (stack)"
    if op.startswith(FMA):
        return "fp fma"
    if FP_ARITH.match(op):
        return "fp arith"
    if VECTOR_MOVE.match(op):
        return "vector move"
    if op.startswith("j") or op.startswith(("cmp", "test")):
        return "branch"
    return "integer"


KINDS = ("fp fma", "fp arith", "vector move", "spill (stack)", "integer", "branch")


def loops(asm: str) -> list[tuple[str, int, collections.Counter]]:
    """(header, depth, instruction kinds) of every loop, its inner loops included, from the
    loop comments llc writes under each block's label: a loop header names its parent
    loops, any other block the innermost loop it is in."""
    parent: dict[str, str | None] = {}
    depth: dict[str, int] = {}
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    placed = []  # (innermost loop, kind) of each instruction
    innermost = None
    for line in asm.splitlines():
        label = re.match(r"^\.?L?(\w+):", line)
        if label:
            name, innermost, chain = label.group(1), None, []
            continue
        stripped = line.strip()
        if re.match(r"^# %bb\.\d+:", line):  # a block without a label: its loop comment on the line
            innermost, chain = None, []
        if stripped.startswith("#"):
            if m := re.search(r"Parent Loop (\S+) Depth=(\d+)", stripped):
                chain.append(m.group(1))
            elif m := re.search(r"This (?:Inner )?Loop Header: Depth=(\d+)", stripped):
                innermost, depth[name] = name, int(m.group(1))
                parent[name] = chain[-1] if chain else None
            elif m := re.search(r"in Loop: Header=(\S+) Depth=(\d+)", stripped):
                innermost = m.group(1)
            continue
        if line.startswith("\t") and not line.startswith("\t.") and stripped:
            placed.append((innermost, _kind(stripped)))
    for h, kind in placed:  # after the pass: a loop's blocks may come before its header
        while h is not None:
            counts[h][kind] += 1
            h = parent.get(h)
    return sorted(((h, depth.get(h, 0), c) for h, c in counts.items()), key=lambda x: -sum(x[2].values()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--precision", choices=("f64", "f32"), default="f64")
    ap.add_argument("--keep", type=Path, help="folder for the LLVM IR (.ll) and the assembly (.s)")
    ap.add_argument("--loops", type=int, default=8, help="how many loops to list (largest first)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        _child(args.precision)
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "TI_OFFLINE_CACHE_FILE_PATH": str(Path(tmp) / "cache")}
        cmd = [sys.executable, str(Path(__file__).resolve()), "--child", "--precision", args.precision]
        run = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True)
        found = sorted(Path(tmp).glob("taichi_kernel_cpu_llvm_ir_optimized_*.ll"))
        modules = [p for p in found if "define void @advance_" in p.read_text()]
        if run.returncode != 0 or not modules:
            print(run.stdout[-2000:] + run.stderr[-2000:])
            print("no optimised IR of the step kernel `advance` was written")
            return 1
        ir_path = modules[-1]
        text = ir_path.read_text()
        print(f"step kernel `advance` ({args.precision}), optimised LLVM IR, {text.count(chr(10))} lines:")
        for key, value in ir_counts(text).items():
            print(f"  {value:6d}  {key}")
        if args.keep:
            args.keep.mkdir(parents=True, exist_ok=True)
            shutil.copy(ir_path, args.keep / "advance.ll")
        llc = shutil.which("llc")
        if llc is None:
            print("llc not found on the PATH (Debian: apt install llvm): no assembly")
            return 0
        asm_path = Path(tmp) / "advance.s"
        flags = ["-O3", "-mcpu=native", "-fp-contract=fast"]
        subprocess.run([llc, *flags, str(ir_path), "-o", str(asm_path)], check=True)
        asm = asm_path.read_text()
        if args.keep:
            shutil.copy(asm_path, args.keep / "advance.s")
        about = subprocess.run([llc, "--version"], capture_output=True, text=True).stdout
        version = next((x.strip() for x in about.splitlines() if "version" in x), "llc")
        print(f"assembly by {version} ({' '.join(flags)}), loops largest first, instructions by kind:")
        print(f"  {'header':>10} depth {'total':>6} " + " ".join(f"{k:>13}" for k in KINDS) + "   fp share")
        for h, d, c in loops(asm)[: args.loops]:
            n = sum(c.values())
            share = (c["fp fma"] + c["fp arith"]) / n
            print(f"  {h:>10} {d:5d} {n:6d} " + " ".join(f"{c[k]:13d}" for k in KINDS) + f"   {share:8.0%}")
        print("(the solid element blocks: the loop with the most fp fma below the outer one; the outer one,")
        print(" depth 1, is a thread's loop over the launch's steps and holds all the others)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
