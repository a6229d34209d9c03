"""Homing: find each joint's endstop switch, so the board knows where the arm is.

Each joint in turn (shoulder, then elbow) moves fast towards its switch until it trips,
backs off, comes back slowly and takes the switch's angle (its home offset) as its
position; then both joints move to their park angles. Homing moves are not collision-
checked. The board runs each homing itself (the HOME command); the host sends it, waits
and checks the result.
"""

from __future__ import annotations

import math
import time

from hw import protocol as p
from hw.config import StepperConfig, homing_intervals, radians_to_steps
from hw.errors import HardwareError
from hw.link import Link, Status
from hw.stop import check_no_estop

__all__ = ["home_all", "home_axis", "move_to"]


def _wait_while(link: Link, states: tuple[str, ...], timeout_s: float) -> Status:
    deadline = time.monotonic() + timeout_s
    while True:
        status = link.status()
        if status.state not in states:
            return status
        if time.monotonic() > deadline:
            link.send_stop_bytes()
            raise HardwareError(f"the board was still {status.state} after {timeout_s:g} s")
        link.poll(0.02)


def home_axis(link: Link, config: StepperConfig, axis: int) -> Status:
    """Home one joint; returns the board's status after it.

    Raises:
        HardwareError: the joint has no switch, or the board reports that homing failed.
    """
    ax = config.axes[axis]
    h = ax.homing
    if h is None:
        raise HardwareError(f"{ax.name} has no endstop_pin in {config.source}: cannot home it")
    fast, slow, backoff = homing_intervals(ax)
    lo, hi = ax.angle_limits_rad
    span = abs(hi - lo) + abs(h.offset_rad - h.park_rad) + 4 * h.backoff_rad
    travel = math.ceil(span * abs(ax.steps_per_rad))
    home = round(float(radians_to_steps(ax, h.offset_rad)))
    link.call(p.cmd_clear())
    link.call(p.cmd_home(axis, fast, slow, backoff, travel, home))
    seconds = travel * fast / 2e6 + 3 * backoff * slow / 2e6 + 5.0
    status = _wait_while(link, ("homing",), seconds)
    if status.state == "error" or not status.flags & (p.STATUS_HOMED0 << axis):
        raise HardwareError(f"homing the {ax.name} failed: {status.describe()}")
    return status


def move_to(link: Link, config: StepperConfig, target_steps: tuple[int, int]) -> Status:
    """Move both joints to ``target_steps`` at their slow homing speed (no collision check)."""
    status = link.status()
    link.call(p.cmd_clear())
    for a, ax in enumerate(config.axes):
        delta = target_steps[a] - status.position_steps[a]
        interval = homing_intervals(ax)[1] if ax.homing else 20_000
        flags = p.FLAG_LAST | (p.FLAG_DIR if delta < 0 else 0)
        left = abs(delta)
        while left:
            n = min(left, 60_000)
            left -= n
            last = flags if not left else flags & ~p.FLAG_LAST
            link.send(p.cmd_queue_move(a, interval, n, 0, last))
    link.send(p.cmd_start(4000))
    link.flush(3.0)
    return _wait_while(link, ("running",), 120.0)


def home_all(link: Link, config: StepperConfig, *, park: bool = True) -> Status:
    """Home the shoulder, then the elbow, then (``park``) move both to their park angles;
    the drivers stay on (the board switches them off after its idle time, and the position
    is then unknown again: run in the same session). The link's session must be configured
    (:func:`hw.session.open_session` does it). Prints each joint's homed position.

    Raises:
        HardwareError: an emergency stop is latched, a joint has no switch, or homing or
            the park move failed.
    """
    status = link.status()
    check_no_estop(status)
    for axis in (0, 1):
        status = home_axis(link, config, axis)
        print(f"{config.axes[axis].name} homed: {status.position_steps[axis]} steps")
    if park:
        target = tuple(
            round(float(radians_to_steps(ax, ax.homing.park_rad))) if ax.homing else pos
            for ax, pos in zip(config.axes, status.position_steps, strict=True)
        )
        status = move_to(link, config, (target[0], target[1]))
    # The drivers stay on: switched off, a joint may slip to a detent, and the board then
    # forgets the position it just found.
    return status
