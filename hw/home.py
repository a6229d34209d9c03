"""``python -m hw.home``: find each joint's endstop switch, so the board knows where the arm is.

Each joint in turn (shoulder, then elbow) moves fast towards its switch until it trips,
backs off, comes back slowly and takes the switch's angle (its home offset) as its
position; then both joints move to their park angles. Homing moves are not collision-
checked: clear the arm's reach first. The board refuses motion until it is homed, or until
the host sets the position (``python -m hw.replay --set-start``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack

from harness.core.errors import HarnessError
from hw import protocol as p
from hw.config import DEFAULT_CONFIG, StepperConfig, homing_intervals, load_config, radians_to_steps
from hw.errors import HardwareError
from hw.link import Link, Status
from hw.runner import configure_board

__all__ = ["home_all", "home_axis", "main", "move_to"]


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
    """Home the shoulder, then the elbow, then (``park``) move both to their park angles."""
    configure_board(link, config)
    status = link.status()
    for axis in (0, 1):
        status = home_axis(link, config, axis)
        print(f"{config.axes[axis].name} homed: {status.position_steps[axis]} steps")
    if park:
        target = tuple(
            round(float(radians_to_steps(ax, ax.homing.park_rad))) if ax.homing else pos
            for ax, pos in zip(config.axes, status.position_steps, strict=True)
        )
        status = move_to(link, config, (target[0], target[1]))
    link.call(p.cmd_enable(False))
    return status


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m hw.home``."""
    parser = argparse.ArgumentParser(prog="python -m hw.home", description=__doc__.split("\n")[0])
    parser.add_argument("--config", default=str(DEFAULT_CONFIG), help="stepper configuration TOML")
    parser.add_argument("--port", help="serial port (default: find the board)")
    parser.add_argument("--sim", action="store_true", help="home the simulated UNO")
    parser.add_argument("--no-park", action="store_true", help="stay at the switches")
    return parser


def run(
    args: argparse.Namespace,
    *,
    port: str | None = None,
    reset: Callable[[], None] | None = None,
) -> int:
    """Everything after parsing; ``port`` and ``reset`` as in :func:`hw.replay.run`."""
    from hw.replay import find_board, open_board

    config = load_config(args.config)
    with ExitStack() as stack:
        if args.sim and port is None:
            from hw.sim import SimulatedUno

            sim = stack.enter_context(SimulatedUno(config=config))
            port, reset = sim.port, sim.reset
        elif port is None:
            port = args.port or find_board()
        stream = open_board(port, config.baud, reset)
        stack.callback(stream.close)
        link = Link(stream)
        link.identify(timeout_s=3.0)
        status = home_all(link, config, park=not args.no_park)
    print(f"homed; the arm stands at {status.position_steps} steps ({status.describe()})")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except (HarnessError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted: the board's watchdog stops the arm", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
