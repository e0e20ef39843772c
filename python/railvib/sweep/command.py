"""``railvib sweep STUDY.toml --out DIR [--workers N] [--scheduler ADDRESS] [--cache DIR]``."""

from __future__ import annotations

import sys


def add_parser(sub, exit_ok: int, exit_failure: int) -> None:
    """Add the ``sweep`` subcommand to the ``railvib`` parser's subparsers."""
    p = sub.add_parser(
        "sweep",
        help="run a parameter study (a base scenario and what varies) on Dask",
        description="Expand a study file (base scenario, [set], [grid], [cases], realisations) "
                    "into scenarios, validate them all, and run them on dask.distributed: a "
                    "local cluster sized for the cores by default, or a running scheduler. "
                    "Shared work (a ground for several cases, a pass-by for several receivers "
                    "or grounds) is computed once. Writes DIR/cases.csv, bands.csv, study.nc, "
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
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(handler=lambda args: _run(args, exit_ok, exit_failure))


def _run(args, exit_ok: int, exit_failure: int) -> int:
    from railvib import sweep

    if args.workers is not None and args.scheduler:
        raise ValueError("--workers: not with --scheduler (the cluster has its own workers)")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers = {args.workers}: must be >= 1")
    study = sweep.load_study(args.study)
    try:
        cache = sweep.StudyCache(args.cache) if args.cache else None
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
    labels = {c.index: c.label() for c in study.cases}
    for f in result.failures:
        print(f"  {f.message(labels[f.index])}", file=sys.stderr)
    return exit_failure if result.failures else exit_ok
