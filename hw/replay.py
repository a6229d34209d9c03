"""``python -m hw.replay TRAJECTORY.npz``: stream a planned trajectory to the Arduino arm.

Nothing is sent to a board before every check passes: the file is ours, the stepper
configuration is valid, and every sample keeps the configured angle, speed, acceleration
and step-rate limits. The board must know where the arm is (homed, or ``--set-start``: you
placed the arm at the start pose by hand) and stand at the trajectory's start, unless
``--approach`` (a joint-space move from where the board says it is, collision-checked
against the scenario before it runs) or ``--home`` (home first, then approach). With
``--sim`` the run is also checked against the simulator's pin log; ``--faults`` puts the
fault proxy between host and simulator, and ``--twin`` replays the pin log's STEP pulses
in MuJoCo against the plan (hw.twin).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from harness.core.errors import HarnessError
from harness.core.kinematics import Arm
from harness.core.trajectory import Trajectory, load_trajectory
from hw import protocol as p
from hw.config import DEFAULT_CONFIG, StepperConfig, load_config
from hw.errors import HardwareError, PortError
from hw.link import Link, Status
from hw.plan import StepPlan, plan_steps, rest_to_rest
from hw.runner import RunReport, commanded_steps, configure_board, run_plan

__all__ = ["approach_trajectory", "find_board", "main", "open_board"]

# USB vendor ids of UNOs and their clones: Arduino, Arduino.org, WCH CH340, FTDI.
BOARD_VIDS = {0x2341, 0x2A03, 0x1A86, 0x0403}
BOOT_WAIT_S = 2.5
SIM_BOOT_WAIT_S = 0.5  # a simulated board boots at once; its BOOT frame may be lost


def find_board() -> str:
    """The serial port of the one board plugged in.

    Raises:
        PortError: none or several found; the message lists the ports seen and the options.
    """
    from serial.tools import list_ports

    ports = list(list_ports.comports())
    boards = [port.device for port in ports if port.vid in BOARD_VIDS]
    if len(boards) == 1:
        return boards[0]
    seen = ", ".join(f"{port.device} ({port.description})" for port in ports) or "none"
    what = "no Arduino board found" if not boards else f"several boards found: {', '.join(boards)}"
    raise PortError(
        f"{what}; serial ports seen: {seen}. Use --port PORT to choose one, --sim to run "
        "against the simulated UNO, or --dry-run to see the plan without a board."
    )


def open_board(port: str, baud: int, reset: Callable[[], None] | None = None):  # type: ignore[no-untyped-def]
    """Open a board's port and let it boot.

    Opening the port pulls the UNO's DTR line, which resets it: the firmware then announces
    itself with a BOOT frame. This is the one place that knows that quirk. A simulated board
    is reset through ``reset`` instead; a board that does not reset sends nothing, and the
    wait ends after BOOT_WAIT_S.

    Raises:
        PortError: the port does not exist or is busy.
    """
    import serial

    try:
        # exclusive: a port another program holds is refused instead of shared.
        stream = serial.Serial(port, baud, timeout=0, write_timeout=2, exclusive=True)
    except serial.SerialException as e:
        busy = "lock" in str(e).lower() or "busy" in str(e).lower()
        what = "is busy (another program holds it)" if busy else "cannot be opened"
        raise PortError(f"{port} {what}: {e}") from None
    if reset is not None:
        stream.reset_input_buffer()
        reset()
    # An UNO's bootloader listens for about a second after the reset before the sketch runs.
    deadline = time.monotonic() + (SIM_BOOT_WAIT_S if reset is not None else BOOT_WAIT_S)
    parser = p.FrameParser()
    while time.monotonic() < deadline:
        data = stream.read(stream.in_waiting or 1)
        if any(f.payload[:1] == bytes([p.Rsp.BOOT]) for f in parser.feed(data)):
            break
        if not data:
            time.sleep(0.01)
    return stream


def approach_trajectory(
    trajectory: Trajectory, config: StepperConfig, current_steps: tuple[int, int]
) -> Trajectory:
    """A rest-to-rest joint-space move from the board's position to the trajectory's start.

    Each joint follows a smooth cubic profile at 40% of its configured speed and
    acceleration. The move is checked against the scenario's obstacles with the geometric
    analysis before it is returned.

    Raises:
        HardwareError: the move would hit an obstacle or leave the joint limits.
    """
    from harness.core.certificate import certify_joint_path
    from harness.core.kinematics import forward_kinematics
    from harness.core.scenario_file import load_scenario

    q0 = np.array([s / ax.steps_per_rad for s, ax in zip(current_steps, config.axes, strict=True)])
    t, q = rest_to_rest(config, q0, trajectory.q_rad[0])
    source = trajectory.scenario_file
    if source is None or not source.is_file():
        raise HardwareError("cannot check the approach move: the trajectory's scenario is missing")
    scenario = load_scenario(source)
    cert = certify_joint_path(scenario.arm, scenario.obstacles, q)
    if not cert.ok:
        i = cert.first_bad_segment
        raise HardwareError(
            f"the approach move is not clear at {t[i]:.2f} s ({cert.reason}); move the arm "
            "near the start by hand and use --set-start"
        )
    _, tip = forward_kinematics(scenario.arm, q)
    return Trajectory(t, q, tip, {"planner": "approach"}, source)


#: Timing error of a STEP pulse allowed on top of one micro-step [s] (the simulator measures
#: about 12 us; the firmware's limit is 20 us).
STEP_TIMING_ERROR_S = 20e-6


def execution_margin_cm(arm: Arm, config: StepperConfig) -> float:
    """How far [cm] any point of the arm may stray from the plan when the steppers run it.

    Each joint stands within half a micro-step of its planned angle (``hw.plan`` steps where
    the planned angle crosses a half-step), plus its peak speed times the pulse timing
    error; the displacement bound of :mod:`harness.core.certificate` turns that into a distance.
    A trajectory that keeps less clearance than this could touch an obstacle on the real arm
    even though its plan does not.
    """
    from harness.core.certificate import link_displacement_bound

    dq = np.array(
        [
            0.5 / abs(ax.steps_per_rad) + ax.max_velocity_rad_s * STEP_TIMING_ERROR_S
            for ax in config.axes
        ]
    )
    link1, link2 = link_displacement_bound(arm, dq)
    return float(max(link1, link2))


def check_collision_free(
    trajectory: Trajectory,
    *,
    allow_unchecked: bool,
    path: Path | None = None,
    config: StepperConfig | None = None,
) -> str:
    """Certify the motion of the trajectory against its scenario: samples and between them.

    Returns a line saying what was checked. Planned trajectories were certified when
    planned; this repeats it, so that a file from elsewhere (or a scenario edited since)
    cannot move the arm unchecked.

    Raises:
        HardwareError: the motion touches an obstacle or breaks the scenario's joint limits,
            or the scenario file is missing and ``allow_unchecked`` is not set.
        TrajectoryFileError: the scenario named by the file is invalid or changed since.
    """
    from harness.core.certificate import certify_joint_path
    from harness.core.trajectory import trajectory_scenario

    source = trajectory.scenario_file
    if source is None or not source.is_file():
        if not allow_unchecked:
            raise HardwareError(
                f"the trajectory's scenario file ({source}) is missing, so its path cannot be "
                "collision-checked; give --unchecked to run it anyway"
            )
        return "NOT collision-checked (scenario missing, --unchecked given)"
    scenario = trajectory_scenario(path if path is not None else Path("<trajectory>"), trajectory)
    cert = certify_joint_path(scenario.arm, scenario.obstacles, trajectory.q_rad)
    if not cert.ok:
        i = cert.first_bad_segment
        raise HardwareError(
            f"the motion at t = {trajectory.time_s[i]:.3f} s is not clear of {source.name}: "
            f"{cert.reason}; refusing"
        )
    if not scenario.obstacles:
        return f"collision-checked against {source.name} (no obstacles)"
    if config is not None:
        margin = execution_margin_cm(scenario.arm, config)
        if cert.min_clearance_cm < margin:
            raise HardwareError(
                f"the trajectory keeps only {cert.min_clearance_cm:.3f} cm from the obstacles "
                f"of {source.name}, but on the steppers the arm may stray up to {margin:.3f} cm "
                "from its plan (half a micro-step per joint plus the pulse timing), so it could "
                f"touch; plan it with [task] min_clearance_cm >= {margin:.2f}; refusing"
            )
    return (
        f"collision-checked against {source.name}, between samples too: min clearance "
        f"{cert.min_clearance_cm:.3f} cm"
    )


def _progress_bar(fraction: float) -> None:
    width = 30
    filled = int(width * fraction)
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {100 * fraction:5.1f} %")
    sys.stderr.flush()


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
    parser.add_argument("--config", default=str(DEFAULT_CONFIG), help="stepper configuration TOML")
    parser.add_argument("--port", help="serial port (default: find the board)")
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


def run(
    args: argparse.Namespace,
    *,
    port: str | None = None,
    reset: Callable[[], None] | None = None,
) -> int:
    """Everything after parsing; ``port`` overrides the search (tests pass a simulator's or a
    proxy's pty) and ``reset`` resets that board as opening a real UNO's port does."""
    trajectory = load_trajectory(args.trajectory)
    config = load_config(args.config)
    checked = check_collision_free(
        trajectory, allow_unchecked=args.unchecked, path=Path(args.trajectory), config=config
    )
    plan = plan_steps(config, trajectory.time_s, trajectory.q_rad)
    print(
        f"{args.trajectory}: {trajectory.meta.get('scenario', '?')} / "
        f"{trajectory.meta.get('planner', '?')}, {checked}"
    )
    print(plan.summary())
    if args.dry_run:
        return 0
    twin = getattr(args, "twin", False)
    if twin and not (args.sim and port is None):
        raise HardwareError("--twin needs --sim: it replays the simulated board's pin log")
    twin_sim = None
    show = not args.quiet and sys.stderr.isatty()
    if args.faults and not args.sim:
        raise HardwareError("--faults needs --sim: faults are injected between host and simulator")
    if not 0.0 <= args.faults < 0.5:
        raise HardwareError(f"--faults must be a share of bytes in [0, 0.5) (got {args.faults})")
    sim = None
    approach_net: tuple[int, ...] = (0, 0)
    with ExitStack() as stack:
        if args.sim and port is None:
            from hw.sim import SimulatedUno

            sim = stack.enter_context(SimulatedUno(config=config))
            port, reset = sim.port, sim.reset
            twin_sim = sim if twin else None
            print(f"simulated UNO on {port} (pid {sim.pid})")
            if args.faults:
                from hw.faultproxy import FaultyProxy

                proxy = FaultyProxy(sim.port, rate=args.faults, seed=1)
                stack.callback(proxy.close)
                port = proxy.port
                print(f"fault proxy: {100 * args.faults:g}% of the bytes both ways on {port}")
        elif port is None:
            port = args.port or find_board()
        stream = open_board(port, config.baud, reset)
        stack.callback(stream.close)
        link = Link(stream)
        info = link.identify(timeout_s=3.0)
        print(f"board: planar2r firmware {info.firmware_version}, protocol {info.protocol_version}")
        configure_board(link, config)
        if args.home:
            from hw.home import home_all

            home_all(link, config)
            args.approach = True
        status = link.status()
        start = (plan.axes[0].start_steps, plan.axes[1].start_steps)
        if status.state in ("running", "homing"):
            raise HardwareError(f"the board is {status.state}; wait or power-cycle it")
        if args.set_start or (args.sim and not args.approach):
            link.call(p.cmd_set_position(*start))
        elif not status.position_known:
            raise HardwareError(
                f"the board does not know where the arm is ({status.describe()}): home it "
                "with python -m hw.home, or place the arm at the start pose by hand and use "
                "--set-start"
            )
        elif status.position_steps != start:
            if not args.approach:
                raise HardwareError(
                    f"the board stands at {status.position_steps} steps, the trajectory starts at "
                    f"{start}: use --approach for a collision-checked move there, or place the "
                    "arm at the start pose by hand and use --set-start"
                )
            move = approach_trajectory(trajectory, config, status.position_steps)
            approach = plan_steps(config, move.time_s, move.q_rad)
            print(f"approach: {approach.summary().splitlines()[0]}, collision-checked")
            report = _execute(link, approach, "approach", show, config)
            approach_net = tuple(ax.end_steps - ax.start_steps for ax in approach.axes)
            if not report.exact or report.stopped:
                raise HardwareError(f"the approach move ended at {report.final.position_steps}")
        try:
            try:
                report = _execute(link, plan, "trajectory", show, config)
            finally:
                # Drivers off after the run, whatever happened (the board also does it when
                # idle).
                with contextlib.suppress(HarnessError):
                    link.call(p.cmd_enable(False))
        except HardwareError:
            if twin_sim is not None:  # show where the arm stopped, then say why
                stream.close()
                _twin(twin_sim, trajectory, config, args)
            raise
        pin_steps = None
        if sim is not None:
            # The simulator's own record of the pulses, not the firmware's counters.
            stream.close()
            sim.close()
            pins = sim.pins()
            pin_steps = tuple(pins.net_steps(a) for a in (0, 1))
        twin_ok = _twin(twin_sim, trajectory, config, args) if twin_sim is not None else True
    counted = report.final.position_steps
    print(
        f"commanded end {report.expected_steps} steps, board counted {counted} "
        f"({report.resends} frames resent)"
    )
    if report.stopped:
        print("stopped on request: both axes halted, queue flushed, drivers disabled")
        return 130
    if pin_steps is not None:
        commanded = tuple(
            ax.end_steps - ax.start_steps + a for ax, a in zip(plan.axes, approach_net, strict=True)
        )
        if args.home:  # homing set the counters to the simulated arm's own position
            commanded = report.final.position_steps
        print(f"simulator pin log: net STEP pulses {pin_steps}, commanded {commanded}")
        if pin_steps != commanded:
            print("MISMATCH between commanded steps and the pin log", file=sys.stderr)
            return 1
    if not report.exact:
        print("MISMATCH between commanded and counted steps", file=sys.stderr)
        return 1
    print("step counts exact")
    return 0 if twin_ok else 1


def _twin(sim: object, trajectory: Trajectory, config: StepperConfig, args) -> bool:  # type: ignore[no-untyped-def]
    from pathlib import Path

    from hw.twin import twin_of_simulated_run

    path = Path(args.trajectory)
    out = Path(args.twin_out) if args.twin_out else path.parent
    return twin_of_simulated_run(sim, trajectory, path, config, out).consistent


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except (HarnessError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"error: {e.filename or args.trajectory}: {e.strerror or e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted before the run started: nothing moved", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
