"""Time of the run report (``railvib.report.write_run_report``), JSON on stdout.

The scenario runs once (the ground from ``--cache`` when it holds it); then, each
``--repeats`` times: every figure made and saved on its own in this process
(``make_s``, ``save_s``), all figures drawn as the report draws them
(:func:`railvib.report.render.rendering`, ``--workers``), the PDF printed from
report.html (Chromium, or the matplotlib layout without it) and the whole report
folder.  Times are wall (``wall_s``) and CPU (``cpu_s``: this process and its
children, the workers and Chromium); each as min / median / max over the repeats.
The load average is printed before and after: on a shared machine the wall times
mean little when it is above the number of cores.

Run: python3 benches/bench_report.py [--preset soft_regular] [--cache DIR] [--repeats 3] [--workers N]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import tempfile
import time
from pathlib import Path

from railvib import hybrid, plots, run, scenario
from railvib import report as rep
from railvib.report import figures, mapsection, pdf, render
from railvib.report.data import _judged_levels


def _cpu() -> float:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _timed(fn) -> tuple[float, float]:
    t, c = time.perf_counter(), _cpu()
    fn()
    return time.perf_counter() - t, _cpu() - c


def _spread(values: list[float]) -> dict:
    s = sorted(values)
    return {"min": round(s[0], 3), "median": round(s[len(s) // 2], 3), "max": round(s[-1], 3)}


def _stats(pairs: list[tuple[float, float]]) -> dict:
    return {"wall_s": _spread([w for w, _ in pairs]), "cpu_s": _spread([c for _, c in pairs])}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="soft_regular", help="built-in scenario (default soft_regular)")
    ap.add_argument("--cache", default=None, help="ground cache folder (default: computed in memory)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", type=int, default=1,
                    help="figure processes (default 1, the report's default: this process; 0: one per core)")
    args = ap.parse_args()
    args.workers = args.workers or None
    cache = hybrid.GroundCache(args.cache) if args.cache else hybrid.GroundCache()
    t0 = time.perf_counter()
    result = run.run_scenario(scenario.builtin_scenario(args.preset), None, progress=False, cache=cache)
    run_s = time.perf_counter() - t0
    levels, basis, passage = _judged_levels(result)
    jobs = figures.figure_jobs(result, levels, basis, passage)
    map_info = mapsection.map_summary(result)
    if map_info is not None:
        jobs += mapsection.figure_jobs(result, map_info)
    load_before = os.getloadavg()
    per_figure: dict[str, dict[str, list]] = {job.name: {"make": [], "save": []} for job in jobs}
    drawn, printed, whole = [], [], []
    engine = None
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeats):
            folder = Path(tmp) / f"figures{i}"
            folder.mkdir()
            for job in jobs:
                made = {}
                per_figure[job.name]["make"].append(_timed(lambda: made.update(fig=job.make())))
                per_figure[job.name]["save"].append(
                    _timed(lambda: plots.save_figure(made["fig"], folder / job.name, dpi=figures.FIGURE_DPI)))

            def draw_all(folder=folder):
                with render.rendering(jobs, folder, dpi=figures.FIGURE_DPI, workers=args.workers):
                    pass

            drawn.append(_timed(draw_all))
            out = Path(tmp) / f"report{i}"
            whole.append(_timed(lambda: rep.write_run_report(result, out, workers=args.workers)))
            made_pdf = {}
            printed.append(_timed(lambda: made_pdf.update(pdf.write_pdf(
                out / "report.html", Path(tmp) / f"print{i}.pdf", text=["(not used by Chromium)"],
                title="bench", figures=[]))))
            engine = made_pdf.get("engine")
    print(json.dumps({
        "benchmark": "run report (figures, PDF, whole folder)", "scenario": args.preset,
        "machine": platform.machine(), "cpus": os.cpu_count(), "repeats": args.repeats,
        "workers": render.worker_count(args.workers, len(jobs)),
        "load_average_before": [round(v, 2) for v in load_before],
        "load_average_after": [round(v, 2) for v in os.getloadavg()],
        "run_without_report_s": round(run_s, 2),
        "per_figure_in_this_process": {name: {"make": _stats(v["make"]), "save": _stats(v["save"])}
                                       for name, v in per_figure.items()},
        "all_figures": _stats(drawn),
        "pdf": {"engine": engine, **_stats(printed)},
        "write_run_report": _stats(whole),
    }, indent=1))


if __name__ == "__main__":
    main()
