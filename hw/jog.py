"""``python -m hw.jog JOINT ANGLE``: move one joint by an angle [rad], with the limit checks.

The move is a smooth rest-to-rest profile at 40% of the joint's speed and acceleration
limits, checked against the configured angle, speed, acceleration and step-rate limits
before anything is sent, and against the firmware's step limits on the board. The board
must know where the arm is: ``--home`` homes it first in this connection (opening an UNO's
port resets it), ``--at SHOULDER ELBOW`` declares the joint angles [rad] of an arm placed by
hand. The jog is not collision-checked: no scenario is involved. Ctrl-C stops both axes at
once (the stop bytes, then a STOP frame) and reads the counters back.

``python -m hw.jog --clear-estop`` is the deliberate reset of a latched emergency stop,
once the button is released; no other tool clears one. With a joint and an angle too, the
jog follows.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from hw import protocol as p
from hw.command import add_board_options, run_command
from hw.config import AXES, StepperConfig, load_config, radians_to_steps
from hw.errors import HardwareError
from hw.homing import home_all
from hw.link import Link
from hw.plan import plan_steps, rest_to_rest
from hw.runner import RunReport, run_plan
from hw.session import Reset, open_session
from hw.stop import Stopped, check_no_estop, clear_estop, report_stopped, stop_on_interrupt

__all__ = ["build_parser", "main", "run"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m hw.jog``."""
    parser = argparse.ArgumentParser(prog="python -m hw.jog", description=__doc__.split("\n")[0])
    parser.add_argument("joint", nargs="?", choices=AXES, help="the joint to move")
    parser.add_argument("angle", nargs="?", type=float, help="by how much [rad], signed")
    add_board_options(parser)
    parser.add_argument("--sim", action="store_true", help="jog the simulated UNO")
    known = parser.add_mutually_exclusive_group()
    known.add_argument("--home", action="store_true", help="home the arm first")
    known.add_argument(
        "--at", nargs=2, type=float, metavar=("SHOULDER", "ELBOW"), help="joint angles now [rad]"
    )
    parser.add_argument(
        "--clear-estop",
        action="store_true",
        help="clear a latched emergency stop (release the button first); then jog, if a "
        "joint and an angle are given",
    )
    return parser


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse and check the options: a jog needs a joint, an angle and --home or --at;
    ``--clear-estop`` alone needs none of them."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.joint is None and not args.clear_estop:
        parser.error("give JOINT ANGLE to jog, or --clear-estop")
    if args.joint is not None and args.angle is None:
        parser.error(f"give the angle [rad] to move the {args.joint} by")
    if args.joint is not None and not (args.home or args.at):
        parser.error("give --home or --at SHOULDER ELBOW: the board must know where the arm is")
    return args


def run(args: argparse.Namespace, *, port: str | None = None, reset: Reset | None = None) -> int:
    """Everything after parsing; ``port`` and ``reset`` as in :func:`hw.replay.run`."""
    config = load_config(args.config)
    simulate = args.sim and port is None
    with open_session(config, port=port or args.port, simulate=simulate, reset=reset) as session:
        link = session.link
        outcome = stop_on_interrupt(link, lambda: _in_session(link, config, args))
    if isinstance(outcome, Stopped):
        return report_stopped(outcome)
    if outcome is None:
        return 0
    print(
        f"{args.joint} moved by {args.angle:+.4f} rad: board at {outcome.final.position_steps} "
        f"steps, commanded {outcome.expected_steps}"
    )
    return 0 if outcome.exact else 1


def _in_session(link: Link, config: StepperConfig, args: argparse.Namespace) -> RunReport | None:
    """Clear the e-stop (``--clear-estop``), then jog when a joint is given; returns the
    jog's report, or None without one."""
    if args.clear_estop:
        status = clear_estop(link)
        print(f"emergency stop cleared: {status.describe()}")
    if args.joint is None:
        return None
    check_no_estop(link.status())
    if args.home:
        home_all(link, config)
    else:
        steps = [
            round(float(radians_to_steps(ax, q)))
            for ax, q in zip(config.axes, args.at, strict=True)
        ]
        link.call(p.cmd_set_position(steps[0], steps[1]))
    status = link.status()
    if not status.position_known:
        raise HardwareError(f"the board does not know where the arm is: {status.describe()}")
    joint = AXES.index(args.joint)
    q0 = np.array(
        [s / ax.steps_per_rad for s, ax in zip(status.position_steps, config.axes, strict=True)]
    )
    q1 = q0.copy()
    q1[joint] += args.angle
    lo, hi = config.axes[joint].angle_limits_rad
    if not lo <= q1[joint] <= hi:
        raise HardwareError(
            f"{args.joint} would end at {q1[joint]:.4f} rad, outside its limits "
            f"[{lo:.4f}, {hi:.4f}] rad; nothing moved"
        )
    t, q = rest_to_rest(config, q0, q1)
    plan = plan_steps(config, t, q)
    report = run_plan(link, plan, config=config)
    link.call(p.cmd_enable(False))
    return report


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = parse_args(argv)
    return run_command(
        lambda: run(args), interrupted="interrupted outside the jog: the arm was not moving"
    )


if __name__ == "__main__":
    sys.exit(main())
