"""The report's figures drawn in worker processes (railvib.report.render): the same
files as drawn in this process, a figure's error raised here, an error or Ctrl-C of
the caller stopping the workers at once, and no process left behind."""

import multiprocessing
import sys
import time

import numpy as np
import pytest

from railvib import plots
from railvib.report import render

forked = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers are forked on Linux only")


def _line(n: int):
    def make():
        fig = plots.new_figure((4.0, 3.0))
        fig.subplots(1, 1).plot(np.arange(10.0), np.arange(10.0) ** (1 + n / 10), label=f"curve {n}")
        fig.axes[0].legend()
        return fig
    return make


def _failing():
    raise ValueError("a figure that cannot be drawn")


def _sleeping():
    time.sleep(30.0)


def _children_left(within: float = 5.0) -> list:
    """The worker processes still alive ``within`` seconds from now (a killed worker
    is reaped by the pool's stop, but on a loaded machine its exit can lag)."""
    deadline = time.monotonic() + within
    while multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.05)
    return multiprocessing.active_children()


def _jobs(n: int) -> list:
    return [render.FigureJob(f"f{i}.png", f"figure {i}", _line(i), weight=float(i % 3)) for i in range(n)]


@forked
def test_workers_write_the_same_files_as_this_process(tmp_path):
    jobs = _jobs(5)
    for workers, folder in ((1, tmp_path / "here"), (2, tmp_path / "workers")):
        folder.mkdir()
        with render.rendering(jobs, folder, dpi=80, workers=workers):
            pass
    for job in jobs:
        assert (tmp_path / "here" / job.name).read_bytes() == (tmp_path / "workers" / job.name).read_bytes()
    assert _children_left() == []


@forked
def test_a_figures_error_is_raised_here_and_no_worker_is_left(tmp_path):
    jobs = _jobs(3) + [render.FigureJob("bad.png", "bad", _failing)]
    with pytest.raises(ValueError, match="cannot be drawn"):
        with render.rendering(jobs, tmp_path, dpi=80, workers=2):
            pass
    assert _children_left() == []
    assert render._JOBS == []  # the next rendering may start


@forked
@pytest.mark.parametrize("error", [KeyboardInterrupt, OSError])
def test_an_error_of_the_caller_stops_the_workers_at_once(tmp_path, error):
    jobs = [render.FigureJob("slow.png", "slow", _sleeping), render.FigureJob("slow2.png", "slow", _sleeping)]
    t0 = time.perf_counter()
    with pytest.raises(error):
        with render.rendering(jobs, tmp_path, dpi=80, workers=2):
            raise error("the caller failed while the figures were drawn")
    assert time.perf_counter() - t0 < 10.0  # not the 30 s of the figures
    assert _children_left() == []


def test_worker_count_is_checked_and_bounded():
    assert render.worker_count(1, 7) == 1
    assert render.worker_count(8, 3) == (3 if sys.platform.startswith("linux") else 1)
    assert render.worker_count(None, 0) == 1
    for bad in (0, -1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="workers"):
            render.worker_count(bad, 4)
