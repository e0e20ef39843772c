"""The ground cache: content-addressed ground transfer receptances, in memory and on disk.

A :class:`GroundCache` keys each block of receptances by a SHA-256 of
everything it depends on (the railvib version, the ground model's parameters
and numerical options, the component, the frequencies and the relative
positions), writes entries atomically (a temporary file renamed into place)
with a JSON record of their shape and checksum, and verifies that record on
every read: a truncated or corrupted entry is reported once and recomputed.
``railvib.sweep.StudyCache`` extends it with pass-bys and case results.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import tempfile
import warnings
from pathlib import Path
from typing import IO, Iterator

import numpy as np


class GroundCache:
    """A cache of ground transfer receptances, in memory and optionally on disk.

    Keys are a SHA-256 of everything the receptances depend on: the railvib
    version, the ground model's ``repr`` (frozen dataclasses print every
    parameter; arrays are printed whole and to full precision), the component,
    the ground's numerical options, the frequencies and the relative positions.
    With a ``directory``, entries are also stored there as ``<key>.npz`` files
    (the receptances and a JSON record: key, railvib version, shape, dtype,
    SHA-256 of the bytes and what the key was made of), so that separate
    processes or machines sharing the folder (a parameter sweep on a cluster)
    reuse each other's results.  Files are written to a temporary name and
    renamed into place, so a reader sees a whole entry or none.  An entry that
    cannot be read or does not match its record or the expected shape (a
    truncated, empty, edited or foreign file) is reported by one warning naming
    its path, recomputed and replaced.
    """

    #: Version of the on-disk entry layout (part of the key).
    FORMAT = 2

    def __init__(self, directory=None):
        self.directory = None if directory is None else self._usable_folder(Path(directory))
        self._memory: dict[str, np.ndarray] = {}
        self.hits = 0
        self.misses = 0

    @staticmethod
    def _usable_folder(folder: Path) -> Path:
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"cache directory = {str(folder)!r}: exists and is not a folder")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValueError(f"cache directory = {str(folder)!r}: cannot create it "
                             f"({exc.strerror or exc})") from None
        if not os.access(folder, os.W_OK | os.X_OK):
            raise ValueError(f"cache directory = {str(folder)!r}: no permission to write in it")
        return folder

    @staticmethod
    def key(ground, f, x, y, component: str, options: dict) -> str:
        from railvib import __version__

        h = hashlib.sha256()
        # Every array element in full precision: numpy's default repr elides
        # long arrays ("...") and rounds, so two meshes could print alike.
        with np.printoptions(threshold=sys.maxsize, floatmode="unique"):
            token = repr(ground)
        if " at 0x" in token:
            raise ValueError(f"ground: its repr names an object by memory address ({token[:120]}...), "
                             "so it cannot key a GroundCache; give it a repr that lists its parameters")
        h.update(f"railvib {__version__}, cache format {GroundCache.FORMAT}\n".encode())
        h.update(token.encode())
        h.update(component.encode())
        h.update(repr(sorted(options.items())).encode())
        for a in (f, x, y):
            h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        return h.hexdigest()

    @staticmethod
    def key_inputs(ground, f, x, y, component: str, options: dict) -> dict:
        """What a key was made of, in words (stored with each entry, for people reading the cache)."""
        f = np.asarray(f, dtype=float)
        return {"ground": repr(ground)[:2000], "component": component,
                "options": {str(k): repr(val) for k, val in sorted(options.items())},
                "frequencies": [f.size, float(f[0]), float(f[-1])] if f.size else [0],
                "relative_positions": int(np.size(x))}

    def path(self, key: str) -> Path | None:
        """The file of entry ``key`` (None without a directory)."""
        return None if self.directory is None else self.directory / f"{key}.npz"

    def get(self, key: str, shape: tuple | None = None):
        """The receptances stored under ``key`` (of ``shape`` if given), or None."""
        if key in self._memory and (shape is None or self._memory[key].shape == tuple(shape)):
            self.hits += 1
            return self._memory[key]
        path = self.path(key)
        if path is not None and path.is_file():
            try:
                value = _read_cache_entry(path, key, shape)
            except _BadCacheEntry as exc:
                _warn_cache_once(path, f"ground cache entry {path}: {exc}; recomputing it")
            else:
                self._memory[key] = value
                self.hits += 1
                return value
        self.misses += 1
        return None

    def put(self, key: str, value: np.ndarray, inputs: dict | None = None) -> None:
        """Store ``value`` under ``key`` (replacing an entry there); ``inputs`` as :meth:`key_inputs`."""
        from railvib import __version__

        value = np.ascontiguousarray(value)
        self._memory[key] = value
        path = self.path(key)
        if path is None:
            return
        import json

        record = {"format": self.FORMAT, "key": key, "railvib_version": __version__,
                  "shape": list(value.shape), "dtype": value.dtype.str,
                  "sha256": hashlib.sha256(value.tobytes()).hexdigest(), "inputs": inputs or {}}
        try:
            with atomic_file(path, "wb") as fh:
                np.savez(fh, receptance=value, record=np.array(json.dumps(record)))
        except OSError as exc:
            _warn_cache_once(path, f"ground cache entry {path}: could not be written "
                                   f"({exc.strerror or exc}); the run goes on without it")


@contextlib.contextmanager
def atomic_file(path: Path, mode: str) -> Iterator[IO]:
    """A file open for writing (``mode`` "w" or "wb") that becomes ``path`` only when the
    block ends without an error: it is written as a temporary file beside ``path`` and
    renamed into place (readers never see half an entry); on an error it is removed and
    the error propagates."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, encoding=None if "b" in mode else "utf-8") as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class _BadCacheEntry(Exception):
    pass


#: Cache files already warned about in this process (one warning per file).
_CACHE_WARNED: set[str] = set()


def _warn_cache_once(path: Path, message: str) -> None:
    if str(path) not in _CACHE_WARNED:
        _CACHE_WARNED.add(str(path))
        warnings.warn(message, RuntimeWarning, stacklevel=3)


def _read_cache_entry(path: Path, key: str, shape) -> np.ndarray:
    """The receptances of a cache file, checked against its record; raises _BadCacheEntry."""
    import json

    from railvib import __version__

    try:
        with np.load(path, allow_pickle=False) as data:
            record = json.loads(str(data["record"]))
            value = data["receptance"]
    except Exception as exc:  # truncated, empty, not an npz, missing arrays, bad JSON
        raise _BadCacheEntry(f"unreadable ({type(exc).__name__}: {' '.join(str(exc).split())[:120]})") from None
    if not isinstance(record, dict):
        raise _BadCacheEntry("its record is not a JSON object")
    expected = {"format": GroundCache.FORMAT, "key": key, "railvib_version": __version__}
    for name, want in expected.items():
        if record.get(name) != want:
            raise _BadCacheEntry(f"record {name} = {record.get(name)!r}, expected {want!r}")
    if value.dtype.str != record.get("dtype") or value.dtype != np.complex128:
        raise _BadCacheEntry(f"dtype {value.dtype}, record says {record.get('dtype')!r}, expected complex128")
    if list(value.shape) != record.get("shape") or (shape is not None and value.shape != tuple(shape)):
        raise _BadCacheEntry(f"shape {value.shape}, record says {record.get('shape')}, "
                             f"expected {tuple(shape) if shape is not None else record.get('shape')}")
    if hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest() != record.get("sha256"):
        raise _BadCacheEntry("the SHA-256 of its values does not match its record")
    if not np.all(np.isfinite(value)):
        raise _BadCacheEntry("it holds non-finite values")
    return value
