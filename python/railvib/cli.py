"""The ``railvib`` command line (a thin layer over the library).

Usage::

    railvib --version
    railvib --help
    railvib example --out DIR [--force] [--speed 13.9] [--fmin 1] [--fmax 1000] [--wheel-load N]
    railvib presets [--show NAME]
    railvib check SCENARIO.toml | --preset NAME
    railvib run SCENARIO.toml --out DIR [--force] [--cache DIR] [--workers N] [--quiet]
    railvib run --preset NAME --out DIR

Each subcommand parses its arguments and calls one library function (the
``example`` subcommand calls :func:`railvib.foundation_example.foundation_example`); all
physics and validation live in the library.  Errors in the input (bad values,
an unusable output path) print one line ``railvib <command>: error: ...`` on
stderr and exit with status 2; numerical failures (:class:`railvib.RailvibError`)
exit with status 1.  Ctrl-C (SIGINT) and SIGTERM stop a command within about a
second at any stage, with no worker process and no partial output left, and exit
with status 130 and 143 (128 + the signal number).  :func:`main` returns the
exit status instead of raising SystemExit, so it can be called in-process:
``main(["example", "--out", d])``.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import sys
from pathlib import Path

__all__ = ["main", "build_parser"]

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2

#: The scenario reference (every key with its unit, default and range), generated from the schema.
SCENARIO_REFERENCE = "docs/scenario-reference.md"


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr (status 2)."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class _Formatter(argparse.HelpFormatter):
    """Help text wrapped at spaces only, so that file names (``docs/scenario-reference.md``)
    and option names stay whole."""

    def _fill_text(self, text, width, indent):
        import textwrap

        return textwrap.fill(" ".join(text.split()), width, initial_indent=indent,
                             subsequent_indent=indent, break_on_hyphens=False)

    def _split_lines(self, text, width):
        import textwrap

        return textwrap.wrap(" ".join(text.split()), width, break_on_hyphens=False)


def _version() -> str:
    from railvib import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``railvib`` command (subcommands in ``command``)."""
    parser = _Parser(
        prog="railvib",
        description="Ground-borne vibration from trains by the hybrid method: a time-domain "
                    "train/track simulation gives the sleeper forces, a ground model (layered "
                    "half-space or 2.5D boundary elements) the transfer mobilities to each "
                    "receiver, and the two give the receiver's third-octave levels against "
                    "vibration criteria (ISO 2631-2, FTA, DIN 4150-2, VDV), written as tables, "
                    "figures and an HTML + PDF report. Start with 'railvib presets' and "
                    "'railvib run --preset soft_regular --out DIR'.",
        epilog=f"Scenario files: every key, unit, default and range in {SCENARIO_REFERENCE} "
               "(in the railvib source tree); the built-in scenarios: 'railvib presets --show NAME'.",
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"railvib {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    sub.add_parser = functools.partial(sub.add_parser, formatter_class=_Formatter)  # type: ignore[method-assign]

    ex = sub.add_parser(
        "example",
        help="run the built-in CONVURT example and write a report folder (PNG + CSV + JSON)",
        description="Compute the frequency-domain models of the CONVURT / Bakerloo-line track "
                    "and test train (thesis ch. 3): track receptances (continuous, discrete, FE), "
                    "rail / wheel / contact mobilities, roughness and the contact force spectrum "
                    "(narrow band and third-octave bands, dB re 1 N), and write them to DIR as "
                    "PNG plots, CSV tables and summary.json. DIR is written atomically; an "
                    "existing DIR is replaced only if it is empty or a previous railvib report.",
    )
    ex.add_argument("--out", required=True, metavar="DIR", help="report folder to write")
    ex.add_argument("--force", action="store_true",
                    help="replace DIR even if it is a non-empty folder railvib did not write")
    ex.add_argument("--speed", type=float, default=13.9, metavar="M_PER_S",
                    help="train speed, m/s (default: 13.9, as in the thesis)")
    ex.add_argument("--fmin", type=float, default=1.0, metavar="HZ",
                    help="lowest frequency of the receptances and mobilities, Hz (default: 1)")
    ex.add_argument("--fmax", type=float, default=1000.0, metavar="HZ",
                    help="highest frequency of the receptances and mobilities, Hz (default: "
                         "1000); the contact force bands stop at min(fmax, 250 Hz)")
    ex.add_argument("--wheel-load", type=float, default=None, metavar="N",
                    help="static wheel load for the Hertz contact, N (default: the motor car of "
                         "thesis appendix A, 35.2 kN)")
    ex.set_defaults(handler=_run_example)

    pr = sub.add_parser(
        "presets",
        help="list the built-in presets (tracks, trains, grounds, roughness, scenarios)",
        description="List the names of the built-in presets by category, as accepted in "
                    "scenario files and by railvib.presets; --show NAME prints the parameters "
                    "of a preset (a track's rail, pad, sleeper and support, a train's cars, a "
                    "ground's layers, a roughness spectrum's bands, a scenario's inputs) with units.",
    )
    pr.add_argument("--show", metavar="NAME", help="print the parameters of the preset NAME")
    pr.set_defaults(handler=_run_presets)

    chk = sub.add_parser(
        "check",
        help="validate a scenario and print its resolved inputs, without running it",
        description="Validate a scenario (TOML file or built-in preset) as 'railvib run' does "
                    "and print every input with the defaults filled in and its unit, the "
                    "derived quantities (train length, rail length and sleepers, simulated and "
                    "record durations, band range, ground model and its numerical settings) "
                    "and the warnings the inputs give. Nothing is simulated or written.",
    )
    what = chk.add_mutually_exclusive_group(required=True)
    what.add_argument("scenario", nargs="?", metavar="SCENARIO.toml", help="scenario file")
    what.add_argument("--preset", metavar="NAME", help="built-in scenario name")
    chk.set_defaults(handler=_run_check)

    run = sub.add_parser(
        "run",
        help="run a scenario (TOML file or built-in preset) through the hybrid method",
        description="Simulate the pass-by, couple the sleeper forces with the ground transfer "
                    "mobilities, evaluate the criteria and write DIR/ (CSV tables including "
                    "receivers.csv and bands_long.csv, results.npz, summary.json, PNG figures, "
                    "report.html and report.pdf; passby.npz and the histories with [outputs] "
                    "time_histories = true; map.csv and the map_*.png contour maps with "
                    "[receivers.grid]) atomically. An existing DIR is replaced only if it is "
                    "empty or a railvib output folder, unless --force. 'railvib check' shows what "
                    f"a scenario resolves to; 'railvib presets' lists the built-in scenarios; "
                    f"the scenario keys are in {SCENARIO_REFERENCE}.",
    )
    what = run.add_mutually_exclusive_group(required=True)
    what.add_argument("scenario", nargs="?", metavar="SCENARIO.toml", help="scenario file")
    what.add_argument("--preset", metavar="NAME", help="built-in scenario name")
    run.add_argument("--out", required=True, metavar="DIR", help="report folder to write")
    run.add_argument("--force", action="store_true",
                     help="replace DIR even if it is a non-empty folder railvib did not write "
                          "(a railvib output folder is always replaced, atomically)")
    run.add_argument("--quiet", action="store_true", help="no progress output")
    run.add_argument("--cache", metavar="CACHE_DIR",
                     help="folder caching between runs the time-domain pass-by (keyed by the "
                          "train, track, roughness and its seed, time step and lengths) and the "
                          "ground transfer functions (keyed by the ground, the sleeper and "
                          "receiver positions and the frequencies); optional, every entry is "
                          "checked, a damaged one is recomputed; 'railvib sweep --cache' shares it")
    run.add_argument("--workers", type=int, default=None, metavar="N",
                     help="processes for the ground evaluation (default: one per core)")
    run.set_defaults(handler=_run_scenario)
    from railvib.sweep.command import add_parser as add_sweep_parser

    add_sweep_parser(sub, EXIT_OK, EXIT_FAILURE)
    return parser


def _run_scenario(args) -> int:
    from railvib import run

    s = _load(args)
    from railvib import spectra
    from railvib.sweep.cache import StudyCache

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers = {args.workers}: must be >= 1")
    try:
        cache = StudyCache(args.cache) if args.cache else None
    except (ValueError, OSError) as exc:
        raise ValueError(f"--cache {args.cache}: {_one_line(exc)}") from None
    result = run.run_scenario(s, args.out, progress=not args.quiet, workers=args.workers, cache=cache,
                              force=args.force)
    levels = result.response.band_levels_passage
    if levels is None:
        levels = result.response.band_levels
    print(f"railvib run: {s.name}: wrote {args.out}")
    for name, xy, lv in zip(result.built.receiver_names, result.response.receivers, levels):
        overall = spectra.energy_sum_db(lv)
        print(f"  {name} (x = {xy[0]:g} m, y = {xy[1]:g} m): overall {overall:.1f} dB "
              f"re {result.response.reference:g} m/s")
    return EXIT_OK


def _load(args):
    from railvib import scenario

    return (scenario.builtin_scenario(args.preset) if args.preset
            else scenario.load_scenario(Path(args.scenario)))


def _run_check(args) -> int:
    from railvib.inspect_inputs import resolved_inputs

    print("\n".join(resolved_inputs(_load(args))))
    return EXIT_OK


def _run_presets(args) -> int:
    from railvib import scenario

    if args.show is not None:
        from railvib.inspect_inputs import preset_parameters

        print("\n".join(preset_parameters(args.show)))
        return EXIT_OK
    for category, names in scenario.list_presets().items():
        print(f"{category}: {', '.join(names) if names else '(none)'}")
    return EXIT_OK


def _run_example(args) -> int:
    from railvib import foundation_example as report

    result = report.foundation_example(args.out, speed=args.speed, fmin=args.fmin,
                                       fmax=args.fmax, wheel_load=args.wheel_load, force=args.force)
    key = result.summary["results"]

    def fmt(value, unit, spec=".1f"):
        return "n/a" if value is None else f"{value:{spec}} {unit}"

    print(f"railvib example: wrote {len(result.files)} files to {result.out_dir} "
          f"in {result.elapsed:.1f} s")
    print(f"  pinned-pinned (discrete midspan): "
          f"{fmt(key['pinned_pinned_frequency_discrete_midspan_hz'], 'Hz')}; "
          f"track resonance: {fmt(key['track_resonance_rail_and_sleeper_hz'], 'Hz')}; "
          f"K_H = {fmt(key['hertz']['stiffness_k_h_n_per_m'], 'N/m', '.3e')} "
          f"at {key['wheel_load_n'] / 1e3:.1f} kN")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Run the ``railvib`` command with ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors
        return exc.code if isinstance(exc.code, int) else (EXIT_OK if exc.code is None
                                                           else EXIT_USAGE)
    from railvib import _lifecycle

    prog = f"railvib {args.command}"
    with _lifecycle.handle_signals(lambda signum: _interrupted_line(prog, signum)):
        status = _handle(args, prog)
    if argv is None and status in _SIGNAL_STATUS and _lifecycle.stopped_by_signal():
        # The railvib command itself, stopped by a signal after its clean-up: end now
        # rather than spend a second tearing down the interpreter.
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(status)
    return status


_SIGNAL_STATUS = (128 + 2, 128 + 15)


def _interrupted_line(prog: str, signum: int) -> str:
    import signal

    what = "interrupted" if signum == signal.SIGINT else "terminated"
    return f"{prog}: {what} ({signal.Signals(signum).name}); no output written"


def _handle(args, prog: str) -> int:
    from railvib.errors import RailvibError

    try:
        return args.handler(args)
    except ValueError as exc:
        from railvib.scenario import ScenarioError

        text = str(exc) if isinstance(exc, ScenarioError) else _one_line(exc)
        print(f"{prog}: error: {text}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        print(f"{prog}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return EXIT_USAGE
    except RailvibError as exc:
        print(f"{prog}: numerical failure: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILURE
    except NotImplementedError as exc:  # a model or option this railvib does not have yet
        print(f"{prog}: not available: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILURE
    except RuntimeError as exc:  # e.g. an error raised by the Rust core
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (railvib._lifecycle.Interrupted)
        import signal

        signum = getattr(exc, "signum", signal.SIGINT)
        print(_interrupted_line(prog, signum), file=sys.stderr, flush=True)
        return 128 + signum


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
