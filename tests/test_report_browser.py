"""The run report in a real browser: headless Chromium loads report.html of the small
scenario (written by the command line, as a user runs it), every image loads, the page
logs no console message, a screenshot is written, and report.pdf is Chromium's print
of the page with the expected number of pages.

Chromium is Debian's ``chromium`` package, which .ci/run installs: in CI (``CI`` set)
this test runs; elsewhere it is skipped only when no Chromium is installed.
"""

import json
import os
import re
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from railvib import cli
from railvib.report import pdf

from small_scenario import SMALL  # noqa: E402 (tests/ is on the path)

CHROMIUM = pdf.find_chromium()

if CHROMIUM is None:
    if os.environ.get("CI"):
        raise RuntimeError("CI is set but no Chromium is installed: .ci/run must install Debian's "
                           "chromium package for the report's browser test")
    pytestmark = pytest.mark.skip(reason="no Chromium installed (apt-get install chromium); CI runs this test")

#: The screenshot's window, pixels.
WINDOW = (1200, 3000)

#: Logged by the probe script once the page and its images have loaded.
PROBE = """<script>window.addEventListener("load", () => {
  const broken = [...document.images].filter(i => !i.complete || i.naturalWidth === 0)
                                     .map(i => i.getAttribute("src"));
  console.log("RAILVIB-PROBE " + JSON.stringify({images: document.images.length, broken: broken}));
});</script>"""


class _Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.sources = []

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.sources.append(dict(attrs)["src"])


def _chromium(page: Path, *args, profile: Path) -> str:
    """Run headless Chromium on ``page`` with ``args``; return its log (stderr)."""
    cmd = [CHROMIUM, "--headless", "--disable-gpu", "--no-first-run", f"--user-data-dir={profile}",
           "--enable-logging=stderr", "--v=0", "--hide-scrollbars", *args, page.resolve().as_uri()]
    if os.geteuid() == 0:
        cmd.insert(1, "--no-sandbox")
    done = subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, timeout=180, check=False)
    assert done.returncode == 0, done.stderr.decode(errors="replace")[-2000:]
    return done.stderr.decode(errors="replace")


def _console(log: str) -> list[str]:
    """The page's console messages in Chromium's log."""
    return [line for line in log.splitlines() if ":CONSOLE" in line]


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR", path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


@pytest.fixture(scope="module")
def report_folder(tmp_path_factory):
    base = tmp_path_factory.mktemp("browser")
    toml = base / "small.toml"
    toml.write_text(SMALL)
    out = base / "report"
    assert cli.main(["run", str(toml), "--out", str(out), "--quiet", "--workers", "1"]) == 0
    return out


def test_every_image_of_the_report_is_a_png_file(report_folder):
    from matplotlib import image

    parser = _Images()
    parser.feed((report_folder / "report.html").read_text())
    assert len(parser.sources) >= 6
    for src in parser.sources:
        path = report_folder / src
        assert path.is_file(), src
        width, height = _png_size(path)
        assert 400 <= width <= 2000 and 250 <= height <= 2500, (src, width, height)
        pixels = image.imread(path)  # decodes: a whole, valid PNG
        assert pixels.shape[:2] == (height, width)
        assert np.ptp(pixels[..., :3]) > 0.5, f"{src} is blank"


def test_chromium_loads_the_report_without_console_messages_and_every_image_loads(report_folder, tmp_path):
    shot = tmp_path / "report.png"
    log = _chromium(report_folder / "report.html", f"--screenshot={shot}",
                    f"--window-size={WINDOW[0]},{WINDOW[1]}", profile=tmp_path / "profile1")
    assert _console(log) == [], _console(log)
    assert _png_size(shot) == WINDOW
    assert shot.stat().st_size > 100_000  # a page of text and figures, not a blank window
    # The same page with a probe script, in the same folder: which images loaded.
    probe = report_folder / "probe.html"
    try:
        probe.write_text((report_folder / "report.html").read_text().replace("</body>", PROBE + "</body>"))
        log = _chromium(probe, "--screenshot=" + str(tmp_path / "probe.png"), "--window-size=1200,800",
                        profile=tmp_path / "profile2")
    finally:
        probe.unlink()
    found = [line for line in _console(log) if "RAILVIB-PROBE" in line]
    assert len(found) == 1, log[-2000:]
    result = json.loads(re.search(r'RAILVIB-PROBE (\{.*?\})"', found[0]).group(1))
    assert result["broken"] == [] and result["images"] >= 6, result


def test_the_pdf_is_chromiums_print_with_the_expected_pages(report_folder):
    summary = json.loads((report_folder / "summary.json").read_text())
    assert summary["report"]["engine"] == "chromium", summary["report"]
    data = (report_folder / "report.pdf").read_bytes()
    assert data[:5] == b"%PDF-" and b"%%EOF" in data[-64:]
    # A4: the summary and criteria, seven figures about two to a page, the inputs.
    pages = pdf.pdf_page_count(report_folder / "report.pdf")
    assert 6 <= pages <= 12, pages


def test_the_probe_detects_a_missing_image_and_a_console_message(tmp_path):
    # The checks above can fail: a page with a missing image and a console.error.
    page = tmp_path / "broken.html"
    page.write_text('<html><body><img src="missing.png"><script>console.error("boom")</script>'
                    + PROBE + "</body></html>")
    log = _chromium(page, "--screenshot=" + str(tmp_path / "b.png"), "--window-size=400,300",
                    profile=tmp_path / "profile")
    messages = _console(log)
    assert any('"boom"' in m for m in messages)
    probe = [m for m in messages if "RAILVIB-PROBE" in m]
    assert probe and '"broken":["missing.png"]' in probe[0]


def test_ci_installs_chromium_before_the_tests():
    script = (Path(__file__).resolve().parents[1] / ".ci" / "run").read_text()
    install = script.index("apt-get install")
    assert "chromium" in script[install:install + 120] and install < script.index('eval "$test_command"')


def _mediaboxes(path: Path) -> set:
    return set(re.findall(rb"/MediaBox\s*\[([^\]]*)\]", path.read_bytes()))


def test_chromium_started_ahead_prints_what_print_to_pdf_prints(report_folder, tmp_path):
    # The run printed through a Chromium started before the figures were drawn.
    summary = json.loads((report_folder / "summary.json").read_text())
    assert summary["report"]["note"] == f"printed from report.html by {CHROMIUM}"
    once = tmp_path / "once.pdf"
    assert pdf._print_with_chromium(CHROMIUM, report_folder / "report.html", once) is None
    with pdf.ChromiumPrinter(CHROMIUM) as printer:
        ahead = tmp_path / "ahead.pdf"
        assert printer.print(report_folder / "report.html", ahead) is None
        pid = printer._pid
    assert pdf.pdf_page_count(ahead) == pdf.pdf_page_count(once) == pdf.pdf_page_count(report_folder / "report.pdf")
    assert _mediaboxes(ahead) == _mediaboxes(once) and len(_mediaboxes(once)) == 1  # A4 from the page's CSS
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)  # ended and reaped
    assert not Path(printer._profile).exists()


def test_a_failed_chromium_started_ahead_falls_back_to_a_fresh_one(report_folder, tmp_path):
    printer = pdf.ChromiumPrinter(CHROMIUM)
    printer.close()
    assert printer.print(report_folder / "report.html", tmp_path / "x.pdf") == "Chromium is closed"
    made = pdf.write_pdf(report_folder / "report.html", tmp_path / "fallback.pdf", text=[], title="t",
                         figures=[], printer=printer)
    assert made["engine"] == "chromium" and "the Chromium started ahead failed: Chromium is closed" in made["note"]
    assert (tmp_path / "fallback.pdf").read_bytes()[:5] == b"%PDF-"
