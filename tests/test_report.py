"""The run report (railvib.report): warnings and caveats at the top and in summary.json,
what the ground cache said, the criteria in their own metrics, the inputs as tables,
the PDF without Chromium, and --force for an output folder railvib did not write."""

import html
import json
import re

import numpy as np
import pytest

from railvib import cli, run, scenario
from railvib.hybrid import GroundCache
from railvib.report import content, pdf

from small_scenario import SMALL  # noqa: E402 (tests/ is on the path)

SHORT_RECORD = "less than the train's passage time"


@pytest.fixture(scope="module")
def cached_runs(tmp_path_factory):
    """The small scenario run twice on one on-disk ground cache: the first run through
    the library (computes the ground), the second through the command line with
    --force into a folder railvib did not write (takes the ground from the cache)."""
    base = tmp_path_factory.mktemp("report")
    cache_dir = base / "cache"
    first_out = base / "first"
    first = run.run_scenario(scenario.load_scenario(SMALL), first_out, progress=False, workers=1,
                             cache=GroundCache(cache_dir))
    toml = base / "small.toml"
    toml.write_text(SMALL)
    mine = base / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("a folder of the user's")
    refused = cli.main(["run", str(toml), "--out", str(mine), "--quiet", "--workers", "1",
                        "--cache", str(cache_dir)])
    notes_after_refusal = (mine / "notes.txt").is_file()
    forced = cli.main(["run", str(toml), "--out", str(mine), "--quiet", "--workers", "1",
                       "--cache", str(cache_dir), "--force"])
    return {"first": first, "first_out": first_out, "second_out": mine, "cache_dir": cache_dir,
            "refused": refused, "notes_after_refusal": notes_after_refusal, "forced": forced}


def _summary(out):
    return json.loads((out / "summary.json").read_text())


def _warnings_block(page: str) -> str:
    """The text of the report's warnings box (it comes before the results)."""
    start = page.index('id="warnings"')
    assert start < page.index("<h2>Results</h2>")
    return html.unescape(page[start:page.index("</div>", start)])


def test_the_short_record_warning_heads_the_report_and_is_in_summary(cached_runs):
    out = cached_runs["first_out"]
    summary = _summary(out)
    assert any(SHORT_RECORD in w for w in summary["warnings"]), summary["warnings"]
    assert any(SHORT_RECORD in w for w in cached_runs["first"].warnings)
    box = _warnings_block((out / "report.html").read_text())
    assert SHORT_RECORD in box and "forces cover 1.13 s" in box


def test_warnings_of_the_run_are_still_shown_as_warnings(tmp_path):
    with pytest.warns(UserWarning, match=SHORT_RECORD):
        result = run.run_scenario(scenario.load_scenario(SMALL), None, progress=False, workers=1)
    assert result.warnings and SHORT_RECORD in result.warnings[0]


def test_the_cache_said_where_the_ground_came_from(cached_runs):
    first = _summary(cached_runs["first_out"])["ground_cache"]
    second = _summary(cached_runs["second_out"])["ground_cache"]
    cache_dir = str(cached_runs["cache_dir"])
    assert first["used"] and not first["hit"] and first["directory"] == cache_dir
    assert second["used"] and second["hit"] and second["directory"] == cache_dir
    assert second["entries"] == first["entries"] and len(second["entries"]) == 1
    entry = second["entries"][0]
    assert entry.startswith(cache_dir) and entry.endswith(".npz")
    page = (cached_runs["second_out"] / "report.html").read_text()
    assert "came from the cache folder" in _warnings_block(page) and entry in _warnings_block(page)
    page = (cached_runs["first_out"] / "report.html").read_text()
    assert "computed in this run and stored in the cache folder" in _warnings_block(page)
    # The command line keeps the pass-by in the same folder (the library run above was
    # given a ground cache only), and the report says so too.
    assert "passby" not in first and "time-domain pass-by" not in _warnings_block(page)
    assert second["passby"]["hit"] is False and second["passby"]["entry"].startswith(cache_dir)
    page = (cached_runs["second_out"] / "report.html").read_text()
    assert (f"pass-by was simulated in this run and stored there (entry {second['passby']['entry']})"
            in _warnings_block(page))
    assert content.cache_sentence({**second, "passby": {"hit": True, "entry": "e.npz"}}).endswith(
        "The time-domain pass-by came from the same folder (entry e.npz).")


def test_force_replaces_a_folder_railvib_did_not_write(cached_runs):
    assert cached_runs["refused"] == 2 and cached_runs["notes_after_refusal"]
    mine = cached_runs["second_out"]
    assert cached_runs["forced"] == 0
    assert not (mine / "notes.txt").exists() and (mine / "report.html").is_file()
    assert [p.name for p in mine.parent.iterdir() if p.name.startswith(".mine")] == []


def test_criteria_in_their_own_metric_limit_margin_and_verdict(cached_runs):
    # Recomputed from the standards' formulas: the ISO 2631-2:1989 z-axis base curve
    # (acceleration 1e-2 f^-0.5 below 4 Hz, 5e-3 at 4-8 Hz, 6.25e-4 f above) as
    # velocity; the curve factor is the largest band velocity over the curve.
    result = cached_runs["first"]
    r = result.response
    f = r.bands.centre
    a = np.where(f < 4, 1e-2 / np.sqrt(f), np.where(f < 8, 5e-3, 6.25e-4 * f))
    curve_velocity = a / (2 * np.pi * f)
    band_velocity = r.reference * 10 ** (r.band_levels_passage / 20)
    factor = np.max(band_velocity / curve_velocity, axis=1)
    rows = {(row.receiver, row.criterion): row for row in content.criteria_rows(result)}
    names = result.built.receiver_names
    for i, name in enumerate(names):
        iso = rows[(name, "iso2631_1989")]
        assert float(iso.value.split()[0]) == pytest.approx(factor[i], rel=0.01)
        assert iso.limit == "1" and iso.verdict == ("exceeded" if factor[i] > 1 else "pass")
        fta = rows[(name, "fta")]
        vdb = 20 * np.log10(np.sqrt(np.sum(band_velocity[i] ** 2)) / 2.54e-8)
        assert fta.value == f"{vdb:.1f} VdB" and fta.limit == "72 VdB"
        assert fta.margin == f"{vdb - 72:+.1f} dB"
        assert "maximum 1 s running r.m.s." in fta.note
        assert rows[(name, "vdv")].verdict == "no limit" and rows[(name, "vdv")].value.endswith("m/s^1.75")
        assert rows[(name, "din4150")].value.endswith("mm/s")
        wm = rows[(name, "iso2631_wm")]
        aw = result.criteria["iso2631_wm"]["values"][i]
        assert wm.note == f"multiplying factor {aw / 5e-3:.2f}"
    page = (cached_runs["first_out"] / "report.html").read_text()
    for cname in result.criteria:
        assert f'id="criterion-{cname}"' in page
    assert page.count("<td class=exceeded>exceeded</td>") == sum(r.verdict == "exceeded" for r in rows.values())
    definitions = page[page.index("<h3>Criteria</h3>"):page.index("<h2>Figures</h2>")]
    assert definitions.count("normalised to the passage time t_v") >= 3  # each metric states its basis


def test_the_fta_running_rms_against_a_constant_signal():
    # A 10 Hz sine of amplitude A: r.m.s. A / sqrt(2); the 1 s exponential running
    # r.m.s. reaches it within 0.1 dB after 10 s.
    t = np.arange(0, 12.0, 1e-3)
    amplitude = 2.54e-8 * 10 ** (80 / 20) * np.sqrt(2)
    vdb = content.fta_running_rms_vdb(t, amplitude * np.sin(2 * np.pi * 10 * t))
    assert vdb == pytest.approx(80.0, abs=0.1)


def test_the_inputs_are_tables_of_the_resolved_scenario(cached_runs):
    page = (cached_runs["first_out"] / "report.html").read_text()
    inputs = page[page.index(">Inputs</h2>"):]
    for title in ("Train", "Track", "Roughness", "Ground", "Receivers", "Analysis", "Derived quantities"):
        assert f"<h3>{title}" in inputs, title
    # Values with their units, defaults filled in, as railvib check prints them.
    for cell in ("<td>240 m/s</td>", "<td>120 m/s</td>", "<td>1800 kg/m^3</td>", "<td>2.06e+11 Pa</td>",
                 "<td>inf N/m</td>", "<td>13.9 m/s</td>", "<td>0.0002 s</td>"):
        assert cell in inputs, cell
    assert "passage time t_v" in inputs and "rigid pad" in inputs


def test_figures_are_listed_with_captions_and_exist(cached_runs):
    out = cached_runs["first_out"]
    page = (out / "report.html").read_text()
    images = re.findall(r'<img src="([^"]+)" alt="([^"]+)"', page)
    names = [name for name, _ in images]
    for name in ("receiver_levels.png", "level_vs_distance.png", "receiver_velocity.png",
                 "sleeper_forces.png", "sleeper_force_bands.png", "ground_mobility.png", "ground_section.png"):
        assert name in names
    for name, alt in images:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert len(alt) > 40  # a caption in words
    assert "criterion:" not in page  # no code names as legends or captions


def test_figures_drawn_in_worker_processes_are_the_files_drawn_in_this_process(cached_runs, tmp_path):
    # The run wrote its report in this process (the default); two forked workers draw the
    # same files, byte for byte, and the data files do not depend on it.
    import multiprocessing

    from railvib import report

    out = cached_runs["first_out"]
    here = report.write_run_report(cached_runs["first"], tmp_path / "here", workers=2)
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert len(pngs) >= 7 and pngs == sorted(p.name for p in here.glob("*.png"))
    for name in pngs + ["receivers.csv", "bands_long.csv", "receiver_levels.csv"]:
        assert (here / name).read_bytes() == (out / name).read_bytes(), name
    assert multiprocessing.active_children() == []
    with pytest.raises(ValueError, match="workers = 0"):
        report.write_run_report(cached_runs["first"], tmp_path / "bad", workers=0)
    assert not (tmp_path / "bad").exists()


def test_the_pdf_without_chromium_is_a_matplotlib_layout(cached_runs, tmp_path, monkeypatch):
    from railvib import report

    result = cached_runs["first"]
    folder = tmp_path / "copy"
    folder.mkdir()
    out = cached_runs["first_out"]
    for png in out.glob("*.png"):
        (folder / png.name).write_bytes(png.read_bytes())
    summary = _summary(out)
    figures = [(name, "caption") for name in sorted(p.name for p in folder.glob("*.png"))]
    monkeypatch.setattr(pdf, "find_chromium", lambda: None)
    basis = "normalised to the passage time t_v"
    made = report.write_report_pages(result, summary, folder, figures, basis)
    assert made["engine"] == "matplotlib"
    data = (folder / "report.pdf").read_bytes()
    assert data[:5] == b"%PDF-"
    rows = content.criteria_rows(result)
    text = report.report_text(result, summary, rows, content.criteria_definitions(result, basis),
                              content.parameter_sections(result.scenario, result.built))
    text_pages = len(list(pdf._text_pages(text, "t")))
    assert text_pages >= 2
    assert pdf.pdf_page_count(folder / "report.pdf") == text_pages + len(figures)
    assert any(SHORT_RECORD in line for line in text)
