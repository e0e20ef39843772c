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


def _laid_out_figure():
    bands = spectra.third_octave_bands(4.0, 160.0)
    return plots.band_levels(bands, {"a": np.linspace(40.0, 60.0, bands.centre.size)},
                             ylabel="level (dB re 1e-9 m/s)", title="a constrained layout")


def test_save_figure_draws_a_png_once_with_the_bytes_of_savefig(tmp_path, monkeypatch):
    fig = _laid_out_figure()
    canvas = fig.canvas
    plots.save_figure(fig, tmp_path / "once.png", dpi=110)
    assert fig.canvas is canvas and fig.dpi == 100.0  # the figure is left as it was
    _laid_out_figure().savefig(tmp_path / "savefig.png", dpi=110)
    assert (tmp_path / "once.png").read_bytes() == (tmp_path / "savefig.png").read_bytes()
    draws = []
    original = Figure.draw
    monkeypatch.setattr(Figure, "draw", lambda self, renderer: draws.append(1) or original(self, renderer))
    _laid_out_figure().savefig(tmp_path / "twice.png", dpi=110)
    assert len(draws) == 2  # savefig's dry run for the layout, then the picture
    draws.clear()
    plots.save_figure(_laid_out_figure(), tmp_path / "once.png", dpi=110)
    assert len(draws) == 1
    plots.save_figure(_laid_out_figure(), tmp_path / "vector.pdf")  # other formats: savefig
    assert (tmp_path / "vector.pdf").read_bytes()[:5] == b"%PDF-"


def test_the_display_envelope_keeps_every_blocks_extremes_and_draws_the_same_line(tmp_path):
    from matplotlib import image

    rng = np.random.default_rng(1)
    t = np.arange(300_001) / 1e4
    y = np.sin(2 * np.pi * 0.3 * t) * rng.standard_normal(t.size)
    xe, ye = plots.display_envelope(t, y, bins=2000)
    assert 3970 <= ye.size <= 4002 and (xe[0], xe[-1]) == (t[0], t[-1])
    assert np.all(np.diff(xe) >= 0)
    per_bin = -(-t.size // 2000)
    n_blocks = -(-t.size // per_bin)
    for k in (0, 777, n_blocks - 1):
        block = y[k * per_bin:(k + 1) * per_bin]
        inside = (xe >= t[k * per_bin]) & (xe <= t[min((k + 1) * per_bin, t.size) - 1])
        assert ye[inside].max() == block.max() and ye[inside].min() == block.min()
    short = np.arange(10.0)
    assert plots.display_envelope(short, short)[1] is short  # short curves unchanged
    # drawn 880 pixels wide (the report's figures): the same picture as every sample
    pictures = []
    for xs, ys, name in ((t, y, "all.png"), (xe, ye, "envelope.png")):
        fig = plots.new_figure((8.0, 3.0))
        fig.subplots(1, 1).plot(xs, ys, color="0.6", lw=0.6)
        plots.save_figure(fig, tmp_path / name, dpi=110)
        pictures.append(image.imread(tmp_path / name)[..., :3])
    changed = np.abs(pictures[0] - pictures[1]).max(axis=-1)
    assert changed.shape == (330, 880)
    assert np.mean(changed > 0.25) < 1e-3, np.mean(changed > 0.25)
    with pytest.raises(ValueError, match="bins"):
        plots.display_envelope(t, y, bins=0)
    with pytest.raises(ValueError, match="shapes"):
        plots.display_envelope(t, y[:-1])
