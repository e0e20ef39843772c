"""Progress lines for the long stages (time stepping, ground evaluation).

On a terminal the line is rewritten in place; written to a file or a pipe
(a batch job's log, a cluster's output file) it prints one line at each
``step`` of the work instead, so a log stays readable.  Each line gives the
elapsed time and, once a second has passed, an estimate of the time left.
"""

from __future__ import annotations

import sys
import time


class ProgressLine:
    """Report a stage's progress on ``stream`` (default: ``sys.stderr``).

    Call with the fraction done (0..1) and an optional detail string; the
    line for fraction 1 ends the stage with a newline.  ``step`` is the
    fraction between two lines when the stream is not a terminal (default
    0.1, ten lines a stage).  ``clock`` gives the time in seconds (for tests).
    """

    def __init__(self, label: str, stream=None, step: float = 0.1, clock=time.monotonic):
        if not 0.0 < step <= 1.0:
            raise ValueError(f"step = {step!r}: must be in (0, 1]")
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.step = step
        self.clock = clock
        self.start = clock()
        isatty = getattr(self.stream, "isatty", None)
        self.interactive = bool(isatty and isatty())
        self._next = step  # next fraction at which a non-interactive line is written
        self._finished = False
        self._width = 0  # length of the last interactive line

    def __call__(self, fraction: float, detail: str = "") -> None:
        if self._finished:
            return
        fraction = min(max(float(fraction), 0.0), 1.0)
        done = fraction >= 1.0
        if not self.interactive and not done:
            if fraction + 1e-12 < self._next:
                return
            self._next = (int(fraction / self.step + 1e-9) + 1) * self.step
        elapsed = self.clock() - self.start
        text = f"{self.label}: {100 * fraction:5.1f} %"
        if detail:
            text += f" ({detail})"
        text += f", {elapsed:.1f} s"
        if not done and fraction > 0.0 and elapsed >= 1.0:  # no estimate for a stage that is over in a blink
            text += f", about {elapsed * (1.0 - fraction) / fraction:.0f} s left"
        if self.interactive:
            # Pad so a shorter line fully overwrites a longer one.
            self.stream.write("\r" + text.ljust(self._width) + ("\n" if done else ""))
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
        self._finished = done
