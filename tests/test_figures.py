"""Figures never change the user's matplotlib backend nor stay registered with
pyplot: every figure is a matplotlib.figure.Figure made by railvib.plots.new_figure."""

import ast
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

from railvib import plots, presets, roughness, run, scenario, spectra, timedomain as td
from railvib import vehicle as V
from railvib.ground import plots as ground_plots
from test_run import SMALL

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "railvib"


@pytest.fixture
def user_backend():
    """A backend other than Agg chosen by 'the user', restored afterwards; no figures open."""
    import matplotlib.pyplot as plt

    before = matplotlib.get_backend()
    plt.close("all")
    matplotlib.use("svg")
    yield "svg"
    plt.close("all")
    matplotlib.use(before)


def assert_untouched(backend):
    import matplotlib.pyplot as plt

    assert matplotlib.get_backend() == backend
    assert plt.get_fignums() == []


def test_time_domain_ground_and_spectra_figures_leave_pyplot_alone(user_backend, tmp_path):
    train = V.Train((V.convurt_car("motor"),))
    rough = roughness.ore_spectrum("low", min_wavelength=0.04, max_wavelength=10.0)
    passby = td.simulate(train, presets.convurt_track(), 13.9, roughness=rough, seed=3, duration=0.3,
                         progress=False)
    figures = [fn(passby, which) for fn in (td.plot_time_histories, td.plot_spectra, td.plot_third_octave)
               for which in ("contact", "sleeper")]
    f = np.geomspace(2.0, 200.0, 30)
    d = np.array([4.0, 12.0])
    receptance = 1e-9 * np.exp(-1j * np.outer(f, d) / 50.0) / (1.0 + d)
    figures.append(ground_plots.plot_receptance(f, receptance, d))
    k = np.linspace(0.1, 5.0, 20)
    figures.append(ground_plots.plot_dispersion_map(f, k, 1.0 + np.outer(f, k)))
    bands = spectra.third_octave_bands(4.0, 160.0)
    figures.append(plots.band_levels(bands, {"a": np.linspace(40.0, 60.0, bands.centre.size)},
                                     ylabel="level (dB re 1e-9 m/s)"))
    figures.append(plots.mobility(f, {"a": receptance[:, 0]}))
    for i, fig in enumerate(figures):
        assert isinstance(fig, Figure)
        plots.save_figure(fig, tmp_path / f"{i}.png")
        assert (tmp_path / f"{i}.png").stat().st_size > 1000
    assert_untouched(user_backend)


def test_a_run_report_leaves_pyplot_alone(user_backend, tmp_path):
    out = tmp_path / "small"
    run.run_scenario(scenario.load_scenario(SMALL), out, progress=False, workers=1)
    for name in ("sleeper_forces.png", "sleeper_force_bands.png", "ground_mobility.png", "receiver_levels.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert_untouched(user_backend)


def _matplotlib_misuse(source: str) -> list[str]:
    """Lines that import pyplot or call matplotlib.use."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [f"{node.lineno}: import {a.name}" for a in node.names if a.name.startswith("matplotlib.pyplot")]
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.module.startswith("matplotlib.pyplot") or (
                    node.module == "matplotlib" and any(a.name in ("pyplot", "use") for a in node.names)):
                found.append(f"{node.lineno}: from {node.module} import ...")
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "use"
              and isinstance(node.func.value, ast.Name) and node.func.value.id in ("matplotlib", "mpl")):
            found.append(f"{node.lineno}: matplotlib.use(...)")
    return found


def test_the_checker_finds_what_it_looks_for():
    bad = "import matplotlib\nmatplotlib.use('Agg')\nimport matplotlib.pyplot as plt\nfrom matplotlib import pyplot\n"
    assert len(_matplotlib_misuse(bad)) == 3
    assert _matplotlib_misuse("from matplotlib.figure import Figure\n") == []


def test_the_package_never_imports_pyplot_or_sets_the_backend():
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 20
    misuse = {str(p.relative_to(PACKAGE)): m for p in files if (m := _matplotlib_misuse(p.read_text()))}
    assert misuse == {}
