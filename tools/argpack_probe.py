"""Do the step kernel's arrays fit Taichi argument packs, and what does a launch cost?

A toy kernel touches N ndarrays M times per launch, once with N plain ndarray arguments and once
with the same arrays in P argument packs (`ti.types.argpack` of generic ndarrays), alternating.
Taichi 1.7.4 on x64 refuses kernels with more than 64 argument elements, and a pack counts its
members and itself (docs/performance_tried.md).

    python tools/argpack_probe.py [--arrays 56] [--packs 8] [--inner 1000] [--launches 300]
"""

import argparse
import importlib.util
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--arrays", type=int, default=56)
    ap.add_argument("--packs", type=int, default=8)
    ap.add_argument("--inner", type=int, default=1000, help="loop iterations per launch")
    ap.add_argument("--launches", type=int, default=300)
    args = ap.parse_args()

    import taichi as ti

    ti.init(arch=ti.cpu, default_fp=ti.f64, offline_cache=False)
    names = [f"a{i}" for i in range(args.arrays)]
    per = -(-len(names) // args.packs)
    groups = [names[i : i + per] for i in range(0, len(names), per)]
    packs = [ti.types.argpack(**{n: ti.types.ndarray() for n in g}) for g in groups]
    # Taichi reads a kernel's source from its file: write both kernels to a module
    body_plain = "".join(f"            {n}[0] += 1.0\n" for n in names)
    body_packed = "".join(f"                p{j}.{n}[0] += 1.0\n" for j, g in enumerate(groups) for n in g)
    src = (
        "import taichi as ti\n\nnd = ti.types.ndarray()\n\n\n@ti.kernel\ndef plain("
        + ", ".join(f"{n}: nd" for n in names)
        + ", m: ti.i32):\n    for _ in range(1):\n        for s in range(m):\n"
        + body_plain
        + "\n\ndef make(packs):\n    @ti.kernel\n    def packed("
        + ", ".join(f"p{j}: packs[{j}]" for j in range(len(groups)))
        + ", m: ti.i32):\n        for _ in range(1):\n            for s in range(m):\n"
        + body_packed
        + "\n    return packed\n"
    )
    path = Path(tempfile.mkdtemp()) / "argpack_kernels.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("argpack_kernels", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    packed = mod.make(packs)
    arrs = {n: ti.ndarray(ti.f64, 4) for n in names}
    plain_args = [arrs[n] for n in names]
    pack_args = [P(**{n: arrs[n] for n in g}) for P, g in zip(packs, groups)]
    runs = {"plain": lambda: mod.plain(*plain_args, args.inner), "packed": lambda: packed(*pack_args, args.inner)}
    for f in runs.values():
        try:
            f()  # compile
        except Exception as exc:  # the argument-element limit shows here
            print(f"{args.arrays} arrays in {len(groups)} packs: {type(exc).__name__}: {str(exc).strip()}")
            return
    for _ in range(2):
        for label, f in runs.items():
            t = time.perf_counter()
            for _ in range(args.launches):
                f()
            print(f"{label}: {(time.perf_counter() - t) / args.launches * 1e6:.0f} us per launch")


if __name__ == "__main__":
    main()
