"""Where the wall time of one `tisim run` goes: timestamps of its phases in one process.

    python tools/run_timeline.py                  # scenes/single_bubble.yaml, warm offline cache
    python tools/run_timeline.py --cold           # with a fresh, empty offline cache
    python tools/run_timeline.py SCENE --set KEY=VALUE ...

Prints the seconds since the start of the process at: tisim's import, Taichi's import,
`init_taichi`, the first launch of each kernel (start and end: its compile, or its load from
the offline cache), the output files, and the end of the command. One run; this machine's
speed drifts, so compare code with alternating runs, not with one timeline each.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

T0 = time.perf_counter()
ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", nargs="?", default=str(ROOT / "scenes" / "single_bubble.yaml"))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene override")
    ap.add_argument("--cold", action="store_true", help="an empty offline cache (the kernels compile)")
    args = ap.parse_args()
    marks: list[tuple[str, float]] = []

    def mark(name: str) -> None:
        marks.append((name, time.perf_counter() - T0))

    with tempfile.TemporaryDirectory() as tmp:
        if args.cold:
            os.environ["TI_OFFLINE_CACHE_FILE_PATH"] = str(Path(tmp) / "cache")  # before taichi is imported
        sys.path.insert(0, str(ROOT))
        import tisim.cli

        mark("tisim.cli imported")
        from tisim import device, quasistatic, result

        mark("taichi and the solver imported")
        init = quasistatic.init_taichi

        def timed_init(*a, **kw):
            mark("init_taichi start")
            out = init(*a, **kw)
            mark("init_taichi end")
            return out

        quasistatic.init_taichi = timed_init
        call, seen = device.DeviceArrays.call, set()

        def timed_call(self, kernel, **extra):
            first = kernel.__name__ not in seen
            if first:
                mark(f"first launch of {kernel.__name__} start")
            out = call(self, kernel, **extra)
            if first:
                seen.add(kernel.__name__)
                mark(f"first launch of {kernel.__name__} end")
            return out

        device.DeviceArrays.call = timed_call
        write = result.Result.write

        def timed_write(self, *a, **kw):
            mark("output files start")
            out = write(self, *a, **kw)
            mark("output files end")
            return out

        result.Result.write = timed_write
        sets = [x for s in args.set for x in ("--set", s)]
        sys.argv = ["tisim", "run", args.scene, "-o", str(Path(tmp) / "out"), "-q", *sets]
        try:
            code = tisim.cli.main()
        finally:
            mark("command end")
            for name, t in marks:
                print(f"{t:8.2f} s  {name}")
    return code


if __name__ == "__main__":
    sys.exit(main())
