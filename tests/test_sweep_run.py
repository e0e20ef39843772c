"""Running studies on dask.distributed: shared work computed once, the cache, resuming,
failures, and identical results whatever the number of workers."""

import importlib.util
import json
import re
import shutil
import time

import numpy as np
import pytest

from railvib import sweep
from sweep_study import BASE, study_text

distributed = pytest.importorskip("distributed")

# The small study's record is shorter than the passage time (a warning per case).
pytestmark = pytest.mark.filterwarnings("ignore:passby.time:UserWarning")

SPEEDS = '"train.speed" = [10.0, 13.9, 20.0]'


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "base.toml"
    path.write_text(BASE)
    return path


@pytest.fixture(scope="module")
def client():
    cluster = sweep.local_cluster(1)
    try:
        c = distributed.Client(cluster)
        try:
            yield c
        finally:
            c.close()
    finally:
        cluster.close()


@pytest.fixture(scope="module")
def first(base, client, tmp_path_factory):
    folder = tmp_path_factory.mktemp("first")
    study = sweep.load_study(study_text(base, SPEEDS))
    result = sweep.run(study, client=client, cache=folder / "cache", out_dir=folder / "out", progress=False)
    return study, result, folder


def _levels(result):
    return [(c.index, c.band_levels, c.band_levels_passage, c.receivers) for c in result.cases]


def test_three_speeds_on_one_ground_compute_the_ground_once(first):
    study, result, folder = first
    assert not result.failures
    assert result.tasks == {"passby": 3, "frequencies": 3, "ground": 1, "coupling": 3}
    assert result.computed == {"ground": 1, "passby": 3}
    assert [c.parameters["train.speed"] for c in result.cases] == [10.0, 13.9, 20.0]
    out = folder / "out"
    for name in ("cases.csv", "bands.csv", "study.nc", "study.html", "study.json"):
        assert (out / name).is_file(), name
    lines = (out / "cases.csv").read_text().splitlines()
    assert lines[0].startswith("case,train.speed [m/s],receiver,")
    assert len(lines) == 1 + 3 * 2  # case x receiver
    assert len((out / "bands.csv").read_text().splitlines()) == 1 + 3 * 2 * len(result.cases[0].band_nominal)
    # Faster trains: louder at 4 m (the levels differ between cases, so the columns are the cases').
    overall = [c.receivers[0]["overall_level_db"] for c in result.cases]
    assert overall[0] < overall[1] < overall[2]


def test_a_case_equals_railvib_run_of_its_scenario(first):
    from railvib import run

    study, result, _ = first
    case = study.cases[1]
    single = run.run_scenario(case.scenario, None, progress=False, workers=1)
    # The ground is evaluated at the union of the cases' frequencies: the same numbers
    # to within round-off of the layered model's integration.
    assert np.max(np.abs(np.array(result.cases[1].band_levels) - single.response.band_levels)) < 1e-4
    assert np.max(np.abs(np.array(result.cases[1].band_levels_passage)
                         - single.response.band_levels_passage)) < 1e-4


def test_two_local_workers_give_the_same_results_bit_for_bit(first, base, capsys):
    study, result, _ = first
    two = sweep.run(study, workers=2)  # its own LocalCluster, closed at the end
    assert two.tasks == result.tasks
    assert _levels(two) == _levels(result)
    err = capsys.readouterr().err
    assert "on 2 workers; dashboard: http://" in err  # the dashboard address
    assert "railvib sweep: 100.0 % (3 of 3 cases, 0 failed, 10 of 10 tasks)" in err
    # one progress line for the study: cases and tasks done, the time left
    assert re.search(r"railvib sweep:  33\.3 % \(1 of 3 cases, 0 failed, \d+ of 10 tasks\), [0-9.]+ s, "
                     r"about \d+ s left", err), err


def test_a_repeated_study_is_served_from_the_cache(first, client):
    study, result, folder = first
    again = sweep.run(study, client=client, cache=folder / "cache", progress=False)
    assert again.cached == 3 and again.computed == {"ground": 0, "passby": 0}
    assert again.tasks == {"passby": 0, "frequencies": 0, "ground": 0, "coupling": 0}
    assert _levels(again) == _levels(result)
    assert again.seconds < result.seconds / 20, (again.seconds, result.seconds)


def test_corrupted_cache_entries_are_detected_reported_once_and_recomputed(first, client, tmp_path):
    study, result, folder = first
    cache = tmp_path / "cache"
    shutil.copytree(folder / "cache", cache)
    ground = [p for p in cache.glob("*.npz") if not p.name.startswith("passby-")]
    passby = sorted(cache.glob("passby-*.npz"))
    cases = sorted(cache.glob("case-*.json"))
    assert len(ground) == 1 and len(passby) == 3 and len(cases) == 3
    ground[0].write_bytes(ground[0].read_bytes()[:100])  # truncated
    data = bytearray(passby[0].read_bytes())
    data[-10] ^= 0xFF  # one flipped byte
    passby[0].write_bytes(bytes(data))
    cases[0].write_text(cases[0].read_text().replace('"band_levels": [[', '"band_levels": [[1', 1))
    for p in cases[1:]:
        p.unlink()
    with pytest.warns(RuntimeWarning, match="corrupted") as warned:
        fixed = sweep.run(study, client=client, cache=cache, progress=False)
    assert sorted(fixed.corrupted) == sorted(str(p) for p in (ground[0], passby[0], cases[0]))
    reports = [str(w.message) for w in warned if str(w.message).startswith("cache entry")]
    assert len(reports) == 3, reports  # once each
    assert fixed.computed == {"ground": 1, "passby": 1} and fixed.cached == 0
    assert _levels(fixed) == _levels(result)
    clean = sweep.run(study, client=client, cache=cache, progress=False)  # the entries were replaced
    assert clean.cached == 3 and not clean.corrupted


def test_a_rerun_resumes_with_the_missing_cases_only(first, client, tmp_path, capsys):
    study, result, folder = first
    out = tmp_path / "out"
    shutil.copytree(folder / "out", out)
    (out / "cases" / f"{study.cases[2].key}.json").unlink()
    cache = tmp_path / "cache"  # the grounds and pass-bys, not the case results
    shutil.copytree(folder / "cache", cache, ignore=shutil.ignore_patterns("case-*"))
    resumed = sweep.run(study, client=client, out_dir=out, cache=cache, progress=True)
    assert resumed.resumed == 2
    # The dashboard of the user's client: its address printed, and it answers there.
    err = capsys.readouterr().err
    link = re.search(r"1 of 3 cases to run on 1 workers; dashboard: (http://\S+)", err)
    assert link and link.group(1) == client.dashboard_link, err
    import urllib.request

    with urllib.request.urlopen(link.group(1), timeout=30) as page:
        assert page.status == 200 and b"Dask" in page.read()
    # One coupling; the ground at the frequencies of the whole study, found in the cache.
    assert resumed.tasks == {"passby": 3, "frequencies": 3, "ground": 1, "coupling": 1}
    assert resumed.computed == {"ground": 0, "passby": 0}
    assert _levels(resumed) == _levels(result)
    assert json.loads((out / "study.json").read_text())["finished"] == 3


def test_a_failed_case_is_reported_with_its_parameters_and_the_others_finish(base, monkeypatch):
    from railvib import timedomain

    real = timedomain.simulate

    def failing(*args, speed, **kw):
        if speed == 13.9:
            raise RuntimeError("the time stepping diverged")
        return real(*args, speed=speed, **kw)

    monkeypatch.setattr(timedomain, "simulate", failing)  # in-process workers see the patch
    study = sweep.load_study(study_text(base, SPEEDS))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as c:
        result = sweep.run(study, client=c, progress=False)
    assert [case.index for case in result.cases] == [0, 2]
    [failure] = result.failures
    assert failure.index == 1 and failure.parameters == {"train.speed": 13.9}
    assert failure.error == "pass-by: RuntimeError: the time stepping diverged"


def test_the_outputs_are_tidy_tables_a_netcdf_file_and_a_page(first):
    from scipy.io import netcdf_file

    study, result, folder = first
    out = folder / "out"
    header = (out / "cases.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["case", "train.speed [m/s]", "receiver"]
    for col in ("overall_level [dB re 1e-09 m/s]", "overall_wm_weighted_level [dB re 1e-09 m/s]",
                "iso2631_1989_margin [dB]", "fta_value [VdB re 1 micro-inch/s]", "fta_margin [dB]"):
        assert col in header
    row = (out / "cases.csv").read_text().splitlines()[1].split(",")
    assert float(row[header.index("overall_level [dB re 1e-09 m/s]")]) == pytest.approx(
        result.cases[0].receivers[0]["overall_level_db"], abs=1e-6)
    with netcdf_file(out / "study.nc", "r", mmap=False) as nc:
        assert nc.dimensions == {"case": 3, "receiver": 2, "band": len(result.cases[0].band_nominal),
                                 "train.speed": 3}
        assert nc.variables["parameter_0"].long_name == b"train.speed"
        assert nc.variables["parameter_0"].units == b"m/s"
        assert list(nc.variables["parameter_0"][:]) == [10.0, 13.9, 20.0]
        assert nc.variables["velocity_level"].dimensions == ("case", "receiver", "band")
        assert np.array_equal(nc.variables["velocity_level"][1], np.array(result.cases[1].band_levels))
        assert nc.variables["fta_margin"].units == b"dB"
    page = (out / "study.html").read_text()
    assert '<img src="level_vs_0.png"' in page and "Worst cases" in page
    assert (out / "level_vs_0.png").stat().st_size > 1000
    # The worst case listed first: the largest criterion margin (the fastest train at 4 m).
    first_row = page.split("Worst cases")[1].split("<tr><td>")[1]
    assert first_row.startswith("2</td><td>train.speed = 20</td><td>y=4 m")


@pytest.mark.slow
def test_a_worker_killed_mid_study_loses_no_case(base, tmp_path):
    import os
    import signal
    import threading

    study = sweep.load_study(study_text(base, '"train.speed" = [10.0, 12.0, 13.9, 16.0, 20.0]'))
    cache = tmp_path / "cache"
    cluster = sweep.local_cluster(2)
    try:
        with distributed.Client(cluster) as c:
            out = {}
            t = threading.Thread(target=lambda: out.update(result=sweep.run(
                study, client=c, cache=cache, out_dir=tmp_path / "out", progress=False)))
            t.start()
            deadline = time.monotonic() + 120
            while not list(cache.glob("passby-*.json")) and time.monotonic() < deadline:
                time.sleep(0.05)  # the first pass-by is done: the study is under way
            victim = next(iter(cluster.workers.values()))
            os.kill(victim.process.pid, signal.SIGKILL)
            t.join(600)
            assert not t.is_alive()
            # The lost tasks were retried: the scheduler sent some task to a worker twice
            # (the one running on the killed worker, or whose result only it held).
            sent = [str(t.key) for t in cluster.scheduler.transition_log if t.finish == "processing"]
            retried = {key for key in sent if sent.count(key) > 1}
            assert retried, "no task was run again after the worker was killed"
            assert len(c.scheduler_info(n_workers=-1)["workers"]) >= 1
    finally:
        cluster.close()
    result = out["result"]
    assert not result.failures
    assert [r.index for r in result.cases] == list(range(5))
    lines = (tmp_path / "out" / "cases.csv").read_text().splitlines()[1:]
    assert len(lines) == 5 * 2 and len(set(lines)) == 10  # every case x receiver once


def test_realisations_average_as_the_averaged_cross_spectral_matrix(base, client, tmp_path):
    from railvib import hybrid, run
    from railvib.sweep.outputs import realisation_means

    study = sweep.load_study(f'base = "{base}"\nrealisations = 2\n[grid]\n"train.speed" = [13.9]\n')
    result = sweep.run(study, client=client, out_dir=tmp_path / "out", progress=False)
    [row0, row1] = realisation_means(result)  # one case, two receivers
    assert row0["realisations"] == 2 and row0["parameters"] == {"train.speed": 13.9}
    # Independently: S_ww = Y^H <S_FF> Y from the two pass-bys' forces and one mobility.
    runs = [run.run_scenario(c.scenario, None, progress=False, workers=1) for c in study.cases]
    r0 = runs[0].response
    F = np.stack([hybrid.force_spectra(x.passby.time, x.passby.sleeper_force_total,
                                       n_fft=r0.inputs["n_fft"])[1] for x in runs])
    f_all = hybrid.force_spectra(runs[0].passby.time, runs[0].passby.sleeper_force_total,
                                 n_fft=r0.inputs["n_fft"])[0]
    sel = np.searchsorted(f_all, r0.frequency)
    S = np.mean([np.einsum("if,jf->fij", Fk[:, sel].conj(), Fk[:, sel]) for Fk in F], axis=0) / r0.duration
    psd = hybrid.receiver_psd(None, r0.mobility, S_FF=S, method="full")
    levels = hybrid.band_velocity_levels(r0.frequency, psd, r0.bands, r0.reference)
    levels += hybrid.passage_time_correction_db(r0.duration, runs[0].built.train.length, 13.9)
    # (a mean of the dB levels instead would be off by 0.018 dB in one band here).  The
    # study evaluates its ground 8 frequencies per block, a plain run 64: the shared
    # wavenumber grids differ, which moves the levels by up to 3e-6 dB (measured), so the
    # check is to 1e-4 dB, still 180 times finer than the wrong average.
    assert np.max(np.abs(row0["band_levels"] - levels[0])) < 1e-4
    assert np.max(np.abs(row1["band_levels"] - levels[1])) < 1e-4
    assert row0["overall_min_db"] <= row0["overall_level_db"] <= row0["overall_max_db"]
    assert (tmp_path / "out" / "realisations.csv").is_file()


def test_a_ground_is_spread_over_the_workers_in_whole_blocks(base):
    """Its frequency blocks run as parts on the workers; the receptances are those of one
    serial evaluation, bit for bit (each block holds the same frequencies)."""
    from railvib.sweep import execute as ex
    from railvib.sweep.cache import passby_key

    study = sweep.load_study(study_text(base, SPEEDS))
    requests = []
    for case in study.cases:
        pb = ex.passby_task(case.scenario, passby_key(case.scenario), None)
        requests.append(ex.frequencies_task(pb, case.scenario))
    serial = ex.ground_task(study.cases[0].scenario, requests, None)
    [(f, alpha)] = serial.tables.values()
    assert f.size > hybrid_chunk() * ex.GROUND_PART_BLOCKS  # more than one part
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as c:
        with distributed.get_task_stream(c) as stream:
            spread = c.submit(ex.ground_task, study.cases[0].scenario, requests, None, pure=False).result()
    parts = [t for t in stream.data if str(t["key"]).startswith("groundpart-")]
    n_parts = -(-f.size // (hybrid_chunk() * ex.GROUND_PART_BLOCKS))
    assert len(parts) == n_parts >= 2
    [(f2, alpha2)] = spread.tables.values()
    assert np.array_equal(f2, f) and np.array_equal(alpha2, alpha)


def hybrid_chunk():
    from railvib import hybrid

    return hybrid.GROUND_CHUNK


def test_the_netcdf_file_has_the_study_dimensions(first):
    from scipy.io import netcdf_file

    study, result, folder = first
    with netcdf_file(folder / "out" / "study.nc", "r", mmap=False) as nc:
        grid = nc.variables["velocity_level_grid"]
        assert grid.dimensions == ("train.speed", "receiver", "band")
        assert list(nc.variables["train.speed"][:]) == [10.0, 13.9, 20.0]
        assert nc.variables["train.speed"].units == b"m/s"
        assert np.array_equal(grid[2], np.array(result.cases[2].band_levels_passage))


def test_a_grid_of_names_zipped_cases_and_realisations_in_the_netcdf_file(base, client, tmp_path):
    from scipy.io import netcdf_file

    study = sweep.load_study(f'base = "{base}"\nrealisations = 2\n[grid]\n"ground.preset" = ["soft", "stiff"]\n'
                             '[cases]\n"train.speed" = [12.0]\n')
    assert study.axes == (("ground.preset", ("soft", "stiff")), ("cases", (0,)), ("roughness.seed", (3, 4)))
    result = sweep.run(study, client=client, out_dir=tmp_path / "out", progress=False)
    assert result.tasks["ground"] == 2 and result.tasks["passby"] == 2  # the soil leaves the pass-by
    with netcdf_file(tmp_path / "out" / "study.nc", "r", mmap=False) as nc:
        grid = nc.variables["velocity_level_grid"]
        assert grid.dimensions == ("ground.preset", "cases", "roughness.seed", "receiver", "band")
        assert [b"".join(row).decode() for row in nc.variables["ground.preset"][:]] == ["soft", "stiff"]
        assert list(nc.variables["roughness.seed"][:]) == [3.0, 4.0]
        assert np.array_equal(grid[1, 0, 0], np.array(result.cases[2].band_levels_passage))
    header, rows = _csv_table(tmp_path / "out" / "cases.csv")  # the names as they are, unquoted
    assert [r[[h[0] for h in header].index("ground.preset")] for r in rows] == ["soft"] * 4 + ["stiff"] * 4
    # Read as a user would, with xarray: every varied parameter a named coordinate with its
    # values, the string one as labels to select by.
    xr = pytest.importorskip("xarray")
    with xr.open_dataset(tmp_path / "out" / "study.nc") as ds:
        levels = ds["velocity_level_grid"]
        assert levels.dims == ("ground.preset", "cases", "roughness.seed", "receiver", "band")
        assert {"ground.preset", "roughness.seed"} <= set(ds.indexes)
        assert ds["ground.preset"].values.tolist() == ["soft", "stiff"]
        assert ds["roughness.seed"].values.tolist() == [3.0, 4.0]
        assert "train.speed" in levels.coords and levels["train.speed"].dims == ("cases",)
        assert levels["train.speed"].values.tolist() == [12.0] and ds["train.speed"].units == "m/s"
        stiff = levels.sel({"ground.preset": "stiff", "roughness.seed": 3.0}).isel(cases=0)
        assert np.array_equal(stiff.values, np.array(result.cases[2].band_levels_passage))
        # and along the case dimension, the string parameter as labels too
        by_case = {ds[v].long_name: ds[v].values.tolist() for v in ds.data_vars if v.startswith("parameter_")}
        assert by_case["ground.preset"] == ["soft", "soft", "stiff", "stiff"]
        assert by_case["train.speed"] == [12.0] * 4
    assert len((tmp_path / "out" / "realisations.csv").read_text().splitlines()) == 1 + 2 * 2
    if importlib.util.find_spec("pyarrow") is not None:
        means = _assert_parquet_equals_csv(tmp_path / "out" / "realisations.csv",
                                           tmp_path / "out" / "realisations.parquet")
        assert str(means.schema.field("realisations").type) == "int64"


def test_the_frequency_plan_neither_transforms_the_forces_nor_builds_the_roughness(base, monkeypatch):
    """The plan asks only what the ground will be asked for: the force spectrum's transform
    (the coupling's) and the roughness spectrum (the pass-by's) are not repeated there."""
    from railvib import hybrid, roughness
    from railvib.sweep import execute as ex
    from railvib.sweep.cache import passby_key

    study = sweep.load_study(study_text(base, '"train.speed" = [13.9]'))
    case = study.cases[0]
    pb = ex.passby_task(case.scenario, passby_key(case.scenario), None)
    calls = []
    real_fft, real_ore = hybrid.force_spectra, roughness.ore_spectrum
    monkeypatch.setattr(hybrid, "force_spectra", lambda *a, **k: calls.append("fft") or real_fft(*a, **k))
    monkeypatch.setattr(roughness, "ore_spectrum", lambda *a, **k: calls.append("ore") or real_ore(*a, **k))
    plan = ex.frequencies_task(pb, case.scenario)
    assert calls == []
    # ... and it plans the frequencies the coupling then asks for: the coupling on the planned
    # table succeeds (the tabulated ground refuses any frequency or position not planned).
    table = ex.ground_task(case.scenario, [plan], None)
    result = ex.coupling_task(pb, table, case.scenario, 0, case.key, case.parameters)
    assert calls.count("fft") == 1
    assert np.all(np.isfinite(result.band_levels))


def _csv_table(path):
    import csv

    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header = [(h.split(" [", 1)[0], h.split(" [", 1)[1][:-1] if " [" in h else "") for h in rows[0]]
    return header, rows[1:]


def _assert_parquet_equals_csv(csv_path, parquet_path):
    """The same columns (names, units), rows and values (each value written as the CSV
    writes it: 10 significant digits; an empty field a level of -inf dB)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from railvib.io import _format

    header, rows = _csv_table(csv_path)
    table = pq.read_table(parquet_path)
    assert [(f.name, f.metadata[b"unit"].decode()) for f in table.schema] == header
    assert table.num_rows == len(rows) > 0
    for j, f in enumerate(table.schema):
        values = table.column(j).to_pylist()
        cells = [r[j] for r in rows]
        if pa.types.is_string(f.type):
            assert values == cells, f.name
        elif pa.types.is_int64(f.type):
            assert [str(float(v)) for v in values] == [str(float(c)) for c in cells], f.name
        else:
            assert pa.types.is_float64(f.type), (f.name, f.type)
            assert [_format(v) for v in values] == cells, f.name
    return table


def test_the_parquet_tables_equal_the_csv_tables(first):
    pytest.importorskip("pyarrow")
    study, result, folder = first
    out = folder / "out"
    cases = _assert_parquet_equals_csv(out / "cases.csv", out / "cases.parquet")
    bands = _assert_parquet_equals_csv(out / "bands.csv", out / "bands.parquet")
    types = {f.name: str(f.type) for f in cases.schema}
    assert types["case"] == "int64" and types["receiver"] == "string"
    assert types["train.speed"] == types["overall_level"] == "double"
    assert cases.schema.field("train.speed").metadata[b"unit"] == b"m/s"
    assert cases.column("case").to_pylist() == [0, 0, 1, 1, 2, 2]
    assert bands.num_rows == 3 * 2 * len(result.cases[0].band_nominal)
    # every bit of the levels (the CSV has 10 digits): the judged basis, case 0, first receiver
    from railvib.sweep.outputs import _judged

    n_b = len(result.cases[0].band_nominal)
    assert bands.column("velocity_level").to_pylist()[:n_b] == list(_judged(result.cases[0])[0])


def test_without_pyarrow_the_csv_tables_are_written_and_the_parquet_ones_said_missing(first, tmp_path,
                                                                                      monkeypatch):
    from railvib.sweep import outputs

    study, result, _ = first
    monkeypatch.setattr(outputs, "parquet_available", lambda: False)
    out = result.write(tmp_path / "out")
    assert (out / "cases.csv").is_file() and not list(out.glob("*.parquet"))
    notes = json.loads((out / "study.json").read_text())["notes"]
    assert notes == [outputs.NO_PARQUET] and "pyarrow is not installed" in notes[0]


@pytest.mark.slow
def test_36_cases_on_3_soils_compute_3_grounds_and_the_repeat_comes_from_the_cache(base, tmp_path):
    """3 speeds x 3 soils x 2 pad stiffnesses x 2 seeds: 3 ground tasks (one per soil), 12
    pass-bys (speed, pad, seed; not the soil), 36 couplings; again from the cache >= 20x faster."""
    study = sweep.load_study(f'base = "{base}"\nrealisations = 2\n[grid]\n"train.speed" = [10.0, 13.9, 20.0]\n'
                             '"ground.preset" = ["soft", "stiff", "two_layer"]\n'
                             '"track.pad.stiffness" = [1.0e8, 2.0e8]\n')
    assert len(study.cases) == 36
    cluster = sweep.local_cluster(2)
    try:
        with distributed.Client(cluster) as c:
            with distributed.get_task_stream(c) as stream:
                cold = sweep.run(study, client=c, cache=tmp_path / "cache", progress=False)
            warm = sweep.run(study, client=c, cache=tmp_path / "cache", progress=False)
    finally:
        cluster.close()
    assert not cold.failures and len(cold.cases) == 36
    assert cold.tasks == {"passby": 12, "frequencies": 36, "ground": 3, "coupling": 36}
    ran = [str(t["key"]).split("-", 1)[0] for t in stream.data]
    assert ran.count("ground") == 3 and ran.count("passby") == 12 and ran.count("coupling") == 36
    assert cold.computed == {"ground": 3, "passby": 12}
    assert warm.cached == 36 and warm.computed == {"ground": 0, "passby": 0}
    assert _levels(warm) == _levels(cold)
    assert warm.seconds * 20 < cold.seconds, (warm.seconds, cold.seconds)


def test_the_default_cluster_runs_with_little_background_work(client):
    """The profiler off, the watchdog, system monitor and memory checks slower in railvib's own
    cluster (their CPU time grows with the wall time), and the caller's Dask settings untouched."""
    import dask

    from railvib.sweep.execute import QUIET_CLUSTER

    for name, value in QUIET_CLUSTER.items():
        assert set(client.run(dask.config.get, name).values()) == {value}, name
    assert dask.config.get("distributed.worker.profile.enabled") is True
    assert dask.config.get("distributed.admin.tick.interval") == "20ms"
