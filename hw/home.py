"""``python -m hw.home``: find each joint's endstop switch, so the board knows where the arm is.

Each joint in turn (shoulder, then elbow) moves fast towards its switch until it trips,
backs off, comes back slowly and takes the switch's angle (its home offset) as its
position; then both joints move to their park angles. Homing moves are not collision-
checked: clear the arm's reach first. The board refuses motion until it is homed, or until
the host sets the position (``python -m hw.replay --set-start``). Ctrl-C stops both axes at
once (the stop bytes, then a STOP frame) and reads the counters back.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from hw.command import add_board_options, run_command
from hw.config import load_config
from hw.homing import home_all
from hw.session import Reset, open_session
from hw.stop import Stopped, report_stopped, stop_on_interrupt

__all__ = ["build_parser", "main", "run"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m hw.home``."""
    parser = argparse.ArgumentParser(prog="python -m hw.home", description=__doc__.split("\n")[0])
    add_board_options(parser)
    parser.add_argument("--sim", action="store_true", help="home the simulated UNO")
    parser.add_argument("--no-park", action="store_true", help="stay at the switches")
    return parser


def run(args: argparse.Namespace, *, port: str | None = None, reset: Reset | None = None) -> int:
    """Everything after parsing; ``port`` and ``reset`` as in :func:`hw.replay.run`."""
    config = load_config(args.config)
    simulate = args.sim and port is None
    with open_session(config, port=port or args.port, simulate=simulate, reset=reset) as session:
        link = session.link
        status = stop_on_interrupt(link, lambda: home_all(link, config, park=not args.no_park))
    if isinstance(status, Stopped):
        return report_stopped(status)
    print(f"homed; the arm stands at {status.position_steps} steps ({status.describe()})")
    print(
        f"the drivers go off after {config.idle_disable_ms} ms without motion, and the board "
        "then forgets the position (a joint may slip): to home and run in one go, use "
        "python -m hw.replay --home"
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    return run_command(
        lambda: run(args), interrupted="interrupted outside the homing: the arm was not moving"
    )


if __name__ == "__main__":
    sys.exit(main())
