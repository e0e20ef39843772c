"""Output folders: railvib replaces only folders it wrote, never the working directory,
its ancestors or the home directory, and removes the temporary folders of killed runs."""

import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import railvib
from railvib import cli, io


def _write(out, text="new"):
    with io.atomic_folder(out) as tmp:
        (tmp / "result.txt").write_text(text)


def _railvib_folder(path: Path, text="old") -> Path:
    _write(path, text)
    assert (path / io.OUTPUT_MARKER).is_file()
    return path


def _run(argv, capsys):
    code = cli.main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# ---------------------------------------------------------------- --out guards


@pytest.mark.parametrize("where", [".", "..", "cwd_abs", "home", "home_parent"])
def test_out_refuses_the_working_directory_its_ancestors_and_home(tmp_path, monkeypatch, capsys, where):
    home = tmp_path / "home" / "user"
    work = _railvib_folder(home / "project")  # even a railvib report is not replaced when it is cwd
    (work / "thesis.tex").write_text("precious")
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(home))
    out = {"cwd_abs": str(work), "home": str(home), "home_parent": str(home.parent)}.get(where, where)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    code, stdout, err = _run(["run", "--preset", "soft_regular", "--out", out], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0], err
    assert any(words in lines[0] for words in ("working directory", "home directory")), err
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    assert (work / "thesis.tex").read_text() == "precious"
    with pytest.raises(ValueError, match="refusing"):
        _write(out)


def test_out_refuses_a_non_empty_folder_railvib_did_not_write(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("precious")
    code, _, err = _run(["run", "--preset", "soft_regular", "--out", str(mine)], capsys)
    assert code == 2 and "not a railvib report" in err and str(mine) in err
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    # a folder that merely holds a marker-like file of another program is not one either
    (mine / io.OUTPUT_MARKER).write_text(json.dumps({"generator": "something else"}))
    with pytest.raises(ValueError, match="not a railvib report"):
        _write(mine)
    assert (mine / "notes.txt").read_text() == "precious"


def test_a_railvib_folder_is_replaced_atomically(tmp_path):
    out = _railvib_folder(tmp_path / "out", "first")
    (out / "stale.txt").write_text("from an older run")
    _write(out, "second")
    assert (out / "result.txt").read_text() == "second"
    assert sorted(p.name for p in out.iterdir()) == sorted([io.OUTPUT_MARKER, "result.txt"])
    marker = json.loads((out / io.OUTPUT_MARKER).read_text())
    assert marker["generator"] == io.REPORT_GENERATOR and marker["railvib_version"] == railvib.__version__
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no temporary or old folder left
    # an empty folder and a report of an older railvib (summary.json only) are replaced too
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "summary.json").write_text(json.dumps({"generator": io.REPORT_GENERATOR}))
    _write(legacy)
    (tmp_path / "empty").mkdir()
    _write(tmp_path / "empty")
    assert (legacy / "result.txt").is_file() and (tmp_path / "empty" / "result.txt").is_file()


# ---------------------------------------------------------------- temporary folders of killed runs


def _temp_folder(parent: Path, name: str, marker: dict | None) -> Path:
    path = parent / name
    path.mkdir()
    (path / "results.npz").write_bytes(b"PK\x03\x04 truncated")
    if marker is not None:
        (path / io.OUTPUT_MARKER).write_text(json.dumps(marker))
    return path


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_stale_temp_folders_of_dead_runs_are_removed_and_reported(tmp_path, capsys):
    out = tmp_path / "out"
    record = {"generator": io.REPORT_GENERATOR, "railvib_version": railvib.__version__,
              "hostname": socket.gethostname()}
    dead = _temp_folder(tmp_path, ".out.tmp-dead", {**record, "pid": _dead_pid(), "process_start": "1"})
    me = io._writer_record()
    alive = _temp_folder(tmp_path, ".out.tmp-alive", me)
    reused = _temp_folder(tmp_path, ".out.tmp-reused", {**me, "process_start": "not my start"})
    remote = _temp_folder(tmp_path, ".out.tmp-remote", {**record, "pid": 1, "hostname": "elsewhere"})
    unknown = _temp_folder(tmp_path, ".out.tmp-unknown", None)
    other = _temp_folder(tmp_path, ".other.tmp-dead", {**record, "pid": _dead_pid()})
    _write(out)
    err = capsys.readouterr().err
    assert not dead.exists() and not reused.exists()
    assert alive.exists() and remote.exists() and unknown.exists() and other.exists()
    lines = err.strip().splitlines()
    assert len(lines) == 2, err
    assert "removed 2 temporary folder(s) of interrupted runs" in lines[0]
    assert ".out.tmp-dead" in lines[0] and ".out.tmp-reused" in lines[0] and str(tmp_path) in lines[0]
    assert ".out.tmp-unknown" in lines[1] and "unknown run" in lines[1]
    assert (out / "result.txt").read_text() == "new"


@pytest.mark.skipif(sys.platform != "linux", reason="/proc start times")
def test_a_writer_killed_while_writing_leaves_a_folder_the_next_run_removes(tmp_path, capsys):
    out = tmp_path / "out"
    code = (f"import os, signal\nfrom railvib import io\n"
            f"with io.atomic_folder({str(out)!r}) as tmp:\n"
            f"    (tmp / 'results.npz').write_bytes(b'half')\n"
            f"    os.kill(os.getpid(), signal.SIGKILL)\n")
    env = dict(os.environ, PYTHONPATH=str(Path(railvib.__file__).parents[1]))
    done = subprocess.run([sys.executable, "-c", code], env=env, timeout=120)
    assert done.returncode == -signal.SIGKILL
    (left,) = tmp_path.iterdir()
    assert left.name.startswith(".out.tmp-") and (left / io.OUTPUT_MARKER).is_file()
    assert io.remove_stale_temp_folders(out) == [left]
    assert "removed 1 temporary folder(s)" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_run_scenario_removes_stale_folders_at_its_start(tmp_path, monkeypatch, capsys):
    from railvib import run, scenario

    stale = _temp_folder(tmp_path, ".out.tmp-x", {"generator": io.REPORT_GENERATOR,
                                                  "hostname": socket.gethostname(), "pid": _dead_pid()})

    class Stop(Exception):
        pass

    def stop(*args, **kwargs):
        raise Stop

    monkeypatch.setattr(scenario, "build", stop)  # stop right after the start checks
    with pytest.raises(Stop):
        run.run_scenario(scenario.builtin_scenario("soft_regular"), tmp_path / "out", progress=False)
    assert not stale.exists() and "removed 1 temporary folder(s)" in capsys.readouterr().err
