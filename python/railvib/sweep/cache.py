"""The study cache: ground receptances and pass-bys, content-addressed, in one shared folder.

:class:`StudyCache` is the :class:`railvib.cache.GroundCache` (its ground entries,
keys and on-disk format unchanged: ``<key>.npz`` holding the receptances and a JSON
record with the SHA-256 of the values) grown by

- pass-by entries: ``passby-<key>.npz`` (:meth:`railvib.timedomain.PassBy.save`,
  lossless) with a record ``passby-<key>.json`` (format, key, railvib version, size
  and SHA-256 of the npz file, what the key was made of).  The key is the SHA-256
  of the canonical inputs of the time-domain run (train, track, roughness, the
  time step, lengths and top frequency) and the railvib version
  (:func:`passby_key`).  Both files are written to temporary names and renamed
  into place, the record last, so that a reader sees a whole entry or none; an
  entry whose file does not match its record (truncated, edited, foreign) is
  reported by one warning naming its path, and the caller recomputes it;
- case results: ``case-<key>.json``, the record a study keeps of a case (levels,
  criteria; :class:`railvib.sweep.CaseResult`) under the case's content key (its whole
  scenario and the railvib version) with the SHA-256 of the record: a repeated study
  is served from these without computing anything;
- an optional size limit, ``max_bytes``: after each write the least recently used
  entries (by modification time; a read touches its entry) are removed until the
  folder is below it.

The cache holds no state across processes but the folder: each task of a study
opens it again (``StudyCache(directory)``), so workers on other machines sharing
the folder reuse each other's entries.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from railvib.cache import GroundCache, _warn_cache_once, atomic_file

__all__ = ["StudyCache", "passby_key", "passby_inputs"]


def passby_inputs(scenario) -> dict:
    """What a scenario's pass-by depends on (plain data): train, track, roughness and the
    time-domain options of ``[analysis]`` (dt, duration, track_length, fmax)."""
    d = scenario.to_dict()
    a = d.get("analysis", {})
    return {"train": d.get("train"), "track": d.get("track"), "roughness": d.get("roughness"),
            "analysis": {k: a.get(k) for k in ("dt", "duration", "track_length", "fmax")}}


def passby_key(scenario) -> str:
    """SHA-256 of the pass-by's canonical inputs (:func:`passby_inputs`), the railvib
    version and the cache format."""
    from railvib import __version__

    text = json.dumps({"railvib": __version__, "format": StudyCache.PASSBY_FORMAT,
                       "inputs": _plain(passby_inputs(scenario))}, sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float):
        return repr(value)  # every bit, and inf as text
    return value


def _payload_sha256(payload) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class StudyCache(GroundCache):
    """A :class:`railvib.cache.GroundCache` that also stores pass-bys (see the module doc).

    ``directory``: the shared folder (None: in memory only, within one process).
    ``max_bytes``: optional size limit of the folder, least recently used entries evicted.
    ``hits`` / ``misses`` count ground lookups (as the GroundCache), ``passby_hits`` /
    ``passby_misses`` pass-by lookups; ``corrupted`` lists the entries found bad.
    """

    #: Version of the pass-by entry layout (part of the pass-by key).
    PASSBY_FORMAT = 1

    def __init__(self, directory=None, max_bytes: int | None = None):
        super().__init__(directory)
        if max_bytes is not None and (isinstance(max_bytes, bool) or not isinstance(max_bytes, int)
                                      or max_bytes <= 0):
            raise ValueError(f"max_bytes = {max_bytes!r}: must be a positive integer (bytes) or None")
        self.max_bytes = max_bytes
        self._passbys: dict = {}
        self.passby_hits = 0
        self.passby_misses = 0
        self.corrupted: list[str] = []

    def __reduce__(self):  # a task gets the folder and the limit, not this process's memory
        return (StudyCache, (None if self.directory is None else str(self.directory), self.max_bytes))

    # -- ground entries: the GroundCache's, with the size limit and the LRU touch ----------
    def get(self, key: str, shape: tuple | None = None):
        value = super().get(key, shape)
        if value is None and self._bad_ground(key):
            self.corrupted.append(str(self.path(key)))
        if value is not None:
            self._touch(self.path(key))
        return value

    def _bad_ground(self, key: str) -> bool:
        path = self.path(key)
        return path is not None and path.is_file()  # a file there that get() refused

    def put(self, key: str, value, inputs: dict | None = None) -> None:
        super().put(key, value, inputs)
        self._evict()

    def _read_record(self, path: Path, key: str) -> dict:
        """The JSON record at ``path`` of the entry ``key``; ValueError unless it is of this
        cache's format, for ``key``, written by this railvib version."""
        from railvib import __version__

        rec = json.loads(path.read_text("utf-8"))
        expected = {"format": self.PASSBY_FORMAT, "key": key, "railvib_version": __version__}
        for name, want in expected.items():
            if rec.get(name) != want:
                raise ValueError(f"record {name} = {rec.get(name)!r}, expected {want!r}")
        return rec

    # -- pass-by entries --------------------------------------------------------------------
    def passby_paths(self, key: str) -> tuple[Path, Path] | None:
        if self.directory is None:
            return None
        return self.directory / f"passby-{key}.npz", self.directory / f"passby-{key}.json"

    def get_passby(self, key: str):
        """The :class:`railvib.timedomain.PassBy` stored under ``key``, or None (absent or bad)."""
        from railvib import timedomain

        if key in self._passbys:
            self.passby_hits += 1
            return self._passbys[key]
        paths = self.passby_paths(key)
        if paths is None or not paths[1].is_file():
            self.passby_misses += 1
            return None
        data, record = paths
        try:
            rec = self._read_record(record, key)
            if not data.is_file():
                raise ValueError("its data file is missing")
            if data.stat().st_size != rec.get("size"):
                raise ValueError("the size of its data file does not match its record")
            # The SHA-256 on a second thread while the file loads (hashlib releases the GIL):
            # each takes about half a second for the 136 MB of a 7 s pass-by.
            with ThreadPoolExecutor(1) as pool:
                digest = pool.submit(_file_sha256, data)
                failure: Exception | None = None
                try:
                    passby = timedomain.PassBy.load(data)
                except Exception as exc:
                    failure = exc
                # a file unlike its record is said so, whether it loaded or not
                if digest.result() != rec.get("sha256"):
                    raise ValueError("the SHA-256 of its data file does not match its record")
                if failure is not None:
                    raise failure
        except Exception as exc:  # a truncated, edited or foreign entry: recomputed by the caller
            self.corrupted.append(str(data))
            _warn_cache_once(data, f"pass-by cache entry {data}: {' '.join(str(exc).split())[:160]}; "
                                          "recomputing it")
            self.passby_misses += 1
            return None
        self._touch(data)
        self.passby_hits += 1
        return passby

    def put_passby(self, key: str, passby, inputs: dict | None = None) -> None:
        """Store a pass-by under ``key`` (replacing an entry there), atomically."""
        from railvib import __version__

        paths = self.passby_paths(key)
        if paths is None:
            self._passbys[key] = passby
            return
        data, record = paths

        def write() -> None:
            # the payload first, then its record (an entry without a record is not read)
            with atomic_file(data, "wb") as fh:
                passby.save(fh)
            rec = {"format": self.PASSBY_FORMAT, "key": key, "railvib_version": __version__,
                   "size": os.path.getsize(data), "sha256": _file_sha256(data),
                   "inputs": _plain(inputs or {})}
            with atomic_file(record, "w") as fh:
                json.dump(rec, fh)
        self._store("pass-by", data, write)

    def _store(self, what: str, path: Path, write) -> None:
        """``write()`` an entry (``what`` at ``path``) and keep to the size limit; a failed
        write is said once and the study goes on without the entry."""
        try:
            write()
        except OSError as exc:
            _warn_cache_once(path, f"{what} cache entry {path}: could not be written "
                                   f"({exc.strerror or exc}); the study goes on without it")
            return
        self._evict()

    # -- case results -----------------------------------------------------------------------
    def case_path(self, key: str) -> Path | None:
        return None if self.directory is None else self.directory / f"case-{key}.json"

    def get_case(self, key: str) -> dict | None:
        """The result record of a case (plain data) stored under ``key``, or None (absent or bad)."""
        path = self.case_path(key)
        if path is None or not path.is_file():
            return None
        try:
            rec = self._read_record(path, key)
            if _payload_sha256(rec.get("result")) != rec.get("sha256"):
                raise ValueError("the SHA-256 of its result does not match its record")
        except Exception:  # truncated, edited, foreign: the study reports it (once) and recomputes
            self.corrupted.append(str(path))
            return None
        self._touch(path)
        return rec["result"]

    def put_case(self, key: str, result: dict) -> None:
        """Store a case's result record (plain JSON data) under ``key``, atomically."""
        from railvib import __version__

        path = self.case_path(key)
        if path is None:
            return
        rec = {"format": self.PASSBY_FORMAT, "key": key, "railvib_version": __version__,
               "sha256": _payload_sha256(result), "result": result}

        def write() -> None:
            with atomic_file(path, "w") as fh:
                json.dump(rec, fh)
        self._store("case", path, write)

    # -- size limit -------------------------------------------------------------------------
    @staticmethod
    def _touch(path: Path | None) -> None:
        if path is not None:
            with contextlib.suppress(OSError):
                os.utime(path)

    def size_bytes(self) -> int:
        """Bytes of the entries in the folder (0 without one)."""
        if self.directory is None:
            return 0
        return sum(p.stat().st_size for p in self.directory.iterdir()
                   if p.is_file() and not p.name.startswith("."))

    def _evict(self) -> None:
        if self.directory is None or self.max_bytes is None:
            return
        entries = []
        for p in self.directory.iterdir():
            if p.name.startswith(".") or not p.is_file():
                continue
            if p.suffix != ".npz" and not p.name.startswith("case-"):
                continue  # a pass-by record goes with its data file
            with contextlib.suppress(OSError):
                st = p.stat()
                side = p.with_suffix(".json") if p.suffix == ".npz" else p
                size = st.st_size + (side.stat().st_size if side != p and side.is_file() else 0)
                entries.append((st.st_mtime, size, p, side))
        total = sum(e[1] for e in entries)
        for _, size, p, side in sorted(entries, key=lambda e: e[0]):
            if total <= self.max_bytes:
                break
            for q in (side, p):  # the record first: a reader never sees a record without data
                with contextlib.suppress(OSError):
                    q.unlink()
            total -= size
