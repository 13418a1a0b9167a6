"""Taichi runtime set-up, done by entry points (never at import)."""

from __future__ import annotations

from contextlib import contextmanager

import taichi as ti

_ARCH = {"cpu": "cpu", "gpu": "gpu", "cuda": "cuda", "vulkan": "vulkan", "metal": "metal"}
_current: tuple | None = None


def init_taichi(arch: str = "cpu", precision: str = "f64", threads: int = 2, optimize: bool = True) -> str:
    """Initialise Taichi if the requested settings differ from the running ones.
    Re-initialising discards all Taichi arrays, so results are kept as numpy.
    `optimize` False skips Taichi's own IR optimisations (LLVM still optimises): a cold start
    of the default curve then takes ~11 s instead of ~18 s and its steps run ~10 % slower
    (measured, docs/performance.md); the offline cache keeps both variants apart.
    Returns the arch actually in use (a GPU request falls back to the CPU)."""
    global _current
    key = (arch, precision, threads, optimize)
    if _current != key:
        ti.init(
            arch=getattr(ti, _ARCH[arch]),
            default_fp=ti.f64 if precision == "f64" else ti.f32,
            default_ip=ti.i32,
            cpu_max_num_threads=threads,
            offline_cache=True,
            log_level=ti.ERROR,
            random_seed=0,
            advanced_optimization=optimize,
        )
        _current = key
    return str(ti.lang.impl.current_cfg().arch).split(".")[-1]


@contextmanager
def without_ir_optimisation():
    """Kernels first launched (so compiled) inside the block skip Taichi's IR optimisations,
    as with `optimize` False; the setting is restored after (the offline cache keys kernels
    by it). For kernels launched rarely, where compile time is all they cost."""
    cfg = ti.lang.impl.current_cfg()
    before = cfg.advanced_optimization
    cfg.advanced_optimization = False
    try:
        yield
    finally:
        cfg.advanced_optimization = before
