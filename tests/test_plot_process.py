"""The figure helper process (`tisim.plot_process`): it draws what the main process would,
byte for byte; a figure it fails to draw is drawn by the main process instead; an error in
the main process stops it without drawing."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from tisim.plot_process import PlotProcess
from tisim.result import draw_curves

CURVES = [(np.linspace(0, 3, 7), np.linspace(0, 3, 7) ** 2 * 11.0, "dp0/p_at = 0.3"), ([0, 1, 2], [0, 5, 30], "b")]


def only_outside(main_pid: int, path: str) -> None:
    """Fails in the helper, writes `path` in the main process."""
    if os.getpid() != main_pid:
        raise RuntimeError("refused in the helper")
    Path(path).write_text("drawn by the main process")


def test_the_helper_draws_the_same_png_as_the_main_process(tmp_path):
    draw_curves(CURVES, tmp_path / "here.png", "title")
    with PlotProcess() as plots:
        plots.submit(draw_curves, CURVES, tmp_path / "there.png", "title")
        plots.submit(draw_curves, CURVES[:1], tmp_path / "one.png")
    assert (tmp_path / "there.png").read_bytes() == (tmp_path / "here.png").read_bytes()
    assert (tmp_path / "one.png").stat().st_size > 1000


def test_a_figure_the_helper_fails_is_drawn_by_the_main_process(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).parent))  # the helper imports this module
    with PlotProcess() as plots:
        plots.submit(only_outside, os.getpid(), str(tmp_path / "f.txt"))
    assert (tmp_path / "f.txt").read_text() == "drawn by the main process"
    assert "figure helper failed (RuntimeError: refused in the helper)" in capsys.readouterr().err


def test_without_a_helper_or_with_a_job_it_cannot_take_the_main_process_draws(tmp_path, monkeypatch, capsys):
    with PlotProcess() as plots:  # a job that cannot be pickled: a lambda
        plots.submit(draw_curves, CURVES, tmp_path / "a.png", "title", **{})
        plots.submit(draw_curves, [(c[0], c[1], c[2]) for c in CURVES], tmp_path / "b.png", title=lambda: 0)
    assert "draw_curves could not be sent" in capsys.readouterr().err
    assert (tmp_path / "a.png").exists() and (tmp_path / "b.png").exists()
    monkeypatch.setattr("sys.executable", str(tmp_path / "no-python"))
    with PlotProcess() as plots:
        plots.submit(draw_curves, CURVES, tmp_path / "c.png", "title")
    assert "it did not start" in capsys.readouterr().err
    assert (tmp_path / "c.png").read_bytes() == (tmp_path / "a.png").read_bytes()


def test_an_error_in_the_main_process_stops_the_helper_without_drawing(tmp_path):
    t0 = time.perf_counter()
    with pytest.raises(ZeroDivisionError):
        with PlotProcess() as plots:
            proc = plots._proc
            plots.submit(time.sleep, 30.0)  # would hold the helper for 30 s
            plots.submit(draw_curves, CURVES, tmp_path / "never.png")
            raise ZeroDivisionError("the run failed")
    assert proc.returncode is not None and time.perf_counter() - t0 < 20.0
    assert not (tmp_path / "never.png").exists()


def test_figures_drawn_from_several_threads_at_once(tmp_path):
    """`tisim reproduce` draws its two configurations' search figures from two threads; pyplot
    and matplotlib's mathtext parser are not thread-safe (a ParseException on the $^2$ of the
    stiffness label was seen), so every drawing function holds one lock (`result.draws_figure`)."""
    from concurrent.futures import ThreadPoolExecutor

    d = np.linspace(0.0, 3.0, 7)

    def draw(k):
        for j in range(4):
            draw_curves([(d, (k + 1) * d**2, f"F$^2$ {k}")], tmp_path / f"c{k}_{j}.png", title=r"N/m$^2$ $\alpha$")

    with ThreadPoolExecutor(6) as pool:
        list(pool.map(draw, range(6)))
    assert len(list(tmp_path.glob("c*.png"))) == 24
