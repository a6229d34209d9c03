"""Step planning: exact counts, moves that reproduce the planned times, limits named."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from harness.core.trajectory import load_trajectory
from hw.config import load_config, radians_to_steps
from hw.errors import LimitError
from hw.plan import (
    FLAG_DWELL,
    FLAG_LAST,
    MAX_INTERVAL,
    MIN_INTERVAL,
    TOLERANCE_TICKS,
    compress_moves,
    expand_moves,
    plan_steps,
)
from tests.conftest import PLANNED

CONFIG = load_config()


@pytest.mark.parametrize("name", PLANNED)
def test_step_counts_are_exact_and_moves_reproduce_the_planned_times(name, planned) -> None:
    traj = load_trajectory(planned[name])
    plan = plan_steps(CONFIG, traj.time_s, traj.q_rad)
    for j, ax in enumerate(plan.axes):
        s = radians_to_steps(ax.config, traj.q_rad[:, j])
        assert ax.start_steps == round(s[0]) and ax.end_steps == round(s[-1])
        assert int(ax.step_dirs.sum()) == ax.end_steps - ax.start_steps
        ticks, dirs = expand_moves(ax.moves)
        np.testing.assert_array_equal(dirs, ax.step_dirs)
        assert np.abs(ticks - ax.step_ticks).max() <= TOLERANCE_TICKS
        assert ax.moves[-1, 3] & FLAG_LAST
        assert ax.moves[:, 0].min() >= MIN_INTERVAL and ax.moves[:, 0].max() <= MAX_INTERVAL


def test_step_times_follow_a_brute_force_search_of_the_half_step_crossings(planned) -> None:
    traj = load_trajectory(planned["case2_bezier"])
    plan = plan_steps(CONFIG, traj.time_s, traj.q_rad)
    ax = plan.axes[1]
    # Brute force: sample the linearly interpolated position densely and find where
    # round(position) changes.
    t = np.linspace(0.0, traj.time_s[-1], 2_000_001)
    s = np.interp(t, traj.time_s, radians_to_steps(ax.config, traj.q_rad[:, 1]))
    changes = np.flatnonzero(np.diff(np.round(s)) != 0)
    assert changes.size == ax.step_ticks.size
    np.testing.assert_allclose(t[changes] * 2e6, ax.step_ticks, atol=2e6 * (t[1] - t[0]) + 1)


def test_a_long_pause_becomes_exact_dwells() -> None:
    ticks = np.array([1000, 2000, 2000 + 400_000, 2000 + 400_500])
    moves = compress_moves(ticks, np.ones(4, dtype=np.int64))
    assert np.any(moves[:, 3] & FLAG_DWELL)
    got, _ = expand_moves(moves)
    np.testing.assert_array_equal(got, ticks)


def test_a_slow_arm_with_one_joint_still_plans_the_other() -> None:
    t = np.linspace(0.0, 2.0, 201)
    q = np.column_stack([np.full_like(t, 1.0), -1.0 + 0.2 * (3 * (t / 2) ** 2 - 2 * (t / 2) ** 3)])
    plan = plan_steps(CONFIG, t, q)
    assert plan.axes[0].moves.shape == (0, 4)
    assert plan.axes[1].end_steps - plan.axes[1].start_steps == round(0.2 * 3200 / (2 * math.pi))


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        (lambda q, t: q.__setitem__((50, 0), 3.5), "shoulder angle"),
        (lambda q, t: None, "elbow speed"),
    ],
)
def test_limits_are_checked_before_anything_and_named(change, fragment, planned) -> None:
    traj = load_trajectory(planned["case2_bezier"])
    q = traj.q_rad.copy()
    change(q, traj.time_s)
    config = CONFIG
    if fragment == "elbow speed":
        elbow = dataclasses.replace(config.axes[1], max_velocity_rad_s=0.5)
        config = dataclasses.replace(config, axes=(config.axes[0], elbow))
    with pytest.raises(LimitError, match=fragment) as err:
        plan_steps(config, traj.time_s, q)
    assert "sample" in str(err.value) and "breaks the limit" in str(err.value)


def test_step_rate_and_acceleration_limits_are_named(planned) -> None:
    traj = load_trajectory(planned["case2_bezier"])
    fast = traj.time_s / 4.0
    for field, fragment in (
        ("max_step_rate_hz", "step rate"),
        ("max_acceleration_rad_s2", "acceleration"),
    ):
        axes = []
        for ax in CONFIG.axes:
            ax = dataclasses.replace(
                ax,
                max_velocity_rad_s=100.0,
                max_step_rate_hz=25_000.0,
                max_acceleration_rad_s2=1000.0,
            )
            axes.append(dataclasses.replace(ax, **{field: 1.0}))
        config = dataclasses.replace(CONFIG, axes=tuple(axes))
        with pytest.raises(LimitError, match=fragment):
            plan_steps(config, fast, traj.q_rad)


def test_a_constant_rate_near_the_firmware_limit_plans_within_tolerance() -> None:
    # 24.4 kHz (82 ticks) is inside the 25 kHz limit; a move that ended a few ticks late
    # used to leave a gap below the 80-tick minimum and an AssertionError.
    axes = [
        dataclasses.replace(
            a, max_velocity_rad_s=100.0, max_acceleration_rad_s2=1e9, max_step_rate_hz=25_000.0
        )
        for a in CONFIG.axes
    ]
    config = dataclasses.replace(CONFIG, axes=(axes[0], axes[1]))
    for rate in (24_000.0, 24_400.0, 24_900.0):
        w = rate / config.axes[0].steps_per_rad
        t = np.linspace(0.0, 0.05, 37)
        q = np.column_stack([0.1 + w * t, np.zeros_like(t)])
        ax = plan_steps(config, t, q).axes[0]
        ticks, dirs = expand_moves(ax.moves)
        np.testing.assert_array_equal(dirs, ax.step_dirs)
        assert np.abs(ticks - ax.step_ticks).max() <= TOLERANCE_TICKS
        assert ax.moves[:, 0].min() >= MIN_INTERVAL
