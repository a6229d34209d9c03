"""Run a step plan on a board over a link: configure, fill the queue, start, keep it fed,
read back."""

from __future__ import annotations

import gc
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hw import protocol as p
from hw.config import StepperConfig, step_limits
from hw.errors import HardwareError, ProtocolError
from hw.link import Link, Status
from hw.plan import TICK_HZ, AxisPlan, StepPlan
from hw.stop import stop_both

__all__ = ["RunReport", "commanded_steps", "configure_board", "run_plan"]

START_DELAY_TICKS = 4000  # 2 ms: both axes' first events are timed from the same instant
STATUS_EVERY_S = 0.1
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


def configure_board(link: Link, config: StepperConfig) -> None:
    """Send the session's settings: step limits, watchdog and idle times, endstop inputs.

    The firmware refuses motion until this is done in the session.
    """
    set_copies(link, config)
    for a, ax in enumerate(config.axes):
        link.call(p.cmd_limits(a, *step_limits(ax)))
        h = ax.homing
        if h is None:
            link.call(p.cmd_endstop(a, 0, 0, 0))
        else:
            level = 1 if h.normally_closed else 0  # NC with the pull-up: open (tripped) = high
            link.call(p.cmd_endstop(a, h.pin, level, h.toward_dir_flag(ax)))


def set_copies(link: Link, config: StepperConfig) -> None:
    """Match the repeats of frames, both ways, to the line's measured damage."""
    copies = link.suggested_copies()
    link.call(p.cmd_times(config.watchdog_ms, config.idle_disable_ms, copies))
    link.copies = copies


def commanded_steps(axis: AxisPlan, elapsed_s: float) -> int:
    """The position the plan commands `elapsed_s` after its start [micro-steps]."""
    n = int(np.searchsorted(axis.step_ticks, elapsed_s * TICK_HZ, side="right"))
    return axis.start_steps + int(axis.step_dirs[:n].sum())


def run_plan(
    link: Link,
    plan: StepPlan,
    *,
    progress: Callable[[float], None] | None = None,
    live: Callable[[float, Status], None] | None = None,
    stop: threading.Event | None = None,
    config: StepperConfig | None = None,
) -> RunReport:
    """Execute ``plan``; the board must already stand at the plan's start position.

    Args:
        progress: called with the fraction of the run's time gone.
        live: called with the seconds since the start and each STATUS read during the run.
        stop: set it to stop both axes at once (out-of-band stop bytes and a STOP frame).
        config: when given, the repeats of frames are matched to the line first.

    Raises:
        HardwareError: the board does not know where the arm is, or reports an underrun or
            another error during the run.
        BoardResetError: the board was reset during the run.
    """
    before = link.status()
    if not before.position_known:
        # A stop since the position was found (the watchdog, an e-stop, the drivers off) has
        # made it unknown: clearing the error would not make it known again.
        raise HardwareError(f"the board does not know where the arm is: {before.describe()}")
    link.call(p.cmd_clear())
    link.call(p.cmd_enable(True))
    if config is not None:
        set_copies(link, config)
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
            if not ready or len(link._pending) >= link.window:
                return
            a = min(ready, key=lambda k: starts[k][0])
            interval, count, add, flags = queues[a].popleft()
            starts[a].popleft()
            link.send(p.cmd_queue_move(a, interval, count, add, flags))

    # What the heap holds now is left out of the collector's passes until the run ends: one
    # full collection of a process that has loaded the planners and MuJoCo took 230 ms here,
    # a stop of the feeding and the heartbeats as long as the board's 250 ms watchdog.
    gc.freeze()
    try:
        return _run(link, plan, queues, feed, progress, live, stop)
    except ProtocolError as e:
        # A refused move: most likely the board stopped (an underrun) and refuses more.
        link.recover()
        status = link.status()
        if status.state == "error":
            raise HardwareError(f"{_error_text(status)} ({e})") from e
        raise
    finally:
        gc.unfreeze()


def _error_text(status: Status) -> str:
    return (
        f"the board stopped: {status.describe()}; both axes stopped together at "
        f"{status.position_steps} steps"
    )


def _run(link, plan, queues, feed, progress, live, stop) -> RunReport:  # type: ignore[no-untyped-def]
    while any(queues[a] and link.free_slots(a) > 0 for a in (0, 1)):  # fill both queues
        feed()
        link.poll(0.001)
    link.flush()
    link.send(p.cmd_start(START_DELAY_TICKS))
    t0 = time.monotonic()
    total = plan.duration_s + START_DELAY_TICKS / TICK_HZ
    last_request = t0
    stopped = False
    # The loop never waits for an answer: a lost STATUS reply must not stop the feeding.
    while True:
        if stop is not None and stop.is_set():
            stop_both(link)
            stopped = True
            break
        link.poll(0.001)
        feed()
        now = time.monotonic()
        if progress:
            progress(min((now - t0) / total, 1.0))
        waiting = any(queues[a] and link.free_slots(a) <= 0 for a in (0, 1))
        # Past the planned end, ask often: only a STATUS says the board is done.
        due = now - last_request > (STATUS_EVERY_S if now - t0 < total else 0.02)
        if due or (waiting and not link.busy and now - last_request > CREDIT_EVERY_S):
            last_request = now
            link.request_status()
        status = link.take_status()
        if status is not None:
            if live:
                live(now - t0 - START_DELAY_TICKS / TICK_HZ, status)
            if status.state == "error":
                raise HardwareError(_error_text(status))
            if status.state == "idle" and not queues[0] and not queues[1] and now - t0 > 0.1:
                break
    link.flush(3.0)
    final = link.status(timeout_s=5.0)
    expected = (plan.axes[0].end_steps, plan.axes[1].end_steps)
    return RunReport(final, expected, stopped, link.resends)
