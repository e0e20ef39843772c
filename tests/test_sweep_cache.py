"""The study cache: pass-by entries beside the ground entries, verified, atomic, size-limited."""

import numpy as np
import pytest

from railvib import timedomain
from railvib.sweep import StudyCache




@pytest.fixture
def passby():
    from railvib import scenario as sc
    from sweep_study import BASE

    s = sc.load_scenario(BASE.replace("fmax = 40.0", "fmax = 20.0"))
    b = sc.build(s)
    return timedomain.simulate(**b.simulate_kwargs(), progress=False, max_frequency=20.0)


def test_a_passby_entry_reads_back_losslessly_in_another_instance(tmp_path, passby):
    StudyCache(tmp_path).put_passby("k1", passby)
    back = StudyCache(tmp_path).get_passby("k1")
    assert np.array_equal(back.sleeper_force, passby.sleeper_force) and back.speed == passby.speed
    assert not list(tmp_path.glob(".*"))  # no temporary files left


def test_a_corrupted_passby_entry_is_reported_and_missed(tmp_path, passby):
    c = StudyCache(tmp_path)
    c.put_passby("k2", passby)
    data = tmp_path / "passby-k2.npz"
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2] ^= 0x01
    data.write_bytes(bytes(raw))
    fresh = StudyCache(tmp_path)
    with pytest.warns(RuntimeWarning, match="passby-k2.npz.*does not match its record"):
        assert fresh.get_passby("k2") is None
    assert fresh.corrupted == [str(data)]


def test_the_size_limit_evicts_the_least_recently_used(tmp_path, passby):
    import os
    import time

    c = StudyCache(tmp_path)
    c.put_passby("old", passby)
    one = c.size_bytes()
    c.put_passby("new", passby)
    past = time.time() - 100
    os.utime(tmp_path / "passby-old.npz", (past, past))
    limited = StudyCache(tmp_path, max_bytes=int(1.5 * one))
    limited.put(("0" * 64), np.ones((2, 2), dtype=complex))  # a ground entry triggers the eviction
    assert not (tmp_path / "passby-old.npz").exists() and not (tmp_path / "passby-old.json").exists()
    assert (tmp_path / "passby-new.npz").exists()
    with pytest.raises(ValueError, match="max_bytes"):
        StudyCache(tmp_path, max_bytes=0)


def test_a_failed_write_is_said_once_and_leaves_no_entry_and_no_temporary_file(tmp_path, passby, monkeypatch):
    # a full disk while writing: the study goes on without the entry (the payload's
    # write fails after its temporary file was opened, so that file must be removed)
    import railvib.cache

    real_open = railvib.cache.os.fdopen

    def failing_fdopen(fd, mode, **kw):
        fh = real_open(fd, mode, **kw)
        fh.write = lambda *a: (_ for _ in ()).throw(OSError(28, "No space left on device"))
        return fh

    monkeypatch.setattr(railvib.cache.os, "fdopen", failing_fdopen)
    c = StudyCache(tmp_path)
    railvib.cache._CACHE_WARNED.clear()
    with pytest.warns(RuntimeWarning, match="case cache entry .* could not be written .No space left"):
        c.put_case("k2", {"levels": [1.0, 2.0]})
    with pytest.warns(RuntimeWarning, match="pass-by cache entry .* could not be written"):
        c.put_passby("k3", passby)
    with pytest.warns(RuntimeWarning, match="ground cache entry .* could not be written"):
        c.put("k4", np.ones(3, complex))
    monkeypatch.undo()
    assert c.get_case("k2") is None and StudyCache(tmp_path).get_passby("k3") is None
    assert not list(tmp_path.iterdir()), list(tmp_path.iterdir())
