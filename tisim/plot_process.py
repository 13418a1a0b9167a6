"""Figures drawn by a helper process, so that importing matplotlib and drawing overlap the run.

Importing matplotlib takes ~0.7 s here and a run's figure ~0.2 s more, at the end of a
`tisim run` of ~7 s (warm) or ~20 s (cold offline cache). Taichi compiles on one core and
holds the GIL while it does, so a thread could not overlap it; a process on the other core
can. `tisim run` starts a PlotProcess before the run: the helper imports matplotlib while
the kernels compile, then draws what it is sent while the main process writes its other
files.

    with PlotProcess() as plots:
        ...
        plots.submit(draw_curves, curves, path, title)   # any picklable module-level function
    # left the block: every figure is written, by the helper or, where it failed, here

The helper reads (function, args, kwargs) pickles from its stdin until end of file and runs
each in order; it exits 1 with the failure on its stderr at the first error. It runs in a
session of its own, so a Ctrl-C meant for the run does not stop it, and it ends when the
main process closes its stdin or dies. If it does not start, fails, or a job cannot be sent
to it, close() draws the figures in the main process instead (saying so on stderr), so a
figure is never lost to the helper.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path


class PlotProcess:
    """A helper Python process that runs submitted plot functions (see the module docstring)."""

    def __init__(self):
        self._jobs: list[tuple] = []
        self._closed = False
        self._why = ""  # why the figures are drawn here instead (the helper did not start or failed)
        package_root = str(Path(__file__).resolve().parents[1])  # where `tisim` is importable from
        path = os.pathsep.join(p for p in (package_root, os.environ.get("PYTHONPATH")) if p)
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "tisim.plot_process"],
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                env={**os.environ, "PYTHONPATH": path, "MPLBACKEND": "Agg"},
                start_new_session=True,
            )
        except OSError as exc:
            self._proc, self._why = None, f"it did not start: {exc}"

    def submit(self, func, *args, **kwargs) -> None:
        """Have the helper call func(*args, **kwargs); `func` is pickled by its module and name."""
        self._jobs.append((func, args, kwargs))
        if self._proc is None:
            return
        try:
            pickle.dump((func, args, kwargs), self._proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self._proc.stdin.flush()
        except BrokenPipeError:
            pass  # the helper has stopped: close() says why
        except Exception as exc:  # not picklable: half a job may be in the pipe, so draw them all here
            self._stop()
            self._why = f"{func.__name__} could not be sent: {exc}"

    def close(self) -> None:
        """Wait until the helper has run every submitted function. If it failed, run them here
        (an error then is the figure's own). Once only: later calls do nothing."""
        if self._closed:
            return
        self._closed = True
        if self._proc is not None:
            _, err = self._proc.communicate()
            if self._proc.returncode != 0:
                lines = err.decode(errors="replace").strip().splitlines() or [f"exit code {self._proc.returncode}"]
                self._why = lines[-1]
        if self._why:
            print(f"warning: the figure helper failed ({self._why}); drawing in this process", file=sys.stderr)
            for func, args, kwargs in self._jobs:
                func(*args, **kwargs)

    def kill(self) -> None:
        """Stop the helper, drawing nothing more (the main process is failing anyway)."""
        self._closed = True
        self._stop()

    def _stop(self) -> None:
        if self._proc is not None and self._proc.returncode is None:
            self._proc.kill()
            self._proc.communicate()
        self._proc = None

    def __enter__(self) -> PlotProcess:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.kill()


def _serve() -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401  (the import is what this process is for)

    stdin = sys.stdin.buffer
    while True:
        try:
            func, args, kwargs = pickle.load(stdin)
        except EOFError:
            return 0
        func(*args, **kwargs)


if __name__ == "__main__":
    sys.exit(_serve())
