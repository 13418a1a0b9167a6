"""Compile kernels into Taichi's offline cache ahead of the runs that need them, in parallel.

Why: Taichi 1.7.4 writes a process's newly compiled kernels to the offline cache only when the
process ends (`ti.reset` or exit; measured: no cache file while the process lives). Long-lived
processes (pool and Dask workers, a test session's workers) that need the same kernel on an
empty cache therefore each compile it (5-9 s each for the step kernel), and a SIGKILLed one
never shares what it compiled. `precompile` compiles a list of kernels in short-lived child
processes, `jobs` side by side, which exit and so write the cache; later processes load each
kernel from it (~0.5 s) instead of compiling it.

A kernel is named by `KernelKey`; its compiled code depends only on the key (the template
arguments and the arrays' dtypes and dimensions), not on the model it is launched on, so the
children launch each kernel for zero steps on the arrays of a small model.

    python -m tisim.precompile advance:0:3:f64 stiffness_bound:-:3:f64   # compile these here
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class KernelKey:
    """One compiled kernel: `kernel` ('advance' or 'stiffness_bound'), its `variant` bits
    (`kernels.variant`; None for stiffness_bound), its `laws` mask (`kernels.solid.law_mask`) and
    the run's precision ('f64' or 'f32')."""

    kernel: str
    variant: int | None
    laws: int
    precision: str = "f64"

    def text(self) -> str:
        return f"{self.kernel}:{'-' if self.variant is None else self.variant}:{self.laws}:{self.precision}"

    @staticmethod
    def parse(text: str) -> KernelKey:
        kernel, variant, laws, precision = text.split(":")
        if kernel not in ("advance", "stiffness_bound") or precision not in ("f64", "f32"):
            raise ValueError(f"kernel key {text!r}: expected advance|stiffness_bound:VARIANT|-:LAWS:f64|f32")
        return KernelKey(kernel, None if variant == "-" else int(variant), int(laws), precision)


def _cache_dir() -> Path:
    """Taichi's offline cache folder (TI_OFFLINE_CACHE_FILE_PATH overrides its default)."""
    from taichi.lang import impl

    return Path(os.environ.get("TI_OFFLINE_CACHE_FILE_PATH") or impl.default_cfg().offline_cache_file_path)


def _marker(keys: list[KernelKey]) -> Path:
    """The file that says these keys were compiled into the cache from this tisim's sources and
    this Taichi (it goes when the cache folder goes)."""
    import taichi

    digest = hashlib.sha256(f"{taichi.__version__} {[k.text() for k in keys]}".encode())
    for path in sorted(Path(__file__).parent.rglob("*.py")):
        digest.update(path.read_bytes())
    return _cache_dir() / f"tisim-precompiled-{digest.hexdigest()[:32]}"


def _sorted(keys: list[KernelKey]) -> list[KernelKey]:
    return sorted(set(keys), key=lambda k: (k.precision, k.kernel, k.laws, k.variant or 0))


def precompiled(keys: list[KernelKey]) -> bool:
    """Whether the cache's marker says `keys` were compiled into it from these sources."""
    return _marker(_sorted(keys)).exists()


def precompile(keys: list[KernelKey], jobs: int = 2, timeout: float = 900.0) -> bool:
    """Compile `keys` into the offline cache in `jobs` child processes (keys dealt out in turn,
    one precision per child at a time); returns when all have exited: True, or False at once
    where a marker in the cache says the same keys were compiled from the same sources (loading
    them to find out would cost ~0.6 s a kernel). A child that fails raises RuntimeError with its
    last line of output: nothing is wrong with the cache then, the kernels compile again where
    they are needed."""
    if precompiled(keys):
        return False
    keys = _sorted(keys)
    shares = [keys[j::jobs] for j in range(max(1, min(jobs, len(keys))))]
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "tisim.precompile", *[k.text() for k in share]],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        for share in shares
        if share
    ]
    for p in procs:
        out, _ = p.communicate(timeout=timeout)
        if p.returncode != 0:
            last = (out.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"precompile: a child exited with {p.returncode}: {last}")
    _marker(keys).touch()
    return True


def _compile_here(keys: list[KernelKey]) -> None:
    """Launch each kernel of `keys` for zero steps in this process (so it compiles), precision by
    precision; the cache is written when Taichi re-initialises or the process exits."""
    from .device import DeviceArrays
    from .kernels import entry
    from .model import build_model
    from .runtime import init_taichi
    from .scene import load_scene

    scene = load_scene({"mesh": {"element_size": 1.75e-3}})  # a small model: its arrays' shapes do not matter
    for precision in sorted({k.precision for k in keys}):
        init_taichi("cpu", precision, scene.solver.threads, scene.solver.kernel_optimization)
        dev = DeviceArrays(build_model(scene), precision)  # iparams zero: the launches loop over nothing
        for k in keys:
            if k.precision != precision:
                continue
            if k.kernel == "advance":
                dev.call(entry.advance, n_steps=0, variant=k.variant, laws=k.laws)
            else:
                dev.call(entry.stiffness_bound, laws=k.laws)
        dev.release()


if __name__ == "__main__":
    _compile_here([KernelKey.parse(a) for a in sys.argv[1:]])
