"""``railvib sweep``: a local cluster, a bad study, and a scheduler with two workers started
as separate processes on loopback (identical results, bit for bit)."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from railvib.cli import main
from sweep_study import BASE, study_text

distributed = pytest.importorskip("distributed")
pytestmark = pytest.mark.filterwarnings("ignore:passby.time:UserWarning")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweepcli")
    (d / "base.toml").write_text(BASE)
    (d / "study.toml").write_text(study_text("base.toml", '"train.speed" = [10.0, 20.0]'))
    return d


def _records(out):
    recs = [json.loads(p.read_text()) for p in sorted((out / "cases").glob("*.json"))]
    return sorted((r["index"], r["band_levels"], r["band_levels_passage"], r["receivers"]) for r in recs)


@pytest.fixture(scope="module")
def local_run(files):
    status = main(["sweep", str(files / "study.toml"), "--out", str(files / "local"), "--workers", "1",
                   "--cache", str(files / "cache"), "--quiet"])
    return status, files / "local"


def test_sweep_command_writes_the_study(local_run, capsys):
    status, out = local_run
    assert status == 0
    for name in ("cases.csv", "bands.csv", "study.nc", "study.html", "study.json"):
        assert (out / name).is_file()
    assert len(list((out / "cases").glob("*.json"))) == 2
    summary = json.loads((out / "study.json").read_text())
    assert summary["tasks"]["ground"] == 1 and summary["failures"] == []


def test_a_bad_study_is_one_clear_message(files, capsys):
    bad = files / "bad.toml"
    bad.write_text('base = "base.toml"\n[grid]\n"train.sped" = [10.0]\n')
    assert main(["sweep", str(bad), "--out", str(files / "bad_out")]) == 2
    err = capsys.readouterr().err
    assert "railvib sweep: error:" in err and "did you mean 'speed'" in err
    assert not (files / "bad_out").exists()
    assert main(["sweep", str(files / "missing.toml"), "--out", str(files / "o")]) == 2
    assert "study file not found" in capsys.readouterr().err


def _start(args, env):
    return subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


@pytest.mark.slow
def test_a_scheduler_and_two_worker_processes_give_the_same_results(files, local_run, tmp_path):
    import railvib

    here = str(Path(railvib.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([here, os.environ.get("PYTHONPATH", "")]),
               RAILVIB_TASK_CORES="1",
               OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    sched_file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [_start(dask + ["--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                            "--scheduler-file", str(sched_file)], env)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        for name in ("0", "1"):
            procs.append(_start([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                 "--nthreads", "1", "--nworkers", "1", "--name", name,
                                 "--no-dashboard", "--host", "127.0.0.1"], env))
        with distributed.Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=120)
        out = tmp_path / "remote"
        assert main(["sweep", str(files / "study.toml"), "--out", str(out), "--scheduler", address,
                     "--quiet"]) == 0
        assert _records(out) == _records(local_run[1])
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs[::-1]:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _entries(folder):
    return sorted(p.name for p in folder.iterdir() if not p.name.startswith("."))


def test_cache_size_evicts_the_least_recently_used_entries_beyond_the_limit(files, local_run, tmp_path):
    from railvib.sweep import StudyCache

    full = files / "cache"  # the same study without a limit
    full_size = StudyCache(full).size_bytes()
    full_entries = _entries(full)
    assert len([n for n in full_entries if n.startswith("passby-") and n.endswith(".npz")]) == 2
    limit = full_size // 2
    cache = tmp_path / "cache"
    assert main(["sweep", str(files / "study.toml"), "--out", str(tmp_path / "out"), "--workers", "1",
                 "--cache", str(cache), "--cache-size", str(limit), "--quiet"]) == 0
    kept = _entries(cache)
    assert StudyCache(cache).size_bytes() <= limit < full_size
    assert set(kept) < set(full_entries)  # some entries evicted, no other file
    # The case results, written last, are the most recently used: they stay.
    assert {n for n in full_entries if n.startswith("case-")} <= set(kept)
    assert _records(tmp_path / "out") == _records(local_run[1])  # the results do not change


@pytest.mark.parametrize("value", ["5XB", "-1MB", "0", "lots"])
def test_a_bad_cache_size_names_the_flag_the_value_and_what_is_allowed(files, capsys, value):
    assert main(["sweep", str(files / "study.toml"), "--out", str(files / "never"), "--cache",
                 str(files / "c2"), f"--cache-size={value}"]) == 2
    err = capsys.readouterr().err
    assert f"--cache-size '{value}': must be a size > 0 such as 500MB, 2GB" in err and "KiB" in err
    assert not (files / "never").exists()


def test_cache_size_units():
    from railvib.sweep.command import parse_size

    assert [parse_size(t) for t in ("500MB", "2GB", "1.5GiB", "4096", "1e6", "64 kB")] == [
        500_000_000, 2_000_000_000, 3 * 2**29, 4096, 1_000_000, 64_000]
    with pytest.raises(ValueError, match="needs --cache DIR"):
        from railvib.sweep.command import _run
        import argparse

        _run(argparse.Namespace(workers=None, scheduler=None, study="x.toml", cache=None, cache_size="1GB",
                                out="o", quiet=True), 0, 1)
