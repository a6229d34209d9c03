"""The progress line: what it counts and shows, on a terminal and in a log."""

from __future__ import annotations

import io

from harness.bench.progress import Progress, clock


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_bar_shows_done_failures_and_time_left() -> None:
    bar = Progress(10, None, already=2)
    bar.update(3, 1)
    text = bar.text()
    assert "5/10 runs" in text and "1 failed" in text and "ETA 0:" in text
    assert text.startswith("[" + "#" * 14 + "." * 14 + "]")  # half of 28 cells


def test_steps_by_label_redraw_one_terminal_line() -> None:
    term = _Terminal()
    progress = Progress(4, term, unit="steps", failures=False)
    progress("case1: workspace analysis")
    progress("case1: bezier")
    progress.close()
    first, second = term.getvalue().split("\r")[1:]
    assert "1/4 steps" in first and first.rstrip().endswith("case1: workspace analysis")
    assert "2/4 steps" in second and "failed" not in second
    # The shorter second line blanks what the first left behind, and the line ends once.
    assert len(second) == len(first) + 1 and second.endswith("\n")


def test_nothing_is_shown_early_nor_in_a_log_unless_asked() -> None:
    term = _Terminal()
    quiet = Progress(3, term, delay_s=3600.0)
    quiet("a")
    quiet.close()
    assert term.getvalue() == ""
    log = io.StringIO()
    silent = Progress(3, log, log_every_s=None)
    silent.update(3)
    assert log.getvalue() == ""


def test_a_log_gets_a_line_now_and_then_and_at_the_end() -> None:
    log = io.StringIO()
    progress = Progress(3, log, log_every_s=3600.0)
    progress.update(1)
    progress.update(1)  # too soon for another line
    progress.update(1, 1)  # the last run: a line
    lines = log.getvalue().splitlines()
    assert len(lines) == 2
    assert "1/3 runs" in lines[0] and "3/3 runs, 1 failed" in lines[1]


def test_clock_reads_hours_minutes_seconds() -> None:
    assert clock(3725.4) == "1:02:05"
    assert clock(59.6) == "0:01:00"
