"""One writer per output folder: `output_lock(folder)` holds `folder/.tisim.lock` for a run's
lifetime (run, sweep, optimize, calibrate, reproduce).

The lock file is created with O_CREAT | O_EXCL, which is atomic on local disks and on NFS v3+,
so it also works where a Dask cluster shares the folder; it holds the holder's host and pid. A
second writer gets a `SceneError` (exit 2) naming the folder and the holder. A lock left by a
dead process on this host is taken over; one from another host is not (its process cannot be
checked from here: remove the file by hand once that run is gone). The lock is re-entrant within
a process (e.g. `tisim reproduce` and the reproduction function it calls), and a folder the lock
created is removed again when the run leaves it empty.
"""

from __future__ import annotations

import os
import socket
from contextlib import contextmanager
from pathlib import Path

from .scene import SceneError

LOCK_NAME = ".tisim.lock"

_held: dict[str, int] = {}  # resolved folder -> nesting depth, in this process


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def _holder(path: Path) -> tuple[str, int] | None:
    try:
        host, pid = path.read_text().split()
        return host, int(pid)
    except (OSError, ValueError):
        return None


@contextmanager
def output_lock(folder):
    folder = Path(folder)
    key = str(folder.resolve())
    if key in _held:
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_NAME
    me = f"{socket.gethostname()} {os.getpid()}"
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _holder(path)
            if holder is None or (holder[0] == socket.gethostname() and not _alive(holder[1])):
                path.unlink(missing_ok=True)  # stale (or unreadable: a writer killed mid-write)
                continue
            raise SceneError(
                f"{folder}: output folder in use by another tisim run (pid {holder[1]} on {holder[0]}); "
                "wait for it to finish or choose another folder with -o"
            ) from None
        with os.fdopen(fd, "w") as fh:
            fh.write(me)
        break
    else:
        raise SceneError(f"{folder}: cannot take the output folder's lock {LOCK_NAME}")
    _held[key] = 1
    try:
        yield
    finally:
        del _held[key]
        if _holder(path) == (socket.gethostname(), os.getpid()):
            path.unlink(missing_ok=True)
        if created:
            try:
                folder.rmdir()  # only if the run left it empty
            except OSError:
                pass


def locks_output(param: str = "outdir"):
    """Decorator: the function holds `output_lock` on its argument `param` while it runs."""
    import functools
    import inspect

    def wrap(func):
        sig = inspect.signature(func)

        @functools.wraps(func)
        def locked(*args, **kwargs):
            folder = sig.bind(*args, **kwargs).arguments.get(param)
            if folder is None:
                return func(*args, **kwargs)
            with output_lock(folder):
                return func(*args, **kwargs)

        return locked

    return wrap
