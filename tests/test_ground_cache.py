"""The on-disk ground cache never returns a wrong or broken entry: it checks each entry
against its record (key, railvib version, shape, dtype, SHA-256), warns once naming the
file, recomputes and replaces it."""

import json
import warnings

import numpy as np
import pytest

from railvib import cli, hybrid
from railvib.ground.base import GroundModel

from small_scenario import CRITERIA_LINE, edit  # noqa: E402 (tests/ is on the path)


class WaveGround(GroundModel):
    """Y = 1j w alpha = y0 exp(-i w r / c) / sqrt(1 + r) (m/s/N); counts its evaluations."""

    calls = 0

    def __init__(self, y0=1e-7, c=150.0):
        self.y0, self.c = y0, c

    def __repr__(self):
        return f"WaveGround(y0={self.y0!r}, c={self.c!r})"

    def transfer_receptance(self, f, x, y, component="zz"):
        WaveGround.calls += 1
        r = np.hypot(np.asarray(x, float), np.asarray(y, float))
        w = 2 * np.pi * np.asarray(f, float)[:, None]
        return self.y0 * np.exp(-1j * w * r[None, :] / self.c) / np.sqrt(1.0 + r[None, :]) / (1j * w)


F = np.linspace(10.0, 50.0, 30)
XS = np.arange(0.0, 10.0, 1.0)
RECEIVERS = [(5.0, 4.0)]


def mobilities(cache):
    return hybrid.ground_mobilities(WaveGround(), F, XS, RECEIVERS, cache=cache, frequency_step=0)


def level_db(Y):
    """Overall level of a mobility array, dB (the quantity a x10 error moves by 20 dB)."""
    return 10 * np.log10(np.sum(np.abs(Y) ** 2))


@pytest.fixture
def filled(tmp_path):
    """A cache folder with one good entry, the mobilities it holds, and the entry's path."""
    folder = tmp_path / "cache"
    reference = mobilities(hybrid.GroundCache(folder))
    (entry,) = folder.glob("*.npz")
    return folder, reference, entry


def test_entry_is_a_checked_record(filled):
    folder, reference, entry = filled
    import railvib

    with np.load(entry) as data:
        record = json.loads(str(data["record"]))
        values = data["receptance"]
    assert record["railvib_version"] == railvib.__version__
    assert record["shape"] == [F.size, XS.size] and record["dtype"] == "<c16"
    assert record["key"] == entry.stem and len(record["sha256"]) == 64
    assert record["inputs"]["ground"] == repr(WaveGround())
    assert values.shape == (F.size, XS.size)
    assert [p.name for p in folder.iterdir()] == [entry.name]  # no temporary file left
    # a good entry is reused without evaluating the ground
    WaveGround.calls = 0
    cache = hybrid.GroundCache(folder)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_array_equal(mobilities(cache), reference)
    assert (WaveGround.calls, cache.hits) == (0, 1)


def _times_ten(entry):
    with np.load(entry) as data:
        record, values = str(data["record"]), data["receptance"]
    np.savez(entry, receptance=10 * values, record=np.array(record))


def _truncated(entry):
    data = entry.read_bytes()
    entry.write_bytes(data[: len(data) // 2])


def _empty(entry):
    entry.write_bytes(b"")


def _garbage(entry):
    entry.write_bytes(np.random.default_rng(1).bytes(5000))


def _other_version(entry):
    with np.load(entry) as data:
        record, values = json.loads(str(data["record"])), data["receptance"]
    record["railvib_version"] = "0.0.1"
    np.savez(entry, receptance=values, record=np.array(json.dumps(record)))


def _wrong_shape(entry):
    with np.load(entry) as data:
        record, values = json.loads(str(data["record"])), data["receptance"]
    values = values[:-1]
    import hashlib

    record["shape"], record["sha256"] = list(values.shape), hashlib.sha256(values.tobytes()).hexdigest()
    np.savez(entry, receptance=values, record=np.array(json.dumps(record)))


def _bare_npy(entry):
    # what an older railvib wrote: the bare array, no record
    with np.load(entry) as data:
        values = data["receptance"]
    with open(entry, "wb") as fh:
        np.save(fh, 10 * values)


@pytest.mark.parametrize("damage", [_times_ten, _truncated, _empty, _garbage, _other_version,
                                    _wrong_shape, _bare_npy])
def test_a_bad_entry_warns_once_and_is_recomputed_and_replaced(filled, damage):
    folder, reference, entry = filled
    damage(entry)
    cache = hybrid.GroundCache(folder)
    with pytest.warns(RuntimeWarning) as caught:
        again = mobilities(cache)
    messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(messages) == 1 and str(entry) in messages[0] and "recomputing" in messages[0], messages
    assert abs(level_db(again) - level_db(reference)) < 1e-9  # not 20 dB high
    np.testing.assert_array_equal(again, reference)
    # the entry was replaced by a good one: a new process reads it silently
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        WaveGround.calls = 0
        np.testing.assert_array_equal(mobilities(hybrid.GroundCache(folder)), reference)
    assert WaveGround.calls == 0


def test_a_repeatedly_bad_entry_warns_only_once_per_process(filled, monkeypatch):
    folder, reference, entry = filled
    monkeypatch.setattr(hybrid.GroundCache, "put", lambda self, key, value, inputs=None: None)
    _garbage(entry)
    with pytest.warns(RuntimeWarning):
        mobilities(hybrid.GroundCache(folder))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_array_equal(mobilities(hybrid.GroundCache(folder)), reference)


def test_key_depends_on_the_railvib_version(monkeypatch):
    import railvib

    args = (WaveGround(), F, XS, np.zeros(XS.size), "zz", {})
    before = hybrid.GroundCache.key(*args)
    monkeypatch.setattr(railvib, "__version__", railvib.__version__ + ".post1")
    assert hybrid.GroundCache.key(*args) != before
    assert hybrid.GroundCache.key(*args[:-1], {"load_radius": 0.3}) != hybrid.GroundCache.key(*args)


def test_cache_folder_that_is_a_file(tmp_path, capsys):
    afile = tmp_path / "cache.txt"
    afile.write_text("not a folder")
    with pytest.raises(ValueError, match="exists and is not a folder") as info:
        hybrid.GroundCache(afile)
    assert str(afile) in str(info.value)
    code = cli.main(["run", "--preset", "soft_regular", "--out", str(tmp_path / "out"),
                     "--cache", str(afile)])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "--cache" in lines[0] and str(afile) in lines[0], err
    assert not (tmp_path / "out").exists() and afile.read_text() == "not a folder"


# The shared small scenario, one receiver, 4-31.5 Hz, the default criterion, no figures
# or report.
SMALL = edit(("distances = [4.0, 10.0]", "distances = [4.0]"), ("fmax = 63.0", "fmax = 31.5"),
             (CRITERIA_LINE, ""), add="[outputs]\nfigures = false\nreport = false\n")


@pytest.mark.slow
def test_a_run_with_an_edited_cache_entry_gives_the_right_levels(tmp_path, capsys):
    (tmp_path / "small.toml").write_text(SMALL)
    cache = tmp_path / "cache"

    def run(name):
        argv = ["run", str(tmp_path / "small.toml"), "--out", str(tmp_path / name), "--quiet",
                "--workers", "1", "--cache", str(cache)]
        assert cli.main(argv) == 0
        summary = json.loads((tmp_path / name / "summary.json").read_text())
        return summary["receivers"][0]["overall_level_db"], capsys.readouterr().err

    first, _ = run("first")
    (entry,) = [p for p in cache.glob("*.npz") if not p.name.startswith("passby-")]
    _times_ten(entry)
    with pytest.warns(RuntimeWarning, match="recomputing"):
        second, _ = run("second")
    assert abs(second - first) < 0.01  # an unchecked entry gave +20 dB
    third, _ = run("third")  # the replaced entry is good again
    assert abs(third - first) < 0.01


def _passby_times_ten(entry):
    from railvib import timedomain

    passby = timedomain.PassBy.load(entry)
    np.copyto(passby.sleeper_force, 10 * passby.sleeper_force)
    passby.save(entry)  # a whole, readable pass-by: only its record's SHA-256 tells it apart


def test_a_run_reuses_its_passby_and_recomputes_a_damaged_entry(tmp_path, capsys, monkeypatch):
    from railvib import timedomain

    (tmp_path / "small.toml").write_text(SMALL)
    cache = tmp_path / "cache"
    simulated = []
    real_simulate = timedomain.simulate
    monkeypatch.setattr(timedomain, "simulate", lambda *a, **k: simulated.append(1) or real_simulate(*a, **k))

    def run(name):
        argv = ["run", str(tmp_path / "small.toml"), "--out", str(tmp_path / name), "--quiet",
                "--workers", "1", "--cache", str(cache)]
        assert cli.main(argv) == 0, capsys.readouterr().err
        summary = json.loads((tmp_path / name / "summary.json").read_text())
        with np.load(tmp_path / name / "results.npz") as data:
            psd = data["psd"]
        return psd, summary["ground_cache"]["passby"], len(simulated)

    first, said, n = run("first")
    assert n == 1 and said["hit"] is False
    (entry,) = cache.glob("passby-*.npz")
    assert said["entry"] == str(entry) and (cache / f"{entry.stem}.json").is_file()
    second, said, n = run("second")
    assert n == 1 and said["hit"] is True  # nothing simulated
    np.testing.assert_array_equal(second, first)
    _passby_times_ten(entry)
    with pytest.warns(RuntimeWarning, match="pass-by cache entry.*recomputing"):
        third, said, n = run("third")
    assert n == 2 and said["hit"] is False
    np.testing.assert_array_equal(third, first)  # the edited entry gave +20 dB
    fourth, said, n = run("fourth")  # the replaced entry is good again
    assert n == 2 and said["hit"] is True
    np.testing.assert_array_equal(fourth, first)
