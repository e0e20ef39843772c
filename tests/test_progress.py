"""Progress lines: in place on a terminal, one line per step in a log."""

import io

import pytest

from railvib._progress import ProgressLine


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_log_gets_one_line_per_tenth_and_a_final_line():
    out, clock = io.StringIO(), FakeClock()
    line = ProgressLine("stage", stream=out, clock=clock)
    for k in range(1, 1001):
        clock.now += 0.01
        line(k / 1000, f"{k} of 1000")
    line(1.0)  # after the end: ignored
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    assert len(lines) == 10
    assert lines[0].startswith("stage:  10.0 % (100 of 1000), 1.0 s, about 9 s left")
    assert lines[4].startswith("stage:  50.0 % (500 of 1000), 5.0 s, about 5 s left")
    assert lines[-1] == "stage: 100.0 % (1000 of 1000), 10.0 s"


def test_log_with_coarse_updates_skips_no_step_twice():
    out = io.StringIO()
    line = ProgressLine("g", stream=out, step=0.25, clock=FakeClock())
    for fraction in (0.1, 0.3, 0.35, 0.8, 1.0):
        line(fraction)
    percents = [ln.split(":")[1].split("%")[0].strip() for ln in out.getvalue().splitlines()]
    assert percents == ["30.0", "80.0", "100.0"]


def test_terminal_line_is_rewritten_in_place():
    out, clock = Terminal(), FakeClock()
    line = ProgressLine("stage", stream=out, clock=clock)
    line(0.5, "a long detail text")
    clock.now += 1.0
    line(1.0)
    text = out.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and text.count("\n") == 1
    first, second = text.split("\r")[1:]
    assert len(second.rstrip("\n")) >= len(first)  # padded over the longer line


def test_no_estimate_within_the_first_second():
    out, clock = io.StringIO(), FakeClock()
    line = ProgressLine("fast", stream=out, clock=clock)
    clock.now += 0.2
    line(0.5)
    assert out.getvalue() == "fast:  50.0 %, 0.2 s\n"


def test_step_is_validated():
    with pytest.raises(ValueError, match="step"):
        ProgressLine("x", step=0.0)
