"""Waits of the hardware tests on the simulated board, never on the wall clock alone.

Each waits for something the board or the simulator does (an event from the run, the
board's reported state, pulses or received bytes on the pin log, whose times are the
simulator's own clock) and has a deadline generous enough for a loaded machine; a wait that
runs out fails saying what did not happen, instead of a test reading a result not written.
"""

from __future__ import annotations

import queue
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np

from hw import protocol as p
from hw.link import Link, Status
from hw.pinlog import PinLog, read_pin_log

DEADLINE_S = 60.0
POLL_S = 0.02  # how often a changing file is read again while waiting on it


def wait_for(event: threading.Event, what: str, timeout_s: float = DEADLINE_S) -> None:
    """Wait until `event` is set; fail saying `what` did not happen in time."""
    assert event.wait(timeout_s), f"{what} did not happen within {timeout_s:g} s"


def join_run(thread: threading.Thread, box: dict, timeout_s: float = DEADLINE_S) -> dict:
    """Wait for a run thread to end; returns what it left in `box` ("report" or "error")."""
    thread.join(timeout_s)
    assert not thread.is_alive(), f"run thread did not finish within {timeout_s:g} s"
    assert box, "run thread ended without a report or an error"
    return box


def wait_until(
    link: Link, condition: Callable[[Status], bool], timeout_s: float = DEADLINE_S
) -> Status:
    """Ask the board for its status until `condition(status)` holds; returns that status."""
    deadline = time.monotonic() + timeout_s
    while not condition(status := link.status()):
        assert time.monotonic() < deadline, f"the board is still {status} after {timeout_s:g} s"
        link.poll(0.01)
    return status


def wait_for_log(
    log: Path,
    condition: Callable[[PinLog], bool],
    what: str,
    timeout_s: float = DEADLINE_S,
    *,
    link: Link | None = None,
    proc: subprocess.Popen | None = None,
) -> PinLog:
    """Read the pin log (flushed every 20 ms of simulated time) until `condition` holds of
    it; returns that log. With `link`, the link is polled meanwhile (its heartbeats keep the
    board's clock visible in the log's received bytes); with `proc`, fail at once if that
    process ends first."""
    deadline = time.monotonic() + timeout_s
    while True:
        if log.exists():
            pins = read_pin_log(log)
            if condition(pins):
                return pins
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process ended ({proc.returncode}) before {what}")
        assert time.monotonic() < deadline, f"{what}: not on the pin log within {timeout_s:g} s"
        if link is not None:
            link.poll(POLL_S)
        else:
            time.sleep(POLL_S)


def wait_for_steps(
    log: Path, count: int, timeout_s: float = DEADLINE_S, proc: subprocess.Popen | None = None
) -> PinLog:
    """Wait until the pin log holds `count` pulses of both axes together."""
    return wait_for_log(
        log,
        lambda pins: pins.step_us[0].size + pins.step_us[1].size >= count,
        f"{count} pulses",
        timeout_s,
        proc=proc,
    )


def sim_time_us(pins: PinLog) -> float:
    """The simulator's clock as the log last showed it: its last byte received [us]."""
    return float(pins.rx_us[-1]) if pins.rx_us.size else 0.0


# How late the board may act on the second stop byte after the simulator handed it to the
# UART: bytes still ahead of it in simavr's receive FIFO (at most 64), one per 40 us at
# 250000 baud, and the receive interrupt's latency behind a step interrupt (20 us).
STOP_BYTES_LATENCY_US = 64 * 40.0 + 20.0


def stop_bytes_taken_us(pins: PinLog) -> float | None:
    """When the board acted on the out-of-band stop [us], or None before that: its receive
    interrupt stops both step timers and switches the drivers off together, so the first
    ENABLE-off edge once the second stop byte in a row was handed to the UART is that
    moment. Fails if that edge came later than STOP_BYTES_LATENCY_US after the byte."""
    rx = np.frombuffer(pins.rx_bytes, dtype=np.uint8)
    pairs = np.flatnonzero((rx[1:] == p.STOP_BYTE) & (rx[:-1] == p.STOP_BYTE))
    if not pairs.size:
        return None
    fed = float(pins.rx_us[pairs[0] + 1])
    off = pins.enable_us[(pins.enable_levels == 1) & (pins.enable_us >= fed)]
    if not off.size:
        return None
    assert off[0] - fed < STOP_BYTES_LATENCY_US, f"acted {off[0] - fed:.1f} us after the byte"
    return float(off[0])


def first_line_starting(stream: IO[str], prefix: str, timeout_s: float = DEADLINE_S) -> str:
    """The first line of `stream` that starts with `prefix` (earlier ones are dropped); a
    reader thread does the blocking reads, so that the wait has a deadline."""
    found: queue.Queue[str | None] = queue.Queue()

    def read() -> None:
        for line in stream:
            if line.startswith(prefix):
                found.put(line)
                return
        found.put(None)

    threading.Thread(target=read, daemon=True).start()
    try:
        line = found.get(timeout=timeout_s)
    except queue.Empty:
        raise AssertionError(f"no line starting {prefix!r} within {timeout_s:g} s") from None
    assert line is not None, f"the output ended without a line starting {prefix!r}"
    return line
