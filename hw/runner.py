"""Run a step plan on a board over a link: fill the queue, start, keep it fed, read back."""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from hw import protocol as p
from hw.errors import HardwareError, ProtocolError
from hw.link import Link, Status
from hw.plan import TICK_HZ, StepPlan

__all__ = ["RunReport", "run_plan"]

START_DELAY_TICKS = 4000  # 2 ms: both axes' first events are timed from the same instant
STATUS_EVERY_S = 0.25
CREDIT_EVERY_S = 0.004  # ask for the queue space this often while moves wait for it


@dataclass(frozen=True)
class RunReport:
    """How a run ended.

    Attributes:
        final: the board's last status.
        expected_steps: the positions the plan ends at (shoulder, elbow) [micro-steps].
        stopped: the run was ended by a stop request (Ctrl-C).
        resends: frames sent again during the run.
    """

    final: Status
    expected_steps: tuple[int, int]
    stopped: bool
    resends: int

    @property
    def exact(self) -> bool:
        """The board's step counters equal the plan's end positions."""
        return self.final.position_steps == self.expected_steps


def run_plan(
    link: Link,
    plan: StepPlan,
    *,
    progress: Callable[[float], None] | None = None,
    stop: threading.Event | None = None,
) -> RunReport:
    """Execute ``plan``; the board must already stand at the plan's start position.

    Raises:
        HardwareError: the board reports an underrun or another error during the run.
        BoardResetError: the board was reset during the run.
    """
    link.send(p.cmd_clear())
    link.send(p.cmd_enable(True))
    queues = [deque(ax.moves.tolist()) for ax in plan.axes]
    starts = []
    for ax in plan.axes:  # planned start time of each move, to feed the earlier axis first
        t, out = 0, deque[int]()
        for interval, count, add, _ in ax.moves.tolist():
            out.append(t)
            t += count * interval + add * count * (count - 1) // 2
        starts.append(out)

    def feed() -> None:
        while True:
            ready = [a for a in (0, 1) if queues[a] and link.free_slots(a) > 0]
            if not ready:
                return
            a = min(ready, key=lambda k: starts[k][0])
            interval, count, add, flags = queues[a].popleft()
            starts[a].popleft()
            link.send(p.cmd_queue_move(a, interval, count, add, flags))

    try:
        return _run(link, plan, queues, starts, feed, progress, stop)
    except ProtocolError as e:
        # A refused move: most likely the board stopped (an underrun) and refuses more.
        link.recover()
        status = link.status()
        if status.state == "error":
            raise HardwareError(_error_text(status)) from e
        raise


def _error_text(status: Status) -> str:
    why = "the board ran out of moves (underrun)" if status.underrun else "the board stopped"
    return f"{why}: both axes stopped together at {status.position_steps} steps"


def _run(link, plan, queues, starts, feed, progress, stop) -> RunReport:  # type: ignore[no-untyped-def]
    feed()
    link.flush()
    link.send(p.cmd_start(START_DELAY_TICKS))
    t0 = time.monotonic()
    total = plan.duration_s + START_DELAY_TICKS / TICK_HZ
    last_request = t0
    stopped = False
    # The loop never waits for an answer: a lost STATUS reply must not stop the feeding.
    while True:
        if stop is not None and stop.is_set():
            link.send(p.cmd_stop())
            link.flush(2.0)
            stopped = True
            break
        link.poll(0.001)
        feed()
        now = time.monotonic()
        if progress:
            progress(min((now - t0) / total, 1.0))
        waiting = any(queues[a] and link.free_slots(a) <= 0 for a in (0, 1))
        due = now - last_request > STATUS_EVERY_S
        if due or (waiting and not link.busy and now - last_request > CREDIT_EVERY_S):
            last_request = now
            link.request_status()
        status = link.take_status()
        if status is not None:
            if status.state == "error":
                raise HardwareError(_error_text(status))
            if status.state == "idle" and not queues[0] and not queues[1] and now - t0 > 0.1:
                break
    link.flush(2.0)
    final = link.status()
    expected = (plan.axes[0].end_steps, plan.axes[1].end_steps)
    return RunReport(final, expected, stopped, link.resends)
