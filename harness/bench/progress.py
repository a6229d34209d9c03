"""One progress display for the long commands: Table 3, the planner table and sweeps.

A bar, steps done out of the total, failures, the rate and the time left, and the step now
running, on one line of a stream (stderr). On a terminal the line is redrawn in place; on
anything else (a log file, CI) a line is written every few seconds and at the end, or
nothing at all.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import KW_ONLY, dataclass, field
from typing import TextIO

__all__ = ["Progress", "clock"]

BAR_WIDTH = 28
LABEL_WIDTH = 48


def clock(seconds: float) -> str:
    """``seconds`` as H:MM:SS, rounded to the second."""
    s = round(seconds)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


@dataclass
class Progress:
    """A progress line of ``total`` steps on ``stream``.

    It counts in two ways: calling it with a label says that the step so called begins (the
    ``progress`` callback of :func:`harness.bench.table3.run_benchmark` and
    :func:`harness.bench.planner_table.run_planner_table`); :meth:`update` counts steps
    that finished, and how many of them failed (the sweep).

    Attributes:
        total: steps in all.
        stream: where the line goes; None shows nothing.
        unit: what a step is called on the line ("runs", "steps").
        already: steps done before this display started (a resumed sweep); they count as
            done but not in the rate.
        delay_s: show nothing until this long after the start [s], so that a task that ends
            at once prints nothing.
        log_every_s: on a stream that is not a terminal, write a line this often [s] and at
            the end; None: write nothing there.
        failures: whether the line counts failed steps.
        done: steps done (or begun, when counted by label), ``already`` included.
        failed: steps that failed.
        label: the step now running, or "".
    """

    total: int
    stream: TextIO | None = sys.stderr
    _: KW_ONLY
    unit: str = "runs"
    already: int = 0
    delay_s: float = 0.0
    log_every_s: float | None = 5.0
    failures: bool = True
    done: int = field(init=False)
    failed: int = field(init=False, default=0)
    label: str = field(init=False, default="")
    start: float = field(init=False, default_factory=time.monotonic)
    last: float = field(init=False, default=-math.inf)
    shown: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self.done = self.already

    @property
    def tty(self) -> bool:
        """Whether the stream is a terminal, where the line is redrawn in place."""
        return bool(self.stream is not None and self.stream.isatty())

    def text(self) -> str:
        """The line as text, without its line end."""
        ran = self.done - self.already
        elapsed = time.monotonic() - self.start
        left = max(self.total - self.done, 0)
        eta = "?" if ran <= 0 else clock(elapsed / ran * left)
        filled = int(BAR_WIDTH * min(self.done, self.total) / max(self.total, 1))
        parts = [f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {self.done:,}/{self.total:,} "]
        parts.append(self.unit)
        if self.failures:
            parts.append(f", {self.failed:,} failed")
        parts.append(f", {ran / max(elapsed, 1e-9):.1f} {self.unit}/s, ETA {eta}")
        if self.label:
            parts.append(f" {self.label[:LABEL_WIDTH]}")
        return "".join(parts)

    def __call__(self, label: str) -> None:
        """Say that the step called ``label`` begins."""
        self.done += 1
        self.label = label
        self._draw()

    def update(self, done: int, failed: int = 0) -> None:
        """Count ``done`` more finished steps, ``failed`` of them failed, and redraw."""
        self.done += done
        self.failed += failed
        self._draw()

    def _draw(self) -> None:
        if self.stream is None:
            return
        now = time.monotonic()
        if now - self.start < self.delay_s:
            return
        line = self.text()
        if self.tty:
            # Blanks over what a longer line before left on the terminal.
            self.stream.write("\r" + line.ljust(self.shown))
            self.shown = max(self.shown, len(line))
        elif self.log_every_s is not None and (
            now - self.last >= self.log_every_s or self.done >= self.total
        ):
            self.stream.write(line + "\n")
        else:
            return
        self.last = now
        self.stream.flush()

    def close(self) -> None:
        """End the line on a terminal, once anything was shown there."""
        if self.stream is not None and self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()
