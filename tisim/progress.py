"""Progress for long commands: a tqdm bar with ETA on a terminal, plain lines otherwise.

The bar goes to stderr and only when stderr is a TTY (so logs and pipes get clean
lines); `quiet` silences both. Lines printed through `say` do not break the bar.
"""

from __future__ import annotations

import sys


class Progress:
    """A progress bar of `total` steps (a tqdm bar on a terminal, nothing otherwise) plus `say` for
    status lines; a context manager that closes the bar on exit."""

    def __init__(self, total: int | None, desc: str, quiet: bool = False, unit: str = "step"):
        self.quiet = quiet
        self.bar = None
        if not quiet and sys.stderr.isatty():
            import shutil

            from tqdm import tqdm

            # a terminal that reports no size (a fresh pty) would get a hidden bar of width 0
            size = shutil.get_terminal_size()
            self.bar = tqdm(
                total=total, desc=desc, unit=unit, file=sys.stderr, ncols=size.columns, nrows=size.lines, leave=False
            )

    def say(self, msg: str) -> None:
        """Print one line to stdout without breaking the bar (nothing when quiet)."""
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.write(msg, file=sys.stdout)
        else:
            print(msg, flush=True)

    def step(self, n: int = 1) -> None:
        """Advance the bar by `n` steps."""
        if self.bar is not None:
            self.bar.update(n)

    def close(self) -> None:
        """Remove the bar from the terminal; safe to call more than once."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
