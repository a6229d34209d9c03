"""The pin log as the motion the motors made: every STEP edge, signed by its DIR level and
timed by its cycle count, moves its joint by one micro-step, and the pose holds between
edges."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hw.config import StepperConfig
from hw.pinlog import FloatArray, IntArray, PinLog, last_run

__all__ = ["ExecutedMotion", "executed_motion", "step_poses"]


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


def step_poses(
    times_s: tuple[FloatArray, FloatArray],
    dirs: tuple[IntArray, IntArray],
    start_steps: tuple[int, int],
) -> tuple[FloatArray, IntArray]:
    """Both axes' STEP edges, merged in time order, as the poses they leave.

    Args:
        times_s: each axis' edge times from the run's start, shape (E_j,) [s].
        dirs: each edge's direction, +1 or -1, shape (E_j,).
        start_steps: motor positions before the first edge [micro-steps].

    Returns:
        (time_s, steps): the instants the pose changes, 0 (the start pose) first, shape (E,)
        [s], and the motor positions from each on, shape (E, 2) [micro-steps]; edges of both
        axes at one instant leave one pose.
    """
    t_all = np.concatenate([times_s[0], times_s[1]])
    axis = np.concatenate([np.zeros(times_s[0].size, int), np.ones(times_s[1].size, int)])
    d_all = np.concatenate([dirs[0], dirs[1]])
    order = np.argsort(t_all, kind="stable")
    delta = np.zeros((order.size, 2), dtype=np.int64)
    delta[np.arange(order.size), axis[order]] = d_all[order]
    steps = np.vstack([np.asarray(start_steps, dtype=np.int64), delta]).cumsum(axis=0)
    time_s = np.concatenate([[0.0], t_all[order]])
    # Edges at one instant (both axes) leave one pose: keep the last row of each instant.
    last = np.append(np.diff(time_s) > 0, True)
    last[0] = True
    return time_s[last], steps[last]


def executed_motion(
    pins: PinLog,
    config: StepperConfig,
    start_steps: tuple[int, int],
    *,
    offset_us: float,
) -> ExecutedMotion:
    """Turn the pin log's STEP edges since the last reset into joint angles over time.

    Args:
        pins: the simulator's pin log.
        config: the stepper configuration the board runs (steps per radian, inversion).
        start_steps: motor positions before the first edge [micro-steps].
        offset_us: pin-log time of the run's start [us]; :func:`hw.pinlog.run_start_us`
            estimates it.
    """
    times, dirs = last_run(pins)
    since_start = ((times[0] - offset_us) * 1e-6, (times[1] - offset_us) * 1e-6)
    time_s, steps = step_poses(since_start, dirs, start_steps)
    per_rad = np.array([ax.steps_per_rad for ax in config.axes])
    return ExecutedMotion(time_s, steps, steps / per_rad, offset_us)
