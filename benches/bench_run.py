"""Wall and CPU time of ``railvib run --preset NAME --out DIR`` end to end, JSON on stdout.

Each repeat runs the command twice in a fresh interpreter (a subprocess, as a user
would), with a fresh output folder and a fresh ``--cache`` folder: first with
everything computed (``computed``), then again with the pass-by and the ground
from the cache (``cached``).  Per run: the wall time, the CPU time of the
process and its children (user + system), the peak RSS of the largest process,
and when each stage ended, from the arrival of its progress line: the start
(imports, parsing, the scenario built), the pass-by, the ground and coupling,
the report.  The summary gives ``[median, min, max]`` of each over the repeats,
with the machine's load average before and after.

Run: python3 benches/bench_run.py [out.json] [--preset soft_regular] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


#: Progress lines that end a stage: (name, start of the line).  The time at which each
#: line arrives, from the start of the subprocess, gives the stages' wall times.
MARKS = (("start_s", "railvib: scenario "), ("passby_at_s", "railvib: pass-by done in"),
         ("compute_at_s", "railvib: writing "), ("done_at_s", "railvib: done in"))


def run_once(preset: str, out: Path, cache: Path) -> dict:
    """One ``railvib run`` in a subprocess: wall, CPU (user + sys of the child and its
    workers), peak RSS, and when each stage ended (its progress line arrived)."""
    t0 = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-m", "railvib.cli", "run", "--preset", preset, "--out",
                              str(out), "--cache", str(cache)], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    assert child.stderr is not None
    marks: dict = {}
    stderr = []
    for line in child.stderr:
        stderr.append(line)
        for name, start in MARKS:
            if line.startswith(start) and name not in marks:
                marks[name] = round(time.perf_counter() - t0, 2)
    _, status, usage = os.wait4(child.pid, 0)  # this child's resources (with its workers')
    wall = time.perf_counter() - t0
    child.returncode = os.waitstatus_to_exitcode(status)
    text = "".join(stderr)
    if child.returncode != 0:
        raise RuntimeError(f"railvib run exited with {child.returncode}: {text[-2000:]}")
    result = {"wall_s": round(wall, 2), "cpu_s": round(usage.ru_utime + usage.ru_stime, 2),
              "max_rss_mb": round(usage.ru_maxrss / 1024.0)}  # Linux: kB
    result.update({name: marks.get(name) for name, _ in MARKS})
    if None not in (marks.get("passby_at_s"), marks.get("compute_at_s"), marks.get("start_s")):
        result["passby_s"] = round(marks["passby_at_s"] - marks["start_s"], 2)
        result["ground_and_coupling_s"] = round(marks["compute_at_s"] - marks["passby_at_s"], 2)
        result["report_s"] = round(wall - marks["compute_at_s"], 2)
    result["passby_cached"] = "pass-by: from the cache" in text
    return result


def spread(runs: list[dict]) -> dict:
    """``[median, min, max]`` of every number of the runs."""
    out = {}
    for name in runs[0]:
        values = [r.get(name) for r in runs]
        values = [x for x in values if isinstance(x, (int, float)) and not isinstance(x, bool)]
        if values:
            out[name] = [round(statistics.median(values), 2), min(values), max(values)]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", nargs="?", help="also write the JSON here")
    ap.add_argument("--preset", default="soft_regular", help="built-in scenario (default: soft_regular)")
    ap.add_argument("--repeats", type=int, default=3, help="computed + cached pairs (default: 3)")
    args = ap.parse_args()
    load_before = os.getloadavg()
    runs: dict[str, list[dict]] = {"computed": [], "cached": []}
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory(prefix="bench_run_") as tmp:
            cache = Path(tmp) / "cache"
            runs["computed"].append(run_once(args.preset, Path(tmp) / "computed", cache))
            runs["cached"].append(run_once(args.preset, Path(tmp) / "cached", cache))
    result = {"benchmark": f"railvib run --preset {args.preset}, end to end (subprocess)",
          "cpus": os.cpu_count(), "load_average_before": [round(x, 2) for x in load_before],
          "load_average_after": [round(x, 2) for x in os.getloadavg()],
          "summary": {kind: spread(r) for kind, r in runs.items()}, "runs": runs}
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
