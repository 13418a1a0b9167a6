"""Taichi runtime set-up, done by entry points (never at import)."""

from __future__ import annotations

import ast
import gc
import os
import weakref
from contextlib import contextmanager

import numpy as np
import taichi as ti

_ARCH = {"cpu": "cpu", "gpu": "gpu", "cuda": "cuda", "vulkan": "vulkan", "metal": "metal"}
_current: tuple | None = None
_array_owners: weakref.WeakSet = weakref.WeakSet()


def register_array_owner(owner) -> None:
    """`owner.release()` drops the Taichi arrays it holds; init_taichi calls it before it
    re-initialises Taichi. Why: a Taichi 1.7.4 ndarray whose Python object outlives its program
    is freed through the next one, by a pointer into the freed program, which frees that
    program's live array if the address was reused, and a program object kept past re-init
    crashes when it is destroyed (both measured: wrong data in new arrays, 'argument not found'
    at a launch, a segmentation fault in CI)."""
    _array_owners.add(owner)


def _release_taichi_arrays() -> None:
    for owner in list(_array_owners):
        owner.release()
    gc.collect()  # ndarrays in unreachable cycles die now, under their own program


def init_taichi(arch: str = "cpu", precision: str = "f64", threads: int = 2, optimize: bool = True) -> str:
    """Initialise Taichi if the requested settings differ from the running ones.
    Re-initialising discards all Taichi arrays (registered owners release theirs first, see
    `register_array_owner`), so results are kept as numpy.
    `optimize` False skips Taichi's own IR optimisations (LLVM still optimises): a cold start
    of the default curve then takes ~11 s instead of ~18 s and its steps run ~10 % slower
    (measured, docs/performance.md); the offline cache keeps both variants apart.
    Returns the arch actually in use (a GPU request falls back to the CPU)."""
    global _current
    key = (arch, precision, threads, optimize)
    _build_single_comparisons_directly()
    _short_source_positions()
    _source_read_once()
    if _current != key:
        _release_taichi_arrays()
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


_COMPARE = {
    ast.Eq: lambda a, b: a == b,
    ast.NotEq: lambda a, b: a != b,
    ast.Lt: lambda a, b: a < b,
    ast.LtE: lambda a, b: a <= b,
    ast.Gt: lambda a, b: a > b,
    ast.GtE: lambda a, b: a >= b,
}


def _build_single_comparisons_directly() -> None:
    """Taichi 1.7.4's frontend builds every comparison `a < b` in a kernel as `True and (a < b)`
    (the first link of a chain a < b < c), which it lowers to a branch and a local that only its
    first CFG pass folds away; the step kernel's IR then has ~170 such branches until then, and
    its compile takes ~13 % longer (docs/performance.md). This builds a single comparison as
    the comparison itself, cast to u1 as Taichi does; chains, `in` and comparisons in static
    scope go to Taichi's own builder. The value is the same (True and x is x): results are
    bitwise unchanged. Only for the pinned Taichi version, whose builder this mirrors; applied
    once, by init_taichi."""
    from taichi.lang.ast import ast_transformer as at

    builder = at.ASTTransformer
    if ti.__version__ != (1, 7, 4) or getattr(builder.build_Compare, "tisim_direct", False):
        return
    taichi_build = builder.build_Compare

    def build_compare(ctx, node):
        op = _COMPARE.get(type(node.ops[0])) if len(node.ops) == 1 else None
        if op is None or ctx.is_in_static_scope():
            return taichi_build(ctx, node)
        at.build_stmt(ctx, node.left)
        at.build_stmts(ctx, node.comparators)
        value = op(node.left.ptr, node.comparators[0].ptr)
        if not isinstance(value, (bool, np.bool_)):
            value = ti.lang.ops.cast(value, ti.u1)
        node.ptr = value
        return value

    build_compare.tisim_direct = True
    build_compare.taichi_build = taichi_build
    builder.build_Compare = staticmethod(build_compare)


def _short_source_positions() -> None:
    """Taichi 1.7.4's frontend formats, for every AST node it visits, the node's source line
    with a ^^^ marker under it (textwrap, line by line) and hangs it on the IR as debug info:
    half of the step kernel's Python AST transform (~1 s of every run, warm or cold: measured
    1.75 -> 0.77 s) and long strings carried through the C++ passes. This keeps the file, line
    and function of each node, so Taichi's compile errors still point at the line, without
    quoting it; TISIM_TAICHI_SOURCE_QUOTES=1 keeps Taichi's quotes. Only for the pinned Taichi
    version; applied once, by init_taichi."""
    from taichi.lang.ast import ast_transformer_utils as atu

    context = atu.ASTTransformerContext
    if ti.__version__ != (1, 7, 4) or os.environ.get("TISIM_TAICHI_SOURCE_QUOTES") == "1":
        return
    if getattr(context.get_pos_info, "tisim_short", False):
        return

    def get_pos_info(self, node):
        return f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'

    get_pos_info.tisim_short = True
    context.get_pos_info = get_pos_info


def _source_read_once() -> None:
    """Taichi 1.7.4's frontend reads a function's source again at every call site it inlines
    (inspect's tokenizer, then textwrap on every line): the step kernel inlines ~300 calls, ~0.4 s
    of every process's first launch, warm offline cache or not. This reads each function's
    source once per process and parses a fresh tree from it at every call site, as Taichi does
    (the transform annotates the tree's nodes). Only for the pinned Taichi version, whose
    `_get_tree_and_ctx` this mirrors; applied once, by init_taichi."""
    import ast as _ast
    import textwrap

    from taichi.lang import kernel_impl as ki

    if ti.__version__ != (1, 7, 4) or getattr(ki._get_tree_and_ctx, "tisim_cached", False):
        return
    sources: dict = {}

    def get_tree_and_ctx(
        self, excluded_parameters=(), is_kernel=True, arg_features=None, args=None, ast_builder=None,
        is_real_function=False,
    ):  # fmt: skip
        cached = sources.get(self.func)
        if cached is None:
            file = ki.getsourcefile(self.func)
            src, start_lineno = ki.getsourcelines(self.func)
            src = [textwrap.fill(line, tabsize=4, width=9999) for line in src]
            cached = sources[self.func] = (file, src, start_lineno, textwrap.dedent("\n".join(src)))
        file, src, start_lineno, text = cached
        tree = _ast.parse(text)
        tree.body[0].decorator_list = []
        global_vars = ki._get_global_vars(self.func)
        if is_kernel or is_real_function:
            for i in self.template_slot_locations:  # template parameters into the globals
                global_vars[self.arguments[i].name] = args[i]
        return tree, ki.ASTTransformerContext(
            excluded_parameters=excluded_parameters,
            is_kernel=is_kernel,
            func=self,
            arg_features=arg_features,
            global_vars=global_vars,
            argument_data=args,
            src=list(src),
            start_lineno=start_lineno,
            file=file,
            ast_builder=ast_builder,
            is_real_function=is_real_function,
        )

    get_tree_and_ctx.tisim_cached = True
    ki._get_tree_and_ctx = get_tree_and_ctx
