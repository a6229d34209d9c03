"""The digital twin: the firmware's own STEP pulses, from the simulator's pin log, move the
MuJoCo arm, and the executed motion is compared with the plan.

The pin log gives every STEP edge with its DIR level and cycle count; through the stepper
configuration that is a joint angle per axis that changes by one micro-step at each edge
and holds between edges. The arm takes exactly the poses after each edge, so posing
MuJoCo's model at every one of them covers the whole executed motion. Between two poses no
point of the arm moves farther than L = (l1 + l2)|dq1| + l2|dq2|, and a clearance changes no
faster than the points move, so along that move it stays above (c_a + c_b - L) / 2 for the
clearances c_a, c_b of the two poses: that bound, over every move, says the motion between
poses is clear too.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from harness.core.kinematics import forward_kinematics
from harness.core.scenario import Scenario
from harness.core.trajectory import Trajectory
from harness.sim.replay import KinematicReport, kinematic_replay
from hw.config import StepperConfig
from hw.plan import TICK_HZ, StepPlan
from hw.sim import PinLog

__all__ = [
    "ExecutedMotion",
    "TwinReport",
    "compare",
    "executed_motion",
    "micro_step_sweep_cm",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class ExecutedMotion:
    """The joint motion the motors made, decoded from the pin log.

    Attributes:
        time_s: instants at which the pose changed, from the run's start, shape (E,) [s];
            the first entry is 0 (the start pose).
        steps: motor positions from that instant on, shape (E, 2) [micro-steps].
        q_rad: joint angles from that instant on, shape (E, 2) [rad].
        offset_us: pin-log time of the run's start [us of simulated time].
    """

    time_s: FloatArray
    steps: IntArray
    q_rad: FloatArray
    offset_us: float

    def at(self, t_s: FloatArray) -> FloatArray:
        """Joint angles at times ``t_s`` (the pose holds between edges), shape (T, 2) [rad]."""
        k = np.searchsorted(self.time_s, np.asarray(t_s, dtype=float), side="right") - 1
        return self.q_rad[np.clip(k, 0, None)]

    def steps_at(self, t_s: FloatArray) -> IntArray:
        """Motor positions at times ``t_s``, shape (T, 2) [micro-steps]."""
        k = np.searchsorted(self.time_s, np.asarray(t_s, dtype=float), side="right") - 1
        return self.steps[np.clip(k, 0, None)]


def _last_run(pins: PinLog) -> tuple[tuple[FloatArray, FloatArray], tuple[IntArray, IntArray]]:
    """STEP edges after the last reset (a flash or a port open resets the board)."""
    since = pins.resets.max() if pins.resets.size else -np.inf
    keep = [pins.step_us[a] > since for a in (0, 1)]
    times = (pins.step_us[0][keep[0]], pins.step_us[1][keep[1]])
    dirs = (pins.step_dirs[0][keep[0]], pins.step_dirs[1][keep[1]])
    return times, dirs


def executed_motion(
    pins: PinLog,
    config: StepperConfig,
    start_steps: tuple[int, int],
    *,
    offset_us: float,
) -> ExecutedMotion:
    """Turn the pin log into joint angles over time.

    Args:
        pins: the simulator's pin log.
        config: the stepper configuration the board runs (steps per radian, inversion).
        start_steps: motor positions before the first edge [micro-steps].
        offset_us: pin-log time of the run's start [us]; :func:`run_start_us` estimates it.
    """
    times, dirs = _last_run(pins)
    t_all = np.concatenate([times[0], times[1]])
    axis = np.concatenate([np.zeros(times[0].size, int), np.ones(times[1].size, int)])
    d_all = np.concatenate([dirs[0], dirs[1]])
    order = np.argsort(t_all, kind="stable")
    delta = np.zeros((order.size, 2), dtype=np.int64)
    delta[np.arange(order.size), axis[order]] = d_all[order]
    steps = np.vstack([np.asarray(start_steps, dtype=np.int64), delta]).cumsum(axis=0)
    time_s = np.concatenate([[0.0], (t_all[order] - offset_us) * 1e-6])
    # Edges at one instant (both axes) leave one pose: keep the last row of each instant.
    last = np.append(np.diff(time_s) > 0, True)
    last[0] = True
    time_s, steps = time_s[last], steps[last]
    per_rad = np.array([ax.steps_per_rad for ax in config.axes])
    return ExecutedMotion(time_s, steps, steps / per_rad, offset_us)


def run_start_us(plan: StepPlan, pins: PinLog) -> float:
    """Pin-log time of the run's start: the first logged edge less its planned time, on the
    axis whose first step is planned earliest (as ``hw.stress.timing_errors_us`` aligns)."""
    times, _ = _last_run(pins)
    axes = [a for a in (0, 1) if plan.axes[a].step_ticks.size and times[a].size]
    if not axes:
        return float(pins.resets.max()) if pins.resets.size else 0.0
    a = min(axes, key=lambda k: int(plan.axes[k].step_ticks[0]))
    return float(times[a][0] - plan.axes[a].step_ticks[0] / (TICK_HZ / 1e6))


def micro_step_sweep_cm(scenario: Scenario, config: StepperConfig) -> float:
    """Farthest any point of the arm moves between two consecutive executed poses [cm]:
    one micro-step of the shoulder (radius l1 + l2) and of the elbow (radius l2) together."""
    l1, l2 = scenario.arm.link_lengths
    d1, d2 = (1.0 / abs(ax.steps_per_rad) for ax in config.axes)
    return float((l1 + l2) * d1 + l2 * d2)


@dataclass(frozen=True)
class TwinReport:
    """The executed motion against the plan, for one trajectory.

    Attributes:
        label: what ran (scenario / planner).
        motion: the executed motion.
        max_joint_difference_rad: largest |planned - executed| per joint, over every planned
            sample and every executed edge up to the end of the run, shape (2,) [rad].
        max_tip_difference_cm: largest planned-vs-executed tip distance there [cm].
        max_lag_s: largest |logged - planned| time of a STEP edge [s].
        joint_bound_rad: what the difference may be: one micro-step plus the peak joint speed
            times ``max_lag_s``, shape (2,) [rad].
        executed: MuJoCo and the geometric analysis at every executed pose.
        planned: the same at every planned sample.
        min_clearance_cm: smallest geometric clearance over the executed poses [cm] (inf
            without obstacles).
        min_between_cm: smallest lower bound of the clearance along the moves between
            consecutive poses (see the module docstring) [cm].
        sweep_cm: farthest a point of the arm moves between two executed poses [cm].
        complete: the run reached the planned end on both axes.
        stopped_q_rad: the final pose (where the arm stopped), shape (2,) [rad].
        stopped_clearance_cm: geometric clearance of that pose [cm].
    """

    label: str
    motion: ExecutedMotion
    max_joint_difference_rad: FloatArray
    max_tip_difference_cm: float
    max_lag_s: float
    joint_bound_rad: FloatArray
    executed: KinematicReport
    planned: KinematicReport
    min_clearance_cm: float
    min_between_cm: float
    sweep_cm: float
    complete: bool
    stopped_q_rad: FloatArray
    stopped_clearance_cm: float

    @property
    def within_bound(self) -> bool:
        """The executed joints stay within a micro-step plus the timing error of the plan."""
        return bool(np.all(self.max_joint_difference_rad <= self.joint_bound_rad))

    @property
    def plan_collision_free(self) -> bool:
        """Neither MuJoCo nor the geometric analysis finds a contact on the plan."""
        return not (
            self.planned.mujoco_contact_samples.size or self.planned.geometric_contact_samples.size
        )

    @property
    def executed_collision_free(self) -> bool:
        """No contact at any executed pose, by either side, and the clearance exceeds the
        bound between poses is positive (so the motion between them is clear too)."""
        contacts = (
            self.executed.mujoco_contact_samples.size
            or self.executed.geometric_contact_samples.size
        )
        return not contacts and self.min_clearance_cm > 0 and self.min_between_cm > 0

    @property
    def consistent(self) -> bool:
        """Executed motion collision-free wherever the plan is, and within the bound."""
        return self.within_bound and (self.executed_collision_free or not self.plan_collision_free)

    def summary(self) -> str:
        """A few lines for a person."""
        dq = self.max_joint_difference_rad
        bound = self.joint_bound_rad
        lines = [
            f"twin {self.label}: {self.motion.time_s.size} executed poses over "
            f"{self.motion.time_s[-1]:.3f} s",
            f"  largest planned-vs-executed difference: tip {self.max_tip_difference_cm:.4f} cm, "
            f"joints {dq[0]:.2e} / {dq[1]:.2e} rad (bound {bound[0]:.2e} / {bound[1]:.2e}: "
            f"one micro-step + timing), largest time lag {self.max_lag_s * 1e6:.1f} us",
            f"  contacts MuJoCo / geometric: executed {self.executed.mujoco_contact_samples.size}"
            f" / {self.executed.geometric_contact_samples.size} of {self.motion.time_s.size} "
            f"poses, planned {self.planned.mujoco_contact_samples.size} / "
            f"{self.planned.geometric_contact_samples.size}; MuJoCo vs geometric disagreements "
            f"{self.executed.disagreements.size}",
            f"  min clearance of the executed poses {self.min_clearance_cm:.3f} cm, between "
            f"poses at least {self.min_between_cm:.3f} cm (moves of up to {self.sweep_cm:.3f} "
            "cm): " + ("collision-free" if self.executed_collision_free else "NOT collision-free"),
        ]
        if not self.complete:
            q = self.stopped_q_rad
            free = "collision-free" if self.stopped_clearance_cm > 0 else "IN CONTACT"
            lines.append(
                f"  run cut short: the arm stopped at t = {self.motion.time_s[-1]:.3f} s, "
                f"q = ({q[0]:.4f}, {q[1]:.4f}) rad, clearance {self.stopped_clearance_cm:.3f} cm,"
                f" {free}"
            )
        lines.append(
            "  consistent with the plan" if self.consistent else "  NOT consistent with the plan"
        )
        return "\n".join(lines)


def _min_clearance(report: KinematicReport) -> FloatArray:
    c = report.geometric_clearance_cm
    if c.size == 0:
        return np.full(c.shape[0], np.inf)
    return c.min(axis=(1, 2))


def compare(
    trajectory: Trajectory,
    plan: StepPlan,
    pins: PinLog,
    config: StepperConfig,
    scenario: Scenario,
    arm_model: object,
) -> TwinReport:
    """Decode the pin log, replay it in MuJoCo and compare it with the planned trajectory.

    Args:
        trajectory: the planned trajectory (times [s], joint angles [rad]).
        plan: its step plan (the start positions and the planned STEP times).
        pins: the simulator's pin log of the run.
        config: the stepper configuration.
        scenario: the trajectory's scenario (obstacles, the arm).
        arm_model: the scenario's MuJoCo model (``harness.sim.model.build_model``).
    """
    start = (plan.axes[0].start_steps, plan.axes[1].start_steps)
    motion = executed_motion(pins, config, start, offset_us=run_start_us(plan, pins))
    end_steps = (plan.axes[0].end_steps, plan.axes[1].end_steps)
    complete = tuple(int(s) for s in motion.steps[-1]) == end_steps
    # Compare up to where the run went: all of it, or up to its last edge if cut short.
    t_end = trajectory.time_s[-1] if complete else motion.time_s[-1]
    t = np.union1d(trajectory.time_s[trajectory.time_s <= t_end], motion.time_s)
    t = t[t <= t_end]
    q_plan = np.column_stack(
        [np.interp(t, trajectory.time_s, trajectory.q_rad[:, j]) for j in (0, 1)]
    )
    q_exec = motion.at(t)
    dq = np.abs(q_plan - q_exec).max(axis=0)
    _, tip_plan = forward_kinematics(scenario.arm, q_plan)
    _, tip_exec = forward_kinematics(scenario.arm, q_exec)
    tip_cm = float(np.linalg.norm(tip_plan - tip_exec, axis=1).max())
    times, _ = _last_run(pins)
    lag = 0.0
    for a in (0, 1):
        n = min(times[a].size, plan.axes[a].step_ticks.size)
        if n:
            planned_us = plan.axes[a].step_ticks[:n] / (TICK_HZ / 1e6) + motion.offset_us
            lag = max(lag, float(np.abs(times[a][:n] - planned_us).max()) * 1e-6)
    speed = np.abs(np.diff(trajectory.q_rad, axis=0) / np.diff(trajectory.time_s)[:, None]).max(
        axis=0
    )
    micro = np.array([1.0 / abs(ax.steps_per_rad) for ax in config.axes])
    executed = kinematic_replay(arm_model, scenario, motion.q_rad)  # type: ignore[arg-type]
    planned = kinematic_replay(arm_model, scenario, trajectory.q_rad)  # type: ignore[arg-type]
    clearance = _min_clearance(executed)
    l1, l2 = scenario.arm.link_lengths
    dq_moves = np.abs(np.diff(motion.q_rad, axis=0))
    move_cm = (l1 + l2) * dq_moves[:, 0] + l2 * dq_moves[:, 1]
    between = (clearance[:-1] + clearance[1:] - move_cm) / 2.0
    return TwinReport(
        label=f"{trajectory.meta.get('scenario', '?')} / {trajectory.meta.get('planner', '?')}",
        motion=motion,
        max_joint_difference_rad=dq,
        max_tip_difference_cm=tip_cm,
        max_lag_s=lag,
        joint_bound_rad=micro + speed * lag,
        executed=executed,
        planned=planned,
        min_clearance_cm=float(clearance.min()),
        min_between_cm=float(between.min()) if between.size else float(clearance.min()),
        sweep_cm=micro_step_sweep_cm(scenario, config),
        complete=complete,
        stopped_q_rad=motion.q_rad[-1],
        stopped_clearance_cm=float(clearance[-1]),
    )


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
    arm_model: object,
    *,
    stop_at_fraction: float | None = None,
    log_dir: Path | None = None,
) -> TwinRun:
    """Run ``trajectory`` on the simulated UNO, then replay its pin log in MuJoCo.

    Args:
        stop_at_fraction: send an emergency stop once this fraction of the run has passed
            (the progress the runner reports, not a wall-clock sleep); None runs it all.
        log_dir: keep the simulator's pin log there (``pins.bin``); default a temporary one.
    """
    import threading
    import time

    from hw import protocol as p
    from hw.link import Link
    from hw.plan import plan_steps
    from hw.replay import open_board
    from hw.runner import configure_board, run_plan
    from hw.sim import SimulatedUno

    plan = plan_steps(config, trajectory.time_s, trajectory.q_rad)
    stop = threading.Event()

    def progress(fraction: float) -> None:
        if stop_at_fraction is not None and fraction >= stop_at_fraction:
            stop.set()

    t0 = time.perf_counter()
    with SimulatedUno(log_dir=log_dir, config=config) as sim:
        stream = open_board(sim.port, config.baud, sim.reset)
        try:
            link = Link(stream)
            link.identify(timeout_s=2.0)
            configure_board(link, config)  # the session's limits, watchdog and switches
            link.send(p.cmd_set_position(plan.axes[0].start_steps, plan.axes[1].start_steps))
            link.flush(1.0)
            final = run_plan(link, plan, progress=progress, stop=stop).final
        finally:
            stream.close()
        sim.close()
        pins = sim.pins()
    t1 = time.perf_counter()
    report = compare(trajectory, plan, pins, config, scenario, arm_model)
    return TwinRun(report, t1 - t0, time.perf_counter() - t1, final.position_steps)


def executed_trajectory(
    report: TwinReport, planned: Trajectory, *, dt_s: float = 1e-3
) -> Trajectory:
    """The executed motion as a trajectory on a uniform grid (each pose held until the next
    edge), with the planned trajectory's scenario, for the renderer."""
    end = max(float(report.motion.time_s[-1]), planned.duration_s)
    t = np.linspace(0.0, end, round(end / dt_s) + 1)
    q = report.motion.at(t)
    meta = {**planned.meta, "planner": f"{planned.meta.get('planner', '?')} (executed)"}
    from harness.core.scenario_file import load_scenario

    arm = load_scenario(planned.scenario_file).arm if planned.scenario_file else None
    if arm is None:
        raise ValueError("the planned trajectory names no scenario file")
    _, tip = forward_kinematics(arm, q)
    return Trajectory(t, q, tip, meta, planned.scenario_file)


def write_picture(report: TwinReport, planned: Trajectory, scenario: Scenario, path: Path) -> Path:
    """Planned and executed tip traces in one picture, with the obstacles and, if the run
    was cut short, the pose where the arm stopped. Written through a temporary file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from harness.core.atomic import write_atomic
    from harness.sim.draw import draw_obstacles

    _, tip_exec = forward_kinematics(scenario.arm, report.motion.q_rad)
    fig, (ax, dev) = plt.subplots(1, 2, figsize=(11, 5), width_ratios=(1.2, 1))
    draw_obstacles(ax, scenario.obstacles)
    ax.plot(
        planned.xy_cm[:, 0], planned.xy_cm[:, 1], color="tab:blue", lw=3, alpha=0.5, label="planned"
    )
    ax.step(
        tip_exec[:, 0],
        tip_exec[:, 1],
        color="tab:red",
        lw=1,
        where="post",
        label="executed (pin log)",
    )
    elbow, tip = forward_kinematics(scenario.arm, report.stopped_q_rad[None, :])
    ax.plot(
        [0, elbow[0, 0], tip[0, 0]], [0, elbow[0, 1], tip[0, 1]], "k-o", ms=3, label="final pose"
    )
    ax.set_aspect("equal")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    state = "complete" if report.complete else "CUT SHORT"
    ax.set_title(
        f"{report.label}: {state}, max tip difference {report.max_tip_difference_cm * 10:.2f} mm"
    )
    ax.legend(loc="best", fontsize=8)
    # The difference is below a millimetre: its own panel, over time.
    t = report.motion.time_s
    _, tip_plan = forward_kinematics(
        scenario.arm,
        np.column_stack([np.interp(t, planned.time_s, planned.q_rad[:, j]) for j in (0, 1)]),
    )
    dev.step(t, 10 * np.linalg.norm(tip_plan - tip_exec, axis=1), where="post", lw=0.8)
    dev.set_xlabel("t [s]")
    dev.set_ylabel("planned - executed tip distance [mm]")
    dev.set_title("at each executed pose")
    fig.tight_layout()
    write_atomic(path, lambda p: fig.savefig(p, format="png", dpi=110))
    plt.close(fig)
    return path


def write_video(
    report: TwinReport, planned: Trajectory, planned_path: Path, out_dir: Path
) -> list[str]:
    """A GIF of the executed motion beside the planned one (left planned, right executed),
    each rendered by ``harness.sim.video`` offscreen (EGL, then OSMesa). Returns lines to print."""
    import tempfile

    from PIL import Image, ImageDraw

    from harness.core.atomic import write_atomic
    from harness.sim.video import FPS, render_videos

    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="planar2r-twin-", dir=out_dir) as tmp:
        folder = Path(tmp)
        executed_path = executed_trajectory(report, planned).save(folder / "executed.npz")
        outcome = render_videos([planned_path, executed_path], folder)
        if outcome.backend is None:
            return list(outcome.messages)
        gifs = {p.stem: p for p in outcome.written if p.suffix == ".gif"}
        frames = []
        with Image.open(gifs[planned_path.stem]) as left, Image.open(gifs["executed"]) as right:
            n_left, n_right = getattr(left, "n_frames", 1), getattr(right, "n_frames", 1)
            for k in range(max(n_left, n_right)):
                left.seek(min(k, n_left - 1))
                right.seek(min(k, n_right - 1))
                pair = Image.new("RGB", (left.width + right.width, max(left.height, right.height)))
                pair.paste(left.convert("RGB"), (0, 0))
                pair.paste(right.convert("RGB"), (left.width, 0))
                draw = ImageDraw.Draw(pair)
                draw.text((10, 26), "planned", fill=(0, 0, 0))
                draw.text((left.width + 10, 26), "executed (firmware pulses)", fill=(0, 0, 0))
                frames.append(pair)
        target = out_dir / f"{planned_path.stem}_twin.gif"
        write_atomic(
            target,
            lambda p: frames[0].save(
                p,
                format="GIF",
                save_all=True,
                append_images=frames[1:],
                duration=1000 // FPS,
                loop=0,
            ),
        )
    return [*outcome.messages, f"wrote {target} (left planned, right executed; {outcome.backend})"]


def twin_of_simulated_run(
    sim: object,
    trajectory: Trajectory,
    trajectory_path: Path,
    config: StepperConfig,
    out_dir: Path,
    *,
    video: bool = True,
) -> TwinReport:
    """After a run on a :class:`hw.sim.SimulatedUno` (``python -m hw.replay --sim --twin``):
    stop the simulator, replay its pin log in MuJoCo, print the report, and write the
    picture of both tip traces and the side-by-side video into ``out_dir``.

    Raises:
        HardwareError: the trajectory's scenario is missing (the twin needs its obstacles).
    """
    from harness.core.scenario_file import load_scenario
    from harness.sim.model import build_model
    from hw.errors import HardwareError
    from hw.plan import plan_steps

    source = trajectory.scenario_file
    if source is None or not source.is_file():
        raise HardwareError(f"--twin needs the trajectory's scenario file ({source})")
    scenario = load_scenario(source)
    sim.close()  # type: ignore[attr-defined]
    pins = sim.pins()  # type: ignore[attr-defined]
    plan = plan_steps(config, trajectory.time_s, trajectory.q_rad)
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


def table_row(report: TwinReport, name: str) -> str:
    """One Markdown row of :func:`main`'s table."""
    dq, bound = report.max_joint_difference_rad, report.joint_bound_rad
    ex, pl = report.executed, report.planned
    return (
        f"| {name} | {report.motion.time_s[-1]:.3f} | {report.max_tip_difference_cm:.4f} | "
        f"{dq[0]:.2e} / {dq[1]:.2e} | {bound[0]:.2e} / {bound[1]:.2e} | "
        f"{report.max_lag_s * 1e6:.1f} | {ex.mujoco_contact_samples.size} / "
        f"{ex.geometric_contact_samples.size} of {report.motion.time_s.size} | "
        f"{pl.mujoco_contact_samples.size} / {pl.geometric_contact_samples.size} | "
        f"{report.min_clearance_cm:.3f} / {report.min_between_cm:.3f} | "
        f"{'yes' if report.complete else 'no'} | {'yes' if report.consistent else 'NO'} |"
    )


TABLE_HEADER = (
    "| trajectory | executed [s] | max tip difference [cm] | max joint difference [rad] | "
    "bound [rad] | max lag [us] | contacts MuJoCo / geometric, executed | same, planned | "
    "min clearance poses / between [cm] | complete | consistent |\n"
    "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |"
)


def main(argv: list[str] | None = None) -> int:
    """``python -m hw.twin FILE.npz ... [--out TABLE.md]``: run each trajectory file in the
    simulated UNO, replay its pulses in MuJoCo and print (or write) one table row each.
    Any trajectory file with its scenario works, whichever planner wrote it."""
    import argparse
    import sys

    from harness.core.atomic import write_atomic
    from harness.core.errors import HarnessError
    from harness.sim.replay import load_replay_inputs
    from hw.config import DEFAULT_CONFIG, load_config

    parser = argparse.ArgumentParser(
        prog="python -m hw.twin",
        description="The firmware's pulses, from the simulator, move the MuJoCo arm.",
    )
    parser.add_argument("trajectories", nargs="+", help="trajectory .npz files")
    parser.add_argument("--config", default=str(DEFAULT_CONFIG), help="stepper configuration")
    parser.add_argument("--out", help="write the table to this Markdown file")
    args = parser.parse_args(argv)
    try:
        config = load_config(args.config)
        inputs = [(Path(f), *load_replay_inputs(f)) for f in args.trajectories]  # all, first
        rows, consistent = [], True
        for path, trajectory, scenario, model in inputs:
            run = simulate(trajectory, config, scenario, model)
            print(run.report.summary(), flush=True)
            rows.append(table_row(run.report, path.stem))
            consistent &= run.report.consistent
    except HarnessError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    table = "\n".join([TABLE_HEADER, *rows]) + "\n"
    if args.out:
        text = (
            "# The twin: the firmware's pulses in the simulator, replayed in MuJoCo\n\n"
            "Written by `python -m hw.twin`; see hw/README.md for what each column means.\n\n"
            + table
        )
        write_atomic(Path(args.out), lambda p: Path(p).write_text(text, encoding="utf-8"))
        print(f"wrote {args.out}")
    else:
        print(table, end="")
    return 0 if consistent else 1


if __name__ == "__main__":
    raise SystemExit(main())
