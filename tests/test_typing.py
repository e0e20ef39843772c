"""Static type checks, run as tests so that CI (which runs pytest) runs them.

- mypy on the package sources (python/railvib), configured in pyproject.toml
  ([tool.mypy]): every annotation is consistent with its use.
- mypy.stubtest of the native module railvib._core against
  python/railvib/_core.pyi: every function and class of the compiled module
  is in the stub with the same parameters (names, order, defaults), and the
  stub declares nothing the module lacks.

Both run in a subprocess from the repository root (where pyproject.toml is);
the output is shown when a check fails.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("MYPYPATH", None)
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)


def _report(proc: subprocess.CompletedProcess) -> str:
    return f"exit code {proc.returncode}\n{proc.stdout}\n{proc.stderr}"


def test_mypy_passes_on_the_package():
    proc = _run("mypy", "--config-file", "pyproject.toml")
    assert proc.returncode == 0, _report(proc)


def test_core_stub_matches_the_compiled_module():
    proc = _run("mypy.stubtest", "railvib._core", "--mypy-config-file", "pyproject.toml")
    assert proc.returncode == 0, _report(proc)
