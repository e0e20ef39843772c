"""Stopping a run cleanly: signals, worker processes and temporary folders.

A ``railvib`` command stops within about a second of SIGINT (Ctrl-C) or
SIGTERM, at any stage, leaving no worker process and no partial output:

- :func:`handle_signals` (used by the command line only; a library never
  installs signal handlers) turns SIGINT and SIGTERM into :class:`Interrupted`
  (a ``KeyboardInterrupt``), so every ``with`` block on the way out cleans up:
  the ground worker pool is killed (:func:`stop_pool`) and the temporary
  report folder is removed (:func:`railvib.io.atomic_folder`).
- If the main thread cannot react (it is inside a long call into the compiled
  core), a watchdog thread woken by the same signal kills the registered worker
  pools, removes the registered temporary folders and ends the process after
  :data:`GRACE_SECONDS`.
- Worker processes (:func:`worker_initializer`) ignore SIGINT (the parent
  decides), die with the parent (``PR_SET_PDEATHSIG`` on Linux) and, as a
  second line, exit when their parent process changes.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import sys
import threading
from pathlib import Path

#: Seconds the main thread has to clean up after a signal before the watchdog does it.
GRACE_SECONDS = 0.8

_temp_folders: set[Path] = set()
_pools: set = set()
_critical = 0
_pending: list[int] = []
_raised: list[int] = []


class Interrupted(KeyboardInterrupt):
    """The run was stopped by a signal (``signum``); ``exit_status`` is 128 + signum."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.exit_status = 128 + signum


_last_signal: list[int] = []


def stopped_by_signal() -> bool:
    """Whether the last :func:`handle_signals` block was ended by a signal."""
    return bool(_last_signal)


# ---------------------------------------------------------------- registries


@contextlib.contextmanager
def temp_folder_in_use(path: Path):
    """Register ``path`` as a temporary folder to remove if the process is stopped."""
    _temp_folders.add(path)
    try:
        yield path
    finally:
        _temp_folders.discard(path)


@contextlib.contextmanager
def pool_in_use(pool):
    """Register a process pool whose workers are killed if the process is stopped."""
    _pools.add(pool)
    try:
        yield pool
    finally:
        _pools.discard(pool)


@contextlib.contextmanager
def critical():
    """A section a signal must not cut (renaming a finished folder into place).

    A signal arriving inside is raised when the section ends.
    """
    global _critical
    _critical += 1
    try:
        yield
    finally:
        _critical -= 1
        if _critical == 0 and _pending and not _raised:
            signum = _pending.pop()
            _raised.append(signum)
            raise Interrupted(signum)


# ---------------------------------------------------------------- worker processes


def stop_pool(pool) -> None:
    """Cancel what a ``ProcessPoolExecutor`` has not started and kill its workers at once."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.kill()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(5.0)


def worker_initializer(parent_pid: int) -> None:
    """Initializer of a ground worker process: ignore SIGINT and die with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    with contextlib.suppress(ValueError):
        signal.set_wakeup_fd(-1)  # a forked child inherits the parent's wake-up pipe
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1
            libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    parent = os.getppid()
    if parent != parent_pid and parent == 1:
        os._exit(1)  # the parent died before the request above took effect

    def watch():
        while True:
            threading.Event().wait(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="railvib-parent-watch", daemon=True).start()


# ---------------------------------------------------------------- signals


def _emergency_stop(signum: int, message: str | None) -> None:
    for pool in list(_pools):
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            with contextlib.suppress(Exception):
                os.kill(process.pid, signal.SIGKILL)
    for path in list(_temp_folders):
        shutil.rmtree(path, ignore_errors=True)
    if message:
        with contextlib.suppress(Exception):
            os.write(2, (message + "\n").encode())
    os._exit(128 + signum)


@contextlib.contextmanager
def handle_signals(message=None):
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread.

    ``message(signum)`` gives the one line the watchdog prints if it has to end
    the process itself.  Outside the main thread this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    done = threading.Event()

    def handler(signum, frame):
        if _raised:
            return  # already stopping; the watchdog ends it if the clean-up hangs
        if _critical:
            _pending.append(signum)
            return
        _raised.append(signum)
        raise Interrupted(signum)

    def watchdog():
        while True:
            try:
                data = os.read(read_fd, 16)
            except OSError:
                return
            if done.is_set() or not data:
                return
            signals = [b for b in data if b]
            if not signals:
                continue
            signum = signals[0]
            if not done.wait(GRACE_SECONDS if len(signals) == 1 else 0.0):
                _emergency_stop(signum, message(signum) if message else None)
            return

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    previous_fd = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    thread = threading.Thread(target=watchdog, name="railvib-signal-watchdog", daemon=True)
    thread.start()
    _pending.clear()
    _raised.clear()
    _last_signal.clear()
    try:
        for s in previous:
            signal.signal(s, handler)
        yield
    finally:
        done.set()
        for s, h in previous.items():
            signal.signal(s, h)
        signal.set_wakeup_fd(previous_fd)
        with contextlib.suppress(OSError):
            os.write(write_fd, b"\0")
        thread.join(1.0)
        os.close(write_fd)
        os.close(read_fd)
        _last_signal[:] = _raised[:1] or _pending[:1]
        _pending.clear()
        _raised.clear()
