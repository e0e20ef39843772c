"""The run report as PDF (``report.pdf``): the HTML page printed by headless
Chromium when a Chromium is installed, else a simple layout of the same
content with matplotlib's PDF backend (text pages and one page per figure).

Chromium takes a second or two to start: a run report starts it before drawing
the figures (:func:`start_chromium`, :class:`ChromiumPrinter`) and has it print
report.html over its DevTools pipe once the page and its figures are written.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import shutil
import signal
import subprocess
import tempfile
import textwrap
import time
from pathlib import Path

__all__ = ["write_pdf", "find_chromium", "start_chromium", "ChromiumPrinter", "pdf_page_count", "CHROMIUM_NAMES",
           "CHROMIUM_TIMEOUT_S"]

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


def chromium_command(executable: str, html_path: Path | None, pdf_path: Path | None, profile: Path, *,
                     pipe: bool = False) -> list[str]:
    """Chromium's command line printing ``html_path`` to ``pdf_path`` (A4, no header/footer);
    ``pipe``: instead waiting for DevTools commands on fds 3 and 4 (:class:`ChromiumPrinter`)."""
    cmd = [executable, "--headless", "--disable-gpu", "--no-first-run", "--no-default-browser-check",
           f"--user-data-dir={profile}"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.insert(1, "--no-sandbox")  # Chromium's sandbox refuses to run as root
    if pipe:
        return cmd + ["--remote-debugging-pipe", "about:blank"]
    if html_path is None or pdf_path is None:
        raise ValueError("chromium_command: html_path and pdf_path are needed without pipe")
    return cmd + ["--no-pdf-header-footer", f"--print-to-pdf={pdf_path}", html_path.resolve().as_uri()]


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


class ChromiumPrinter:
    """A headless Chromium started ahead of the print (it takes a second or two to start):
    :meth:`print` prints a page over the DevTools protocol on a pipe
    (``--remote-debugging-pipe``: JSON messages ending in NUL on the child's fds 3 and
    4), the same print as ``--print-to-pdf`` (A4 from the page's CSS, no header or
    footer); :meth:`close` ends it (it also ends when this process does: its pipe closes).
    Use it as a context manager; :func:`start_chromium` makes one."""

    def __init__(self, executable: str):
        import fcntl

        self.executable = executable
        self._profile = tempfile.mkdtemp(prefix="railvib-chromium-")
        commands_r, self._commands = os.pipe()
        self._answers, answers_w = os.pipe()
        # fds 3 and 4 of the child come from dup2, which needs the pipe's fds elsewhere.
        ends = [fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10) for fd in (commands_r, answers_w)]
        os.close(commands_r)
        os.close(answers_w)
        cmd = chromium_command(executable, None, None, Path(self._profile), pipe=True)
        try:
            self._pid: int | None = os.posix_spawn(executable, cmd, dict(os.environ), file_actions=[
                (os.POSIX_SPAWN_DUP2, ends[0], 3), (os.POSIX_SPAWN_DUP2, ends[1], 4),
                (os.POSIX_SPAWN_OPEN, 0, os.devnull, os.O_RDONLY, 0),
                (os.POSIX_SPAWN_OPEN, 1, os.devnull, os.O_WRONLY, 0),
                (os.POSIX_SPAWN_OPEN, 2, os.devnull, os.O_WRONLY, 0)])
        except OSError:
            self._pid = None
            self.close()
            raise
        finally:
            for fd in ends:
                os.close(fd)
        self._buffer = b""
        self._last_id = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _call(self, method: str, params: dict | None = None, session: str | None = None,
              *, deadline: float) -> dict:
        self._last_id += 1
        message: dict = {"id": self._last_id, "method": method, "params": params or {}}
        if session is not None:
            message["sessionId"] = session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        answer = self._receive(lambda m: m.get("id") == self._last_id, deadline)
        if "error" in answer:
            raise RuntimeError(f"{method}: {answer['error']}")
        return answer.get("result", {})

    def _receive(self, wanted, deadline: float) -> dict:
        import select

        while True:
            while b"\0" in self._buffer:
                raw, self._buffer = self._buffer.split(b"\0", 1)
                message = json.loads(raw)
                if wanted(message):
                    return message
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._answers], [], [], left)[0]:
                raise TimeoutError(f"no answer within {CHROMIUM_TIMEOUT_S:g} s")
            chunk = os.read(self._answers, 1 << 20)
            if not chunk:
                raise RuntimeError("Chromium closed its DevTools pipe")
            self._buffer += chunk

    def print(self, html_path: Path, pdf_path: Path) -> str | None:
        """Print ``html_path`` to ``pdf_path`` once the page and its images have loaded;
        None on success, else why it failed (one line; Chromium is then closed)."""
        if self._pid is None:
            return "Chromium is closed"
        deadline = time.monotonic() + CHROMIUM_TIMEOUT_S
        try:
            target = self._call("Target.createTarget", {"url": "about:blank"}, deadline=deadline)["targetId"]
            session = self._call("Target.attachToTarget", {"targetId": target, "flatten": True},
                                 deadline=deadline)["sessionId"]
            self._call("Page.enable", session=session, deadline=deadline)
            self._call("Page.navigate", {"url": Path(html_path).resolve().as_uri()}, session=session,
                       deadline=deadline)
            self._receive(lambda m: m.get("method") == "Page.loadEventFired" and m.get("sessionId") == session,
                          deadline)
            done = self._call("Page.printToPDF", {"displayHeaderFooter": False, "preferCSSPageSize": True},
                              session=session, deadline=deadline)
            data = base64.b64decode(done["data"])
        except (OSError, RuntimeError, KeyError, ValueError, TimeoutError) as exc:
            self.close()
            return f"{self.executable} (DevTools pipe): {' '.join(str(exc).split())[-300:]}"
        if data[:5] != b"%PDF-":
            self.close()
            return f"{self.executable} (DevTools pipe): the print is not a PDF"
        Path(pdf_path).write_bytes(data)
        return None

    def close(self) -> None:
        """End Chromium (closing its pipe ends it; killed if it lingers) and remove its profile."""
        for name in ("_commands", "_answers"):
            fd = getattr(self, name, None)
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
                setattr(self, name, None)
        if self._pid is not None:
            pid, self._pid = self._pid, None
            for _ in range(20):
                if os.waitpid(pid, os.WNOHANG)[0]:
                    break
                time.sleep(0.05)
            else:
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
        shutil.rmtree(self._profile, ignore_errors=True)


def start_chromium() -> ChromiumPrinter | None:
    """A :class:`ChromiumPrinter` starting in the background, or None (no Chromium found,
    or it cannot be started: :func:`write_pdf` then prints as before)."""
    executable = find_chromium()
    if executable is None or not hasattr(os, "posix_spawn"):
        return None
    try:
        return ChromiumPrinter(executable)
    except OSError:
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
              engine: str | None = None, printer: ChromiumPrinter | None = None) -> dict:
    """Write ``pdf_path`` from the report; return ``{"engine": ..., "note": ...}``.

    ``engine``: ``"chromium"`` (print ``html_path``; falls back to matplotlib if
    Chromium fails), ``"matplotlib"`` (``text`` lines on A4 pages, then one page
    per figure of ``figures``, ``(file name, caption)`` in the folder of
    ``html_path``) or None (Chromium when :func:`find_chromium` finds one).
    ``printer``: a Chromium started ahead (:func:`start_chromium`) to print with;
    if it fails, Chromium is started again for the print.
    """
    html_path, pdf_path = Path(html_path), Path(pdf_path)
    if engine not in (None, "chromium", "matplotlib"):
        raise ValueError(f"engine = {engine!r}: must be 'chromium', 'matplotlib' or None")
    note = ""
    executable = find_chromium() if engine in (None, "chromium") else None
    ahead = None
    if executable is not None and printer is not None:
        ahead = printer.print(html_path, pdf_path)
        if ahead is None:
            return {"engine": "chromium", "note": f"printed from report.html by {printer.executable}"}
    if executable is not None:
        failed = _print_with_chromium(executable, html_path, pdf_path)
        if failed is None:
            return {"engine": "chromium", "note": f"printed from report.html by {executable}"
                                                  + (f" (the Chromium started ahead failed: {ahead})" if ahead else "")}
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
