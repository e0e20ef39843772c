"""Result files: atomic report folders, CSV tables with units, strict JSON.

Every command that writes a folder of results builds it in a hidden
temporary sibling directory and renames it into place only when complete
(:func:`atomic_folder`), so an interrupted run leaves either the previous
folder or the new one, never a half-written one.  Every folder railvib writes
holds a small marker file, :data:`OUTPUT_MARKER`; an existing folder is
replaced only if it is empty or is itself a railvib output (it has the marker,
or, written by an older railvib, a ``summary.json`` with ``"generator":
"railvib report"``), or when the caller forces it (``--force``).  The
working directory, its ancestors and the home directory are never accepted as
an output folder, forced or not.

The temporary folder's marker names the process writing it (PID, its start
time and the host), so that a later run can tell the folder of a killed run
from one still being written and remove only the former
(:func:`remove_stale_temp_folders`).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import math
import os
import shutil
import socket
import sys
import tempfile
from pathlib import Path

import numpy as np

from railvib import _lifecycle

__all__ = ["REPORT_GENERATOR", "OUTPUT_MARKER", "atomic_folder", "remove_stale_temp_folders",
           "write_csv", "write_json", "jsonable"]

#: Value of ``summary.json["generator"]`` marking a folder as a railvib report.
REPORT_GENERATOR = "railvib report"

#: Name of the marker file in every folder railvib writes (JSON: generator,
#: railvib version, and the PID, process start time and host of the writer).
OUTPUT_MARKER = ".railvib-output.json"


def _format(value) -> str:
    value = float(value)
    if math.isnan(value):
        raise ValueError("write_csv: a NaN value would be written")
    if math.isinf(value):
        return ""  # a level of -inf dB: no energy in that band
    return f"{value:.9e}"


def write_csv(path, columns) -> None:
    """Write columns to a CSV file with one header line ``name [unit],...`` (``name`` alone without a unit).

    Parameters
    ----------
    path : path-like
    columns : sequence of (name, unit, array)
        1-D arrays of equal length: real numbers, or strings (labels such as a
        receiver name, written as they are; unit ``""`` for none).
        ``-inf``/``inf`` is written as an empty field (a dB level of a band with
        no energy); NaN raises ValueError.
    """
    columns = list(columns)
    arrays = [_column(values) for _, _, values in columns]
    n = arrays[0].size
    for (name, _, _), arr in zip(columns, arrays):
        if arr.ndim != 1 or arr.size != n:
            raise ValueError(f"write_csv: column {name!r} has shape {arr.shape}, expected ({n},)")
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow([f"{name} [{unit}]" if unit else name for name, unit, _ in columns])
        for row in zip(*arrays):
            writer.writerow([x if isinstance(x, str) else _format(x) for x in row])


def _column(values) -> np.ndarray:
    """A CSV column as an array: of str for labels, else of float."""
    arr = np.asarray(values)
    if arr.dtype.kind in "US" or (arr.dtype.kind == "O" and all(isinstance(x, str) for x in arr.flat)):
        return arr.astype(str).astype(object)
    return np.asarray(values, dtype=float)


def jsonable(obj):
    """Convert dataclasses / numpy scalars / infinities for strict JSON."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {k: jsonable(val) for k, val in dataclasses.asdict(obj).items()}
    if isinstance(obj, dict):
        return {str(k): jsonable(val) for k, val in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(x) for x in obj]
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        if math.isnan(x):
            raise ValueError("summary: a NaN value would be written")
        return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return [jsonable(x) for x in obj.tolist()]
    return obj


def _out_path(out_dir) -> Path:
    if not isinstance(out_dir, (str, os.PathLike)) or not os.fspath(out_dir):
        raise ValueError(f"out_dir = {out_dir!r}: must be a non-empty path")
    return Path(os.path.abspath(os.fspath(out_dir)))


def _protected(out: Path) -> str | None:
    """Why ``out`` may never be an output folder (working directory, its ancestors, home), or None."""
    real = Path(os.path.realpath(out))
    cwd = Path(os.path.realpath(os.getcwd()))
    if real == cwd:
        return "is the working directory"
    if real in cwd.parents:
        return "is an ancestor of the working directory"
    with contextlib.suppress(RuntimeError, KeyError, OSError):
        home = Path(os.path.realpath(Path.home()))
        if real == home:
            return "is the home directory"
        if real in home.parents:
            return "is an ancestor of the home directory"
    return None


def _check_target(out: Path, *, force: bool = False) -> None:
    """Refuse an output folder railvib may not write (ValueError): a protected
    folder (:func:`_protected`, even with ``force``), a file, or an existing
    non-empty folder railvib did not write (unless ``force``)."""
    if out.name in ("", ".", ".."):
        raise ValueError(f"out_dir = {str(out)!r}: must name a folder to create")
    reason = _protected(out)
    if reason:
        raise ValueError(f"out_dir = {str(out)!r}: {reason} (refusing to replace it); "
                         "choose a new folder")
    if out.exists() or out.is_symlink():
        if not out.is_dir() or out.is_symlink():
            raise ValueError(f"out_dir = {str(out)!r}: exists and is not a folder")
        entries = list(out.iterdir())
        if entries and not force and not _is_report(out):
            raise ValueError(f"out_dir = {str(out)!r}: exists, is not empty and is not a railvib "
                             "report (refusing to replace it); choose a new folder, or "
                             "--force to replace it")
        return
    ancestor = out.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"out_dir = {str(out)!r}: {str(ancestor)!r} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f"out_dir = {str(out)!r}: no permission to write in {str(ancestor)!r}")


def _read_marker(folder: Path) -> dict | None:
    try:
        with open(folder / OUTPUT_MARKER, encoding="utf-8") as fh:
            marker = json.load(fh)
    except (OSError, ValueError):
        return None
    return marker if isinstance(marker, dict) and marker.get("generator") == REPORT_GENERATOR else None


def _is_report(folder: Path) -> bool:
    """Whether ``folder`` was written by railvib (its marker, or an older railvib's summary.json)."""
    if _read_marker(folder) is not None:
        return True
    try:
        with open(folder / "summary.json", encoding="utf-8") as fh:
            return json.load(fh).get("generator") == REPORT_GENERATOR
    except (OSError, ValueError, AttributeError):
        return False


def _process_start(pid: int) -> str | None:
    """Start time of process ``pid`` (clock ticks since boot, Linux), or None if unknown."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            return fh.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _writer_record() -> dict:
    from railvib import __version__

    pid = os.getpid()
    return {"generator": REPORT_GENERATOR, "railvib_version": __version__, "pid": pid,
            "process_start": _process_start(pid), "hostname": socket.gethostname()}


def _writer_is_dead(marker: dict) -> bool:
    """Whether the process named by a temporary folder's marker has ended (False if unsure)."""
    pid = marker.get("pid")
    if not isinstance(pid, int) or pid <= 0 or marker.get("hostname") != socket.gethostname():
        return False  # another machine sharing the folder: cannot tell
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        pass  # alive, another user's
    start = marker.get("process_start")
    now = _process_start(pid)
    return start is not None and now is not None and start != now  # the PID was reused


def remove_stale_temp_folders(out_dir, *, report=True) -> list[Path]:
    """Remove the temporary folders of killed runs writing ``out_dir``; return them.

    Only hidden ``.NAME.tmp-*`` siblings of ``out_dir`` whose marker names a
    process of this host that has ended are removed; with ``report`` one line
    on stderr says what was removed (and which such folders were left because
    their writer is unknown).
    """
    out = _out_path(out_dir)
    removed, unknown = [], []
    with contextlib.suppress(OSError):
        for path in sorted(out.parent.glob(f".{out.name}.tmp-*")):
            if not path.is_dir() or path.is_symlink():
                continue
            marker = _read_marker(path)
            if marker is None:
                unknown.append(path)
            elif _writer_is_dead(marker):
                shutil.rmtree(path, ignore_errors=True)
                if not path.exists():
                    removed.append(path)
    if report and removed:
        print(f"railvib: removed {len(removed)} temporary folder(s) of interrupted runs: "
              + ", ".join(p.name for p in removed) + f" (in {out.parent})", file=sys.stderr)
    if report and unknown:
        print(f"railvib: left {len(unknown)} temporary folder(s) of an unknown run: "
              + ", ".join(p.name for p in unknown) + f" (in {out.parent}); remove them if no "
              "railvib run is writing them", file=sys.stderr)
    return removed


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _replace_dir(tmp: Path, out: Path) -> None:
    """Move the finished ``tmp`` folder to ``out``, replacing a previous report there."""
    if not out.exists():
        os.rename(tmp, out)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
    os.rmdir(old)
    with _lifecycle.critical():
        os.rename(out, old)
        try:
            os.rename(tmp, out)
        except BaseException:
            os.rename(old, out)
            raise
    shutil.rmtree(old, ignore_errors=True)




def write_json(path, data) -> None:
    """Write ``data`` (via :func:`jsonable`) as strict, indented JSON."""
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(jsonable(data), fh, indent=2, allow_nan=False)
        fh.write("\n")


@contextlib.contextmanager
def atomic_folder(out_dir, *, force: bool = False):
    """Context manager yielding a temporary folder that becomes ``out_dir`` on success.

    Missing parents are created; on any exception (including KeyboardInterrupt)
    the temporary folder is removed and ``out_dir`` is left as it was.  The
    folder holds :data:`OUTPUT_MARKER` from the start (it names this process,
    so that :func:`remove_stale_temp_folders` of a later run can remove the
    folder should this process be killed); temporary folders of killed runs
    writing the same ``out_dir`` are removed first.  ``force``: replace an
    existing non-empty folder railvib did not write (see :func:`_check_target`).
    """
    out = _out_path(out_dir)
    _check_target(out, force=force)
    out.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temp_folders(out)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    with _lifecycle.temp_folder_in_use(tmp):
        try:
            write_json(tmp / OUTPUT_MARKER, _writer_record())
            yield tmp
            os.chmod(tmp, 0o777 & ~_umask())
            _replace_dir(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
