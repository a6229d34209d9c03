"""Stopping the arm: both axes at once on request (Ctrl-C), and the e-stop latch.

:func:`stop_both` is the one way the host stops the board: the out-of-band stop bytes, which
the board handles in its receive interrupt ahead of everything queued, then a STOP frame.
The runner calls it for a stop requested during a run; :func:`stop_on_interrupt` wraps what
a command line does with the board (homing, a jog, a whole replay) so that a Ctrl-C anywhere
in it stops both axes, reads the counters back and ends in one line and exit status 130.

An emergency stop stays latched on the board until it is cleared deliberately
(:func:`clear_estop`, ``python -m hw.jog --clear-estop``); no tool clears it on its own, and
:func:`check_no_estop` refuses motion while it is latched.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TypeVar

from hw import protocol as p
from hw.errors import HardwareError, ProtocolError
from hw.link import Link, Status

__all__ = [
    "EXIT_INTERRUPTED",
    "Stopped",
    "check_no_estop",
    "clear_estop",
    "report_stopped",
    "stop_after_interrupt",
    "stop_both",
    "stop_on_interrupt",
]

#: The exit status of a command line stopped by Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130
READ_BACK_TIMEOUT_S = 5.0
T = TypeVar("T")


def stop_both(link: Link) -> None:
    """Stop both axes at once: the out-of-band stop bytes, then a STOP frame.

    Moves still in flight reach a board the stop bytes already stopped, which refuses them
    (seen on a loaded machine): those refusals are the stop's doing, not a failure of the run.

    Raises:
        NoAnswerError: the board did not acknowledge the STOP frame.
    """
    link.send_stop_bytes()
    sent = False
    for _ in range(link.window + 2):  # each frame in flight is refused at most once
        try:
            if not sent:
                link.send(p.cmd_stop())
                sent = True
            link.flush(3.0)
            return
        except ProtocolError:
            continue
    link.flush(3.0)


@dataclass(frozen=True)
class Stopped:
    """A Ctrl-C stopped both axes.

    Attributes:
        status: the board's status read back after the stop, or None when it did not
            confirm the stop.
        problem: why it did not, or "".
    """

    status: Status | None
    problem: str = ""

    def message(self) -> str:
        """The one line a command line prints for it."""
        if self.status is None:
            return (
                "interrupted: the stop bytes were sent, but the board did not confirm the stop "
                f"({self.problem}); its watchdog stops the axes if the host is silent"
            )
        return (
            "interrupted: both axes stopped at once (stop bytes, then a STOP frame); the board "
            f"counted {self.status.position_steps} steps ({self.status.describe()})"
        )


@contextmanager
def _sigint_ignored() -> Iterator[None]:
    """A second Ctrl-C must not cut the stop short (only the main thread handles signals)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def stop_after_interrupt(link: Link) -> Stopped:
    """Stop both axes after a Ctrl-C and read the counters back.

    The interrupt may have cut the link's bookkeeping short anywhere (a frame counted but not
    written, say), so the stop bytes go out first, whatever the link's state; if the STOP
    frame is then not acknowledged, a new session is opened and the STOP sent in it.
    """
    with _sigint_ignored():
        link.send_stop_bytes()
        try:
            stop_both(link)
            return Stopped(link.status(timeout_s=READ_BACK_TIMEOUT_S))
        except HardwareError:
            pass
        try:
            link.recover()
            link.call(p.cmd_stop())
            return Stopped(link.status(timeout_s=READ_BACK_TIMEOUT_S))
        except HardwareError as e:
            return Stopped(None, str(e))


def stop_on_interrupt(link: Link, body: Callable[[], T]) -> T | Stopped:
    """Run ``body``; a Ctrl-C in it stops both axes and returns how (:class:`Stopped`)."""
    try:
        return body()
    except KeyboardInterrupt:
        return stop_after_interrupt(link)


def report_stopped(stopped: Stopped) -> int:
    """Print the stop's one line on stderr; returns the exit status, EXIT_INTERRUPTED."""
    print(stopped.message(), file=sys.stderr)
    return EXIT_INTERRUPTED


def check_no_estop(status: Status) -> None:
    """Refuse motion while the board reports an emergency stop: it is latched until cleared
    deliberately.

    Raises:
        HardwareError: saying how to clear it.
    """
    if not status.errors & p.ERR_ESTOP:
        return
    pressed = (
        "the e-stop button still reads pressed (or its wire is broken): release it, then "
        if status.flags & p.STATUS_ESTOP_IN
        else ""
    )
    raise HardwareError(
        f"an emergency stop is latched on the board ({status.describe()}): {pressed}clear it "
        "deliberately with python -m hw.jog --clear-estop; nothing moved"
    )


def clear_estop(link: Link) -> Status:
    """The deliberate reset of a latched emergency stop (CLEAR with its e-stop flag): the one
    place a host tool sends it, and only when asked (``python -m hw.jog --clear-estop``).

    Returns the board's status after it; the position stays unknown after an e-stop.

    Raises:
        HardwareError: the e-stop input still reads pressed, or the board refused the clear.
    """
    status = link.status()
    if status.flags & p.STATUS_ESTOP_IN:
        raise HardwareError(
            "the e-stop button still reads pressed (or its wire is broken): release it "
            "first; nothing was cleared"
        )
    link.call(p.cmd_clear(estop=True))
    return link.status()
