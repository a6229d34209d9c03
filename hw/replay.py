"""``python -m hw.replay TRAJECTORY.npz``: stream a planned trajectory to the Arduino arm.

Nothing is sent to a board before every check passes: the file is ours, the stepper
configuration is valid, every sample keeps the configured angle, speed, acceleration
and step-rate limits, and every sample's required torque keeps the hardware record's safety
factor below its motor's pull-out torque at that moment's step rate (printed per joint, also
with ``--dry-run``). The board must know where the arm is (homed, or ``--set-start``: you
placed the arm at the start pose by hand) and stand at the trajectory's start, unless
``--approach`` (a joint-space move from where the board says it is, collision-checked
against the scenario before it runs) or ``--home`` (home first, then approach). With
``--sim`` the run is also checked against the simulator's pin log; ``--faults`` makes the
simulated line corrupt, drop and duplicate bytes, and ``--twin`` replays the pin log's STEP pulses
in MuJoCo against the plan (hw.twin).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from harness.core.errors import HarnessError
from harness.core.trajectory import Trajectory, load_trajectory
from hw import protocol as p
from hw.command import add_board_options, run_command
from hw.config import StepperConfig, load_config
from hw.errors import HardwareError
from hw.homing import home_all
from hw.link import Link, Status
from hw.pinlog import PinLog
from hw.plan import StepPlan, plan_steps
from hw.preflight import (
    StartAction,
    approach_trajectory,
    check_collision_free,
    check_run_options,
    check_steps,
    check_torque,
    check_units,
    scenario_of,
    start_action,
    torque_limited,
)
from hw.runner import RunReport, commanded_steps, run_plan
from hw.session import Reset, Session, open_session
from hw.stop import Stopped, report_stopped, stop_on_interrupt

__all__ = ["build_parser", "main", "run"]


def _live_view(plan: StepPlan) -> Callable[[float, Status], None]:
    """A status line: commanded against reported position of both joints, in steps."""

    def show(elapsed_s: float, status: Status) -> None:
        parts = []
        for ax, reported in zip(plan.axes, status.position_steps, strict=True):
            commanded = commanded_steps(ax, elapsed_s)
            parts.append(
                f"{ax.config.name} {commanded:+6d} cmd {reported:+6d} board "
                f"({reported - commanded:+d})"
            )
        sys.stderr.write(f"\r{elapsed_s:6.2f} s  " + "  ".join(parts) + "   ")
        sys.stderr.flush()

    return show


def _execute(
    link: Link, plan: StepPlan, label: str, show: bool, config: StepperConfig | None = None
) -> RunReport:
    stop, done = threading.Event(), threading.Event()
    result: dict[str, object] = {}

    def work() -> None:
        try:
            result["report"] = run_plan(
                link, plan, live=_live_view(plan) if show else None, stop=stop, config=config
            )
        except BaseException as e:  # handed to the main thread
            result["error"] = e
        finally:
            done.set()

    # The run goes on in a thread so that Ctrl-C reaches this one; waiting on an Event, not
    # on Thread.join, which a KeyboardInterrupt can leave reporting a live thread as dead.
    threading.Thread(target=work, name=f"run {label}", daemon=True).start()
    deadline = None
    while not done.is_set():
        try:
            done.wait(0.1)
        except KeyboardInterrupt:
            stop.set()  # the worker sends STOP and reads the counters back
            deadline = deadline or time.monotonic() + 10.0
        if deadline and time.monotonic() > deadline:
            raise HardwareError("a stop was requested but the board did not confirm it")
    if show:
        sys.stderr.write("\n")
    if "error" in result:
        raise result["error"]  # type: ignore[misc]
    return result["report"]  # type: ignore[return-value]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m hw.replay``."""
    parser = argparse.ArgumentParser(
        prog="python -m hw.replay", description="Stream a planar2r trajectory to the Arduino arm."
    )
    parser.add_argument("trajectory", help="trajectory .npz written by `python -m harness`")
    add_board_options(parser)
    parser.add_argument("--dry-run", action="store_true", help="print the plan; no port")
    parser.add_argument(
        "--sim",
        action="store_true",
        help="run against the simulated UNO (its counters are set to the start)",
    )
    start = parser.add_mutually_exclusive_group()
    start.add_argument(
        "--set-start",
        action="store_true",
        help="declare that the arm stands at the trajectory's start pose",
    )
    start.add_argument(
        "--approach",
        action="store_true",
        help="first move to the start along a collision-checked joint path",
    )
    parser.add_argument(
        "--home",
        action="store_true",
        help="home the arm first in this connection (opening an UNO's port resets it, and "
        "with it the homing), then --approach",
    )
    parser.add_argument(
        "--unchecked",
        action="store_true",
        help="run even when the trajectory's scenario is missing and it cannot be checked",
    )
    parser.add_argument(
        "--faults",
        type=float,
        default=0.0,
        metavar="RATE",
        help="with --sim: corrupt, drop and duplicate this share of the bytes both ways",
    )
    parser.add_argument(
        "--sim-speed",
        type=float,
        default=1.0,
        metavar="X",
        help="with --sim: run the simulated board's clock X times as fast as real time "
        "(at most 4; the board's watchdog and the host's time-outs then have 1/X of their "
        "real margin)",
    )
    parser.add_argument("--quiet", action="store_true", help="no live position display")
    parser.add_argument(
        "--twin",
        action="store_true",
        help="with --sim: replay the simulator's STEP pulses in MuJoCo and compare with the plan",
    )
    parser.add_argument(
        "--twin-out", help="folder for the twin's picture and video (default: the trajectory's)"
    )
    return parser


def run(args: argparse.Namespace, *, port: str | None = None, reset: Reset | None = None) -> int:
    """Everything after parsing; ``port`` overrides the search (tests pass a simulator's
    pty) and ``reset`` resets that board as opening a real UNO's port does."""
    trajectory, config, plan = _checked_plan(args)
    if args.dry_run:
        return 0
    simulated_here = args.sim and port is None
    if simulated_here:
        config = config.at_clock_speed(args.sim_speed)
    check_run_options(
        sim=args.sim,
        simulated_here=simulated_here,
        twin=args.twin,
        faults=args.faults,
        sim_speed=args.sim_speed,
    )
    show = not args.quiet and sys.stderr.isatty()
    with open_session(
        config,
        port=port or args.port,
        simulate=simulated_here,
        reset=reset,
        faults=args.faults,
        sim_speed=args.sim_speed,
        say=print,
    ) as session:
        # A Ctrl-C during the homing, or between the steps, stops both axes too (one during
        # a run is handled by the run itself, see _execute).
        outcome = stop_on_interrupt(
            session.link, lambda: _in_session(session, trajectory, config, plan, args, show)
        )
    if isinstance(outcome, Stopped):
        return report_stopped(outcome)
    report, pins, approach_net, twin_ok = outcome
    code = _verdict(report, plan, pins, approach_net, homed=args.home)
    return 1 if code == 0 and not twin_ok else code


def _in_session(
    session: Session,
    trajectory: Trajectory,
    config: StepperConfig,
    plan: StepPlan,
    args: argparse.Namespace,
    show: bool,
) -> tuple[RunReport, PinLog | None, tuple[int, int], bool] | Stopped:
    """Home (``--home``), go to the start, run, and (``--sim``) read the pin log; returns
    the run's report, the pin log, the approach's net steps and the twin's verdict, or how
    a stop on request during the approach ended."""
    approach = args.approach or args.home
    if args.home:
        home_all(session.link, config)
    approach_net = _go_to_start(
        session.link,
        trajectory,
        config,
        plan,
        show,
        set_start=args.set_start or (args.sim and not approach),
        approach=approach,
    )
    if isinstance(approach_net, Stopped):
        return approach_net
    report = _run_trajectory(session, trajectory, config, plan, args, show)
    pins = session.finish_simulation() if session.simulator is not None else None
    twin_ok = _twin(pins, trajectory, config, args) if args.twin and pins is not None else True
    return report, pins, approach_net, twin_ok


def _checked_plan(args: argparse.Namespace) -> tuple[Trajectory, StepperConfig, StepPlan]:
    """Read the trajectory and the configuration, check the units, certify the motion, plan
    every step (each sample checked against the limits) and print what was checked and
    planned. Every refusal names the trajectory file.

    Raises:
        TrajectoryFileError, ConfigError: a file, or a field in it, is invalid.
        HardwareError: the motion is not clear, or breaks a limit (the message starts with
            the trajectory file).
    """
    path = Path(args.trajectory)
    trajectory = load_trajectory(path)
    config = load_config(args.config)
    check_units(trajectory, path)
    try:
        checked = check_collision_free(
            trajectory, allow_unchecked=args.unchecked, path=path, config=config
        )
        by_torque = torque_limited(trajectory)
        plan = plan_steps(config, trajectory.time_s, trajectory.q_rad, torque_limited=by_torque)
        scenario = scenario_of(trajectory)
        torque = check_torque(trajectory, config, arm=scenario.arm if scenario else None)
        steps = check_steps(config, plan, scenario)
    except HardwareError as e:  # a TrajectoryFileError names its file already
        raise type(e)(f"{path}: {e}") from None
    print(
        f"{args.trajectory}: {trajectory.meta.get('scenario', '?')} / "
        f"{trajectory.meta.get('planner', '?')}, {checked}"
    )
    print(plan.summary())
    if by_torque:
        print(
            "timed by the torque law: its accelerations are held to the torque check below, "
            "not to the configuration's acceleration limits"
        )
    print(torque.summary())
    if steps is None:
        print("stepper physics: not run (no scenario, so no model of the arm)")
    else:
        print(steps.summary().strip())
    return trajectory, config, plan


def _go_to_start(
    link: Link,
    trajectory: Trajectory,
    config: StepperConfig,
    plan: StepPlan,
    show: bool,
    *,
    set_start: bool,
    approach: bool,
) -> tuple[int, int] | Stopped:
    """Bring the board to the trajectory's start (see :func:`hw.preflight.start_action`);
    returns the net steps of the approach move made, (0, 0) without one [micro-steps], or
    how a stop on request (Ctrl-C) ended it."""
    status = link.status()
    start = (plan.axes[0].start_steps, plan.axes[1].start_steps)
    action = start_action(status, start, set_start=set_start, approach=approach)
    if action is StartAction.SET:
        link.call(p.cmd_set_position(*start))
    if action is not StartAction.APPROACH:
        return (0, 0)
    # The drivers can be on (after a homing): the board's watchdog must not stop them while
    # the approach is planned.
    with link.kept_alive():
        move = approach_trajectory(trajectory, config, status.position_steps)
        approach_plan = plan_steps(config, move.time_s, move.q_rad)
        approach_torque = check_torque(move, config)
    print(
        f"approach: {approach_plan.summary().splitlines()[0]}, collision-checked, torque "
        f"margin {approach_torque.margin:.2f}"
    )
    report = _execute(link, approach_plan, "approach", show, config)
    if report.stopped:
        return Stopped(report.final)
    if not report.exact:
        raise HardwareError(f"the approach move ended at {report.final.position_steps}")
    shoulder, elbow = (ax.end_steps - ax.start_steps for ax in approach_plan.axes)
    return shoulder, elbow


def _run_trajectory(
    session: Session,
    trajectory: Trajectory,
    config: StepperConfig,
    plan: StepPlan,
    args: argparse.Namespace,
    show: bool,
) -> RunReport:
    """Run the plan, then switch the drivers off whatever happened (the board also does it
    when idle). A run that fails with ``--twin`` shows the twin of where the arm stopped
    before the error is raised."""
    link = session.link
    try:
        try:
            return _execute(link, plan, "trajectory", show, config)
        finally:
            with contextlib.suppress(HarnessError):
                link.call(p.cmd_enable(False))
    except HardwareError:
        if args.twin and session.simulator is not None:
            _twin(session.finish_simulation(), trajectory, config, args)
        raise


def _verdict(
    report: RunReport,
    plan: StepPlan,
    pins: PinLog | None,
    approach_net: tuple[int, int],
    *,
    homed: bool,
) -> int:
    """Print how the run ended against what was commanded; returns the exit status.

    With the simulator's pin log, its STEP pulses (not only the firmware's counters) must
    add up to the commanded motion: the approach move's and the trajectory's.
    """
    counted = report.final.position_steps
    print(
        f"commanded end {report.expected_steps} steps, board counted {counted} "
        f"({report.resends} frames resent)"
    )
    if report.stopped:
        print("stopped on request: both axes halted, queue flushed, drivers disabled")
        return 130
    if pins is not None:
        pin_steps = (pins.net_steps(0), pins.net_steps(1))
        commanded = tuple(
            ax.end_steps - ax.start_steps + a for ax, a in zip(plan.axes, approach_net, strict=True)
        )
        if homed:  # homing set the counters to the simulated arm's own position
            commanded = report.final.position_steps
        print(f"simulator pin log: net STEP pulses {pin_steps}, commanded {commanded}")
        if pin_steps != commanded:
            print("MISMATCH between commanded steps and the pin log", file=sys.stderr)
            return 1
    if not report.exact:
        print("MISMATCH between commanded and counted steps", file=sys.stderr)
        return 1
    print("step counts exact")
    return 0


def _twin(
    pins: PinLog, trajectory: Trajectory, config: StepperConfig, args: argparse.Namespace
) -> bool:
    """The twin of the simulated run (``--twin``): whether it is consistent with the plan."""
    from hw.twin.simulate import twin_of_simulated_run  # MuJoCo: only when asked

    path = Path(args.trajectory)
    out = Path(args.twin_out) if args.twin_out else path.parent
    return twin_of_simulated_run(pins, trajectory, path, config, out).consistent


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    return run_command(
        lambda: run(args),
        interrupted="interrupted before the run started: nothing moved",
        file=args.trajectory,
    )


if __name__ == "__main__":
    sys.exit(main())
