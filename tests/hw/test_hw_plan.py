"""Step planning: exact counts, moves that reproduce the planned times, limits named."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness.core.trajectory import load_trajectory
from hw import plan as plan_module
from hw import protocol as p
from hw.config import (
    FIRMWARE_BAUD,
    FIRMWARE_MAX_STEP_RATE_HZ,
    StepperConfig,
    load_config,
    radians_to_steps,
)
from hw.errors import LimitError
from hw.plan import (
    BOARD_QUEUE_MOVES,
    FLAG_DWELL,
    FLAG_LAST,
    LINK_MOVES_PER_S,
    MAX_INTERVAL,
    MIN_INTERVAL,
    TICK_HZ,
    TOLERANCE_TICKS,
    check_feed,
    compress_moves,
    expand_moves,
    move_due_ticks,
    plan_steps,
    worst_frame_bytes,
)
from hw.stress import ramp_plan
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


def _permissive(rate_hz: float = 25_000.0) -> StepperConfig:
    """The default configuration with every limit but the step rate out of the way (as no
    file may say: the file's step rate is capped when read)."""
    axes = [
        dataclasses.replace(
            a,
            angle_limits_rad=(-100.0, 100.0),
            max_velocity_rad_s=100.0,
            max_acceleration_rad_s2=1e9,
            max_step_rate_hz=rate_hz,
        )
        for a in CONFIG.axes
    ]
    return dataclasses.replace(CONFIG, axes=(axes[0], axes[1]))


def test_a_constant_rate_near_the_firmware_limit_plans_within_tolerance() -> None:
    # 24.4 kHz (82 ticks) is inside the firmware's 80-tick interval; a move that ended a few
    # ticks late used to leave a gap below the 80-tick minimum and an AssertionError. (Such
    # a plan comes in single-step moves, more than the link carries: not checked here.)
    config = _permissive()
    for rate in (24_000.0, 24_400.0, 24_900.0):
        w = rate / config.axes[0].steps_per_rad
        t = np.linspace(0.0, 0.05, 37)
        q = np.column_stack([0.1 + w * t, np.zeros_like(t)])
        ax = plan_steps(config, t, q, moves_per_s=math.inf).axes[0]
        ticks, dirs = expand_moves(ax.moves)
        np.testing.assert_array_equal(dirs, ax.step_dirs)
        assert np.abs(ticks - ax.step_ticks).max() <= TOLERANCE_TICKS
        assert ax.moves[:, 0].min() >= MIN_INTERVAL


# ---- what the firmware can time, and what the link can feed --------------------------------


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    gaps=st.lists(st.floats(TICK_HZ / FIRMWARE_MAX_STEP_RATE_HZ, 400.0), min_size=2, max_size=400),
    start=st.floats(MIN_INTERVAL, 5000.0),
)
def test_at_the_configured_rate_cap_every_step_is_timed_within_tolerance(gaps, start) -> None:
    """Planned steps no closer than the cap allows, however irregular: the moves reproduce
    every one within the tolerance, with no interval below the firmware's 80 ticks."""
    times = start + np.cumsum(gaps)
    ticks = np.round(times).astype(np.int64)  # as plan_steps rounds them
    dirs = np.ones(ticks.size, dtype=np.int64)
    moves = compress_moves(ticks, dirs, moves_per_s=math.inf)
    got, _ = expand_moves(moves)
    assert np.abs(got - ticks).max() <= TOLERANCE_TICKS
    assert moves[:, 0].min() >= MIN_INTERVAL


def test_the_link_capacity_is_the_busier_direction_at_worst_case_stuffing() -> None:
    rng = np.random.default_rng(0)
    worst = worst_frame_bytes(9)
    for _ in range(500):  # no frame is longer than the worst case
        payload = p.cmd_queue_move(
            int(rng.integers(2)),
            int(rng.integers(80, 65536)),
            int(rng.integers(1, 65536)),
            int(rng.integers(-32768, 32768)),
            int(rng.integers(8)),
        )
        assert len(p.encode_frame(int(rng.integers(256)), payload)) <= worst
    special = bytes([p.SYNC, p.ESC, p.STOP_BYTE] * 3)  # every payload byte stuffed
    assert len(p.encode_frame(p.ESC, special)) >= worst - 8  # all but the CRC's 4 bytes
    # 250000 baud at 10 bits a byte; back to the host, an acknowledgement of 9 bytes per
    # move and a STATUS reply of 16 bytes ten times a second, each doubled by stuffing.
    by_hand = (FIRMWARE_BAUD / 10 - 10 * (1 + 2 * (2 + 16 + 4))) / (1 + 2 * (2 + 9 + 4))
    assert pytest.approx(by_hand) == LINK_MOVES_PER_S
    assert 700 < LINK_MOVES_PER_S < 900


def _window_overflow(due: list[int], queue: int, rate: float) -> bool:
    """The oracle: some window of due times holds more moves than the queue and the link."""
    return any(
        j - i + 1 > queue + rate * (due[j] - due[i]) / TICK_HZ
        for i in range(len(due))
        for j in range(i, len(due))
    )


@settings(max_examples=200, derandomize=True, deadline=None)
@given(
    steps=st.lists(st.integers(80, 40_000), min_size=1, max_size=60),
    queue=st.integers(1, 8),
    rate=st.sampled_from([50.0, 200.0, 800.0]),
)
def test_the_feed_check_refuses_exactly_when_some_window_overflows(steps, queue, rate) -> None:
    moves = np.array([(s, 1, 0, 0) for s in steps], dtype=np.int64)  # one event each
    due = move_due_ticks(moves).tolist()
    assert due == [sum(steps[:k]) for k in range(len(steps))]
    overflow = _window_overflow(due, 2 * queue, rate)
    empty = np.zeros((0, 4), dtype=np.int64)
    if overflow:
        with pytest.raises(LimitError, match="more than the board's queue"):
            check_feed((moves, empty), moves_per_s=rate, queue_moves=queue)
    else:
        check_feed((moves, empty), moves_per_s=rate, queue_moves=queue)


def test_a_25_khz_ramp_is_refused_after_a_few_moves_not_planned_to_its_end(monkeypatch) -> None:
    """The 25 kHz ramp of 19,999 steps falls apart near its top into some 15,000 single-step
    moves (planned to the end, 15,245 moves): refused at the first window the link cannot
    feed, a few hundred moves in."""
    assert len(ramp_plan(20_000.0, ramp_s=0.2, hold_s=0.6).axes[0].moves) < 400  # it plans
    made: list[int] = []
    real_add = plan_module._Feed.add

    def counted(self, due_tick: int) -> None:  # type: ignore[no-untyped-def]
        made.append(due_tick)
        real_add(self, due_tick)

    monkeypatch.setattr(plan_module._Feed, "add", counted)
    with pytest.raises(LimitError) as err:
        ramp_plan(25_000.0, ramp_s=0.2, hold_s=0.6)
    message = str(err.value)
    found = re.search(r"needs (\d+) moves within ([\d.]+) ms", message)
    assert found is not None, message
    n, ms = int(found.group(1)), float(found.group(2))
    assert n > BOARD_QUEUE_MOVES + LINK_MOVES_PER_S * ms / 1e3  # the window does overflow
    assert f"{LINK_MOVES_PER_S:.0f} moves/s at 250000 baud" in message
    assert len(made) < 300  # moves made before the refusal, of the 15,245


def test_both_axes_at_a_rate_the_link_cannot_feed_together_are_refused(capsys) -> None:
    """19.9 kHz, a non-integer interval (100.5 ticks): about 33 steps a move, some 600
    moves/s per axis. One axis the link feeds; both together it cannot."""
    config = _permissive(20_000.0)
    rate = TICK_HZ / 100.5
    t = np.linspace(0.0, 0.3, 31)
    one = np.column_stack([0.1 + rate / config.axes[0].steps_per_rad * t, np.zeros_like(t)])
    alone = plan_steps(config, t, one)
    per_axis = len(alone.axes[0].moves) / 0.3
    assert 0.5 * LINK_MOVES_PER_S < per_axis < LINK_MOVES_PER_S
    both = np.column_stack([one[:, 0], -0.5 + rate / config.axes[1].steps_per_rad * t])
    with pytest.raises(LimitError, match=r"the plan \(both axes\) needs \d+ moves"):
        plan_steps(config, t, both)
