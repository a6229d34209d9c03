"""A trajectory run on the simulated UNO, and its twin: the pin log decoded, replayed in
MuJoCo and compared with the plan (``python -m hw.twin``, ``python -m hw.replay --sim
--twin``)."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from harness.core.trajectory import Trajectory
from hw import protocol as p
from hw.config import StepperConfig
from hw.errors import HardwareError
from hw.pinlog import PinLog
from hw.plan import plan_steps
from hw.preflight import torque_limited
from hw.runner import run_plan
from hw.session import open_session
from hw.twin.compare import TwinReport, compare
from hw.twin.render import write_picture, write_video

if TYPE_CHECKING:
    from harness.sim.model import ArmModel

__all__ = ["TwinRun", "simulate", "twin_of_simulated_run"]

IDENTIFY_TIMEOUT_S = 2.0
SET_POSITION_TIMEOUT_S = 1.0


@dataclass(frozen=True)
class TwinRun:
    """A trajectory run in the simulated UNO and its twin.

    Attributes:
        report: the comparison.
        simulator_s: wall time of the simulated run, from opening the board to the last
            counter read [s].
        twin_s: wall time of decoding the pin log, the MuJoCo replays and the comparison [s].
        board_steps: the board's step counters at the end (shoulder, elbow) [micro-steps].
    """

    report: TwinReport
    simulator_s: float
    twin_s: float
    board_steps: tuple[int, int]


def simulate(
    trajectory: Trajectory,
    config: StepperConfig,
    scenario: Scenario,
    arm_model: ArmModel,
    *,
    stop_at_fraction: float | None = None,
    log_dir: Path | None = None,
    sim_speed: float = 1.0,
) -> TwinRun:
    """Run ``trajectory`` on the simulated UNO, then replay its pin log in MuJoCo.

    Args:
        trajectory: the planned trajectory (times [s], joint angles [rad]).
        config: the stepper configuration the board runs.
        scenario: the trajectory's scenario.
        arm_model: the scenario's MuJoCo model (``harness.sim.model.build_model``).
        stop_at_fraction: send an emergency stop once this fraction of the run has passed
            (the progress the runner reports, not a wall-clock sleep); None runs it all.
        log_dir: keep the simulator's pin log there (``pins.bin``); default a temporary one.
        sim_speed: the simulated board's clock against real time (see ``SimulatedUno``).
    """
    plan = plan_steps(
        config, trajectory.time_s, trajectory.q_rad, torque_limited=torque_limited(trajectory)
    )
    config = config.at_clock_speed(sim_speed)
    stop = threading.Event()

    def progress(fraction: float) -> None:
        if stop_at_fraction is not None and fraction >= stop_at_fraction:
            stop.set()

    t0 = time.perf_counter()
    with open_session(
        config,
        simulate=True,
        log_dir=log_dir,
        sim_speed=sim_speed,
        identify_timeout_s=IDENTIFY_TIMEOUT_S,
    ) as session:
        link = session.link
        link.send(p.cmd_set_position(plan.axes[0].start_steps, plan.axes[1].start_steps))
        link.flush(SET_POSITION_TIMEOUT_S)
        final = run_plan(link, plan, progress=progress, stop=stop).final
        pins = session.finish_simulation()
    t1 = time.perf_counter()
    report = compare(trajectory, plan, pins, config, scenario, arm_model)
    return TwinRun(report, t1 - t0, time.perf_counter() - t1, final.position_steps)


def twin_of_simulated_run(
    pins: PinLog,
    trajectory: Trajectory,
    trajectory_path: Path,
    config: StepperConfig,
    out_dir: Path,
    *,
    video: bool = True,
) -> TwinReport:
    """After a run on the simulated UNO (``python -m hw.replay --sim --twin``): replay its
    pin log in MuJoCo, print the report, and write the picture of both tip traces and the
    side-by-side video into ``out_dir``.

    Raises:
        HardwareError: the trajectory's scenario is missing (the twin needs its obstacles).
    """
    from harness.sim.model import build_model

    source = trajectory.scenario_file
    if source is None or not source.is_file():
        raise HardwareError(f"--twin needs the trajectory's scenario file ({source})")
    scenario = load_scenario(source)
    plan = plan_steps(
        config, trajectory.time_s, trajectory.q_rad, torque_limited=torque_limited(trajectory)
    )
    report = compare(trajectory, plan, pins, config, scenario, build_model(scenario))
    print(report.summary())
    out_dir.mkdir(parents=True, exist_ok=True)
    picture = write_picture(
        report, trajectory, scenario, out_dir / f"{trajectory_path.stem}_twin.png"
    )
    print(f"wrote {picture} (planned and executed tip traces)")
    if video:
        for line in write_video(report, trajectory, trajectory_path, out_dir):
            print(line)
    return report
