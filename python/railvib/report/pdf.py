"""The run report as PDF (``report.pdf``): the HTML page printed by headless
Chromium when a Chromium is installed, else a simple layout of the same
content with matplotlib's PDF backend (text pages and one page per figure).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import textwrap
from pathlib import Path

__all__ = ["write_pdf", "find_chromium", "pdf_page_count", "CHROMIUM_NAMES", "CHROMIUM_TIMEOUT_S"]

#: Executable names of Chromium tried in turn (Debian's package installs ``chromium``).
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")

#: Seconds Chromium may take to print the page before the matplotlib layout is used instead.
CHROMIUM_TIMEOUT_S = 120.0

_A4 = (8.27, 11.69)  # inches


def find_chromium() -> str | None:
    """The path of a Chromium executable on PATH, or None."""
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def chromium_command(executable: str, html_path: Path, pdf_path: Path, profile: Path) -> list[str]:
    """Chromium's command line printing ``html_path`` to ``pdf_path`` (A4, no header/footer)."""
    cmd = [executable, "--headless", "--disable-gpu", "--no-first-run", "--no-default-browser-check",
           f"--user-data-dir={profile}", "--no-pdf-header-footer", f"--print-to-pdf={pdf_path}"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.insert(1, "--no-sandbox")  # Chromium's sandbox refuses to run as root
    return cmd + [html_path.resolve().as_uri()]


def _print_with_chromium(executable: str, html_path: Path, pdf_path: Path) -> str | None:
    """Print with Chromium; None on success, else why it failed (one line)."""
    with tempfile.TemporaryDirectory(prefix="railvib-chromium-") as profile:
        try:
            done = subprocess.run(chromium_command(executable, html_path, pdf_path, Path(profile)),
                                  stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, timeout=CHROMIUM_TIMEOUT_S, check=False)
        except (OSError, subprocess.SubprocessError) as exc:
            return f"{executable}: {exc}"
    if done.returncode != 0 or not pdf_path.is_file() or pdf_path.read_bytes()[:5] != b"%PDF-":
        tail = " ".join(done.stderr.decode(errors="replace").split())[-300:]
        return f"{executable} exited with status {done.returncode}: {tail}"
    return None


def _text_pages(lines: list[str], title: str, width: int = 100, per_page: int = 78):
    """A4 pages of monospaced text (matplotlib Figures)."""
    from railvib import plots

    wrapped = []
    for line in lines:
        wrapped += textwrap.wrap(line, width, subsequent_indent="    ", break_on_hyphens=False) or [""]
    for start in range(0, max(len(wrapped), 1), per_page):
        fig = plots.new_figure(_A4, layout=None)
        if start == 0:
            fig.text(0.07, 0.965, title, fontsize=13, weight="bold", va="top")
        fig.text(0.07, 0.94, "\n".join(wrapped[start:start + per_page]), family="monospace",
                 fontsize=7.2, va="top")
        yield fig


def _figure_page(png: Path, caption: str):
    from matplotlib import image

    from railvib import plots

    fig = plots.new_figure(_A4, layout=None)
    picture = image.imread(png)
    h, w = picture.shape[:2]
    width = 0.86
    height = min(width * h / w * _A4[0] / _A4[1], 0.8)
    ax = fig.add_axes((0.07, 0.93 - height, width, height))
    ax.imshow(picture)
    ax.set_axis_off()
    fig.text(0.07, 0.91 - height, "\n".join(textwrap.wrap(caption, 110)), fontsize=8, va="top")
    return fig


def _matplotlib_pdf(pdf_path: Path, folder: Path, text: list[str], title: str, figures) -> None:
    from matplotlib.backends.backend_pdf import PdfPages

    with PdfPages(pdf_path, metadata={"Title": title, "Creator": "railvib"}) as pdf:
        for fig in _text_pages(text, title):
            pdf.savefig(fig)
        for name, caption in figures:
            pdf.savefig(_figure_page(folder / name, caption))


def write_pdf(html_path: Path, pdf_path: Path, *, text: list[str], title: str, figures,
              engine: str | None = None) -> dict:
    """Write ``pdf_path`` from the report; return ``{"engine": ..., "note": ...}``.

    ``engine``: ``"chromium"`` (print ``html_path``; falls back to matplotlib if
    Chromium fails), ``"matplotlib"`` (``text`` lines on A4 pages, then one page
    per figure of ``figures``, ``(file name, caption)`` in the folder of
    ``html_path``) or None (Chromium when :func:`find_chromium` finds one).
    """
    html_path, pdf_path = Path(html_path), Path(pdf_path)
    if engine not in (None, "chromium", "matplotlib"):
        raise ValueError(f"engine = {engine!r}: must be 'chromium', 'matplotlib' or None")
    note = ""
    executable = find_chromium() if engine in (None, "chromium") else None
    if executable is not None:
        failed = _print_with_chromium(executable, html_path, pdf_path)
        if failed is None:
            return {"engine": "chromium", "note": f"printed from report.html by {executable}"}
        note = f"Chromium failed ({failed}); "
    elif engine == "chromium":
        note = "no Chromium found; "
    _matplotlib_pdf(pdf_path, html_path.parent, text, title, figures)
    return {"engine": "matplotlib", "note": note + "a simple layout drawn with matplotlib (install "
                                                 "Chromium for a print of report.html)"}


def pdf_page_count(path) -> int:
    """Number of pages of a PDF file (its ``/Type /Page`` objects; enough for the
    uncompressed object tables that Chromium and matplotlib write)."""
    import re

    return len(re.findall(rb"/Type\s*/Page(?![a-zA-Z])", Path(path).read_bytes()))
