"""Memory the large computations need, checked before the Rust core allocates it.

An input whose buffers cannot fit (a very long run recorded every step, a
very fine FE mesh) is refused up front with a ValueError naming the argument,
the estimate and the memory available, instead of ending in an allocation
failure (an abort, a MemoryError, or the operating system's out-of-memory
killer) after minutes of work.
"""

from __future__ import annotations

import os

#: Bytes of the FE track model and its time-stepping matrices per degree of
#: freedom, beyond the dense inverse block (banded effective, mass and
#: damping matrices and the twisted factorisation, the sparse Cholesky
#: factor, triplets, node tables, the stored inverse columns): the peak
#: resident memory of a time-domain set-up measured 8.0 kB per dof on a
#: 1 km and 10.0 kB on a 3 km track (the inverse block included), with headroom.
FE_BYTES_PER_DOF = 10240
#: Columns of the inverse effective track matrix the Rust core solves at a
#: time (rust/src/timedomain/setup.rs INVERSE_BLOCK): an n_dofs x 256 dense block.
INVERSE_BLOCK = 256
#: Share of the available memory a computation may plan to use.
USABLE_FRACTION = 0.8


def available_memory_and_source() -> tuple[int | None, str]:
    """Memory this process can still allocate, bytes, and where the number comes from.

    Linux: ``MemAvailable`` of /proc/meminfo, lowered to what the cgroup v2
    memory limit leaves (containers) when one is set; elsewhere the free
    physical pages (``os.sysconf``); ``(None, "unknown")`` when the system
    does not tell.
    """
    found, source = None, "unknown"
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    found, source = int(line.split()[1]) * 1024, "MemAvailable in /proc/meminfo"
                    break
    except (OSError, ValueError, IndexError):
        pass
    if found is None:
        try:
            found = int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
            source = "free physical memory (sysconf)"
        except (AttributeError, ValueError, OSError):
            pass
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as fh:
            limit = fh.read().strip()
        with open("/sys/fs/cgroup/memory.current", encoding="ascii") as fh:
            used = fh.read().strip()
        if limit != "max" and (found is None or int(limit) - int(used) < found):
            found, source = int(limit) - int(used), "the cgroup memory limit"
    except (OSError, ValueError):
        pass
    return found, source


def available_memory() -> int | None:
    """Memory this process can still allocate, bytes, ``None`` if unknown
    (:func:`available_memory_and_source` without the source)."""
    return available_memory_and_source()[0]


def format_bytes(n: float) -> str:
    """``n`` bytes as a short human-readable size (decimal units)."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} B"


def check_fits(name: str, value, needed: float, what: str, advice: str,
               available: int | None = None) -> None:
    """Raise ValueError if ``needed`` bytes exceed the usable available memory.

    ``name = value`` is the argument that drives the size, ``what`` says what
    the bytes are for and ``advice`` what to change.  Nothing is checked when
    the available memory is unknown.
    """
    avail = available_memory() if available is None else available
    if avail is None or needed <= USABLE_FRACTION * avail:
        return
    raise ValueError(
        f"{name} = {value!r}: needs about {format_bytes(needed)} of memory ({what}), more than the "
        f"{format_bytes(USABLE_FRACTION * avail)} usable ({USABLE_FRACTION:.0%} of the "
        f"{format_bytes(avail)} available); {advice}")
