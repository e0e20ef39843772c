"""``railvib sweep STUDY.toml --out DIR [--workers N] [--scheduler ADDRESS] [--cache DIR]
[--cache-size SIZE]``."""

from __future__ import annotations

import math
import re
import sys

#: Units of ``--cache-size``, bytes (decimal and binary prefixes; case-insensitive).
SIZE_UNITS = {"b": 1, "kb": 10**3, "mb": 10**6, "gb": 10**9, "tb": 10**12,
              "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}

_SIZE = re.compile(r"^\s*([0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?\s*([A-Za-z]*)\s*$")


def parse_size(text: str, flag: str = "--cache-size") -> int:
    """A size in bytes from text such as ``500MB``, ``2GB``, ``1.5GiB`` or ``1000000`` (bytes);
    ValueError naming ``flag``, the value and what is allowed."""
    allowed = ("a size > 0 such as 500MB, 2GB, 1.5GiB or a number of bytes (units: "
               "B, kB, MB, GB, TB = powers of 1000; KiB, MiB, GiB, TiB = powers of 1024)")
    m = _SIZE.match(str(text))
    unit = m.group(2).lower() if m else ""
    if m is None or unit not in SIZE_UNITS and unit != "":
        raise ValueError(f"{flag} {text!r}: must be {allowed}")
    number = float(str(text).strip()[:len(str(text).strip()) - len(m.group(2))]) * SIZE_UNITS.get(unit, 1)
    if not math.isfinite(number) or number > 2**63 - 1 or round(number) < 1:
        raise ValueError(f"{flag} {text!r}: must be {allowed}")
    return int(round(number))


def add_parser(sub, exit_ok: int, exit_failure: int) -> None:
    """Add the ``sweep`` subcommand to the ``railvib`` parser's subparsers."""
    p = sub.add_parser(
        "sweep",
        help="run a parameter study (a base scenario and what varies) on Dask",
        description="Expand a study file (base scenario, [set], [grid], [cases], realisations) "
                    "into scenarios, validate them all, and run them on dask.distributed: a "
                    "local cluster sized for the cores by default, or a running scheduler. "
                    "Shared work (a ground for several cases, a pass-by for several receivers "
                    "or grounds) is computed once. Writes DIR/cases.csv, bands.csv (and as .parquet "
                    "with pyarrow), study.nc, "
                    "study.html, study.json and DIR/cases/ (one record per finished case: a "
                    "re-run with the same DIR runs only the missing cases).")
    p.add_argument("study", metavar="STUDY.toml", help="study file")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the local cluster (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler, e.g. tcp://host:8786 (instead of a local cluster)")
    p.add_argument("--cache", metavar="DIR",
                   help="cache of ground transfer functions and pass-bys, a folder every worker "
                        "can read and write (entries checked; a damaged one is recomputed)")
    p.add_argument("--cache-size", metavar="SIZE",
                   help="size limit of the --cache folder, e.g. 500MB, 2GB or bytes: beyond it "
                        "the least recently used entries are removed (default: no limit)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(handler=lambda args: _run(args, exit_ok, exit_failure))


def _run(args, exit_ok: int, exit_failure: int) -> int:
    from railvib import sweep

    if args.workers is not None and args.scheduler:
        raise ValueError("--workers: not with --scheduler (the cluster has its own workers)")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers = {args.workers}: must be >= 1")
    max_bytes = None
    if args.cache_size is not None:
        max_bytes = parse_size(args.cache_size)
        if not args.cache:
            raise ValueError(f"--cache-size {args.cache_size}: needs --cache DIR (the folder it limits)")
    study = sweep.load_study(args.study)
    try:
        cache = sweep.StudyCache(args.cache, max_bytes=max_bytes) if args.cache else None
    except (ValueError, OSError) as exc:
        raise ValueError(f"--cache {args.cache}: {' '.join(str(exc).split())}") from None
    client = None
    if args.scheduler:
        from distributed import Client

        try:
            client = Client(args.scheduler, timeout=30)
        except OSError as exc:
            raise ValueError(f"--scheduler {args.scheduler}: cannot connect ({exc})") from None
    try:
        result = sweep.run(study, client=client, cache=cache, out_dir=args.out, workers=args.workers,
                           progress=not args.quiet)
    finally:
        if client is not None:
            client.close()
    print(f"railvib sweep: {study.name}: {len(result.cases)} of {len(study.cases)} cases "
          f"({result.resumed} from a previous run), {len(result.failures)} failed; "
          f"{result.computed['ground']} grounds and {result.computed['passby']} pass-bys computed; "
          f"{result.seconds:.1f} s; wrote {args.out}")
    from railvib.sweep.outputs import NO_PARQUET, parquet_available

    if not parquet_available():
        print(f"railvib sweep: note: {NO_PARQUET}", file=sys.stderr)
    labels = {c.index: c.label() for c in study.cases}
    for f in result.failures:
        print(f"  {f.message(labels[f.index])}", file=sys.stderr)
    return exit_failure if result.failures else exit_ok
