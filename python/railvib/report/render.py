"""Drawing the report's figures into PNG files, on every core.

The figures of a report are independent of each other: :func:`rendering` draws a
list of :class:`FigureJob` (file name, caption, a function that makes the figure)
while the caller writes the other files.  On Linux the figures are made and
saved in forked worker processes, one per core (a forked worker starts at once
and already holds the run and the imported matplotlib; nothing is sent to it but
the index of a job, and nothing comes back but success or the figure's error);
elsewhere, with ``workers=1`` or a single figure, they are drawn one after the
other in this process.  An error in a figure is raised in this process; Ctrl-C
or an error of the caller stops the workers at once
(:func:`railvib.run._stoppable_pool`).
"""

from __future__ import annotations

import contextlib
import gc
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from railvib import plots

__all__ = ["FigureJob", "rendering", "render_serially"]


@dataclass(frozen=True)
class FigureJob:
    """One figure of the report: its file ``name`` (a PNG in the report folder), its
    ``caption`` in the report, and ``make``, a function of no arguments returning the
    :class:`matplotlib.figure.Figure` (called where the figure is drawn); ``weight``, its
    drawing time relative to a plain one-panel figure (the heaviest are started first)."""

    name: str
    caption: str
    make: Callable[[], Any]
    weight: float = 1.0


#: The jobs of the rendering in progress: forked workers inherit them (by index).
_JOBS: list[FigureJob] = []


def render_serially(jobs: Sequence[FigureJob], folder: Path, *, dpi: float) -> None:
    """Make and save every figure of ``jobs`` into ``folder`` in this process."""
    for job in jobs:
        plots.save_figure(job.make(), Path(folder) / job.name, dpi=dpi)


def _draw(index: int, folder: str, dpi: float) -> None:
    """In a worker: make and save job ``index`` of :data:`_JOBS`."""
    job = _JOBS[index]
    plots.save_figure(job.make(), Path(folder) / job.name, dpi=dpi)


def worker_count(workers: int | None, jobs: int) -> int:
    """Worker processes for ``jobs`` figures: ``workers`` (None: one per core), at most one
    per figure; 1 (this process) where processes cannot be forked."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers = {workers!r}: must be None (one per core) or an integer >= 1")
    if not sys.platform.startswith("linux"):
        return 1
    return max(1, min(workers if workers is not None else os.cpu_count() or 1, jobs))


@contextlib.contextmanager
def rendering(jobs: Sequence[FigureJob], folder: Path, *, dpi: float,
              workers: int | None = None) -> Iterator[None]:
    """Draw ``jobs`` into ``folder`` (PNG files at ``dpi``) while the ``with`` block runs:
    in :func:`worker_count` forked processes, or one after the other in this process
    before the block.  On leaving the block every figure is written, or the first
    figure's error is raised (the block's own error stops the workers)."""
    import multiprocessing

    n = worker_count(workers, len(jobs))
    if n <= 1:
        render_serially(jobs, folder, dpi=dpi)
        yield
        return
    # Imported here, once: the forked workers inherit the modules.
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401

    from railvib.run import _stoppable_pool

    global _JOBS
    if _JOBS:
        raise RuntimeError("railvib.report.render.rendering: a rendering is already in progress")
    _JOBS = list(jobs)
    try:
        with _stoppable_pool(n, multiprocessing.get_context("fork")) as pool:
            heaviest_first = sorted(range(len(jobs)), key=lambda i: -jobs[i].weight)
            # The workers are forked at the first submit.  Frozen, the objects they inherit
            # are left alone by their garbage collector: their memory pages stay shared
            # instead of being copied into each worker (about a fifth of its time).
            gc.freeze()
            try:
                futures = [pool.submit(_draw, i, str(folder), dpi) for i in heaviest_first]
            finally:
                gc.unfreeze()
            yield
            for future in futures:
                future.result()
    finally:
        _JOBS = []
