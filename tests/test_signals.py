"""A real ``railvib run`` stopped during the ground stage by SIGINT, SIGTERM or SIGKILL
(or by SIGTERM while writing its report) ends at once and leaves no process (its pool
workers die with it) and no folder."""

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import railvib

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(sys.platform != "linux", reason="/proc and process groups")]

# The small case of the end-to-end tests: a ground stage of 220 frequencies in blocks, several
# seconds on two workers, and a first progress line after the first block.
from small_scenario import SMALL as SCENARIO  # noqa: E402 (tests/ is on the path)

#: Seconds a stopped run may take to end (the target is well under one second; the
#: margin is for a loaded test machine).
EXIT_SECONDS = 2.0


def _children(pid: int) -> list[int]:
    """PIDs of the live child processes of ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie waiting for init to reap it has ended)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _read_until(stream, words, deadline) -> bytes:
    text = b""
    while not any(w in text for w in words):
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([stream], [], [], left)[0]:
            break
        chunk = os.read(stream.fileno(), 65536)
        if not chunk:
            break
        text += chunk
    return text


@pytest.mark.parametrize("stage, signum", [("ground", signal.SIGINT), ("ground", signal.SIGTERM),
                                           ("ground", signal.SIGKILL), ("writing", signal.SIGTERM)])
def test_signal_during_a_stage(tmp_path, stage, signum):
    (tmp_path / "small.toml").write_text(SCENARIO)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(Path(railvib.__file__).parents[1]))
    proc = subprocess.Popen(
        [sys.executable, "-m", "railvib.cli", "run", str(tmp_path / "small.toml"), "--out", str(out),
         "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True, env=env, cwd=tmp_path)
    workers = []
    try:
        word = {"ground": b"railvib: ground:", "writing": b"railvib: writing"}[stage]
        seen = _read_until(proc.stdout, [word], time.monotonic() + 240)
        assert word in seen, seen.decode(errors="replace")
        workers = _children(proc.pid)
        if stage == "ground":
            assert len(workers) == 2, workers  # the ground pool is at work
        else:
            time.sleep(0.3)
            assert list(tmp_path.glob(".out.tmp-*")), "the report should be being written"
        started = time.monotonic()
        if signum == signal.SIGINT:
            os.killpg(proc.pid, signum)  # Ctrl-C reaches the whole process group
        else:
            os.kill(proc.pid, signum)
        proc.wait(timeout=30)
        ended = time.monotonic() - started
        assert ended < EXIT_SECONDS, f"ended {ended:.2f} s after {signum!r}"
        assert proc.returncode == (-signal.SIGKILL if signum == signal.SIGKILL else 128 + signum)
        deadline = time.monotonic() + EXIT_SECONDS
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not [w for w in workers if _alive(w)], "pool workers outlived the run"
        # nobody holds the output pipe open any more: it reaches its end
        rest = _read_until(proc.stdout, [], time.monotonic() + EXIT_SECONDS)
        assert select.select([proc.stdout], [], [], 0)[0] and os.read(proc.stdout.fileno(), 1) == b""
        if signum != signal.SIGKILL:
            text = rest.decode(errors="replace")
            assert ("interrupted (SIGINT)" if signum == signal.SIGINT else "terminated (SIGTERM)") in text
            assert "Traceback" not in text, text
        assert sorted(p.name for p in tmp_path.iterdir()) == ["small.toml"]  # no --out, no temp folder
    finally:
        for pid in [proc.pid] + workers:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        proc.wait(timeout=30)
        proc.stdout.close()


def test_signal_while_the_main_thread_is_inside_the_core(tmp_path):
    """The 2.5D BE solver runs in this process, in the compiled core, where Python cannot
    react to a signal until it returns: the watchdog removes the temporary folder and ends
    the process itself."""
    out = tmp_path / "out"
    script = f"""
import numpy as np
from railvib import _lifecycle, io
from railvib.ground import bem25d, ground
model = bem25d.halfspace(ground("soft"), 1.0, 30.0)
with _lifecycle.handle_signals(lambda signum: "stopped by the watchdog"):
    with io.atomic_folder({str(out)!r}) as tmp:
        (tmp / "part.txt").write_text("half")
        print("computing", flush=True)
        model.transfer_receptance(np.linspace(10.0, 30.0, 16), [0.0], [4.0])
        print("finished", flush=True)
"""
    env = dict(os.environ, PYTHONPATH=str(Path(railvib.__file__).parents[1]))
    proc = subprocess.Popen([sys.executable, "-W", "ignore", "-c", script], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True, env=env, cwd=tmp_path)
    try:
        seen = _read_until(proc.stdout, [b"computing"], time.monotonic() + 240)
        assert b"computing" in seen, seen.decode(errors="replace")
        time.sleep(0.2)  # inside the core by now
        started = time.monotonic()
        os.kill(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
        ended = time.monotonic() - started
        text = _read_until(proc.stdout, [], time.monotonic() + 5).decode(errors="replace")
        assert ended < EXIT_SECONDS, f"ended {ended:.2f} s after SIGTERM"
        assert proc.returncode == 128 + signal.SIGTERM and "finished" not in text
        assert "stopped by the watchdog" in text, text
        assert list(tmp_path.iterdir()) == []  # the temporary folder is gone
    finally:
        if _alive(proc.pid):
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        proc.stdout.close()
