"""From a joint trajectory to timed step moves: exact step counts, checked limits.

Each axis' target position is the joint angle in micro-steps, rounded to the nearest step:
the motor steps when that rounded value changes, at the time the linearly interpolated
trajectory crosses the half-step between the two values. Counting against the rounded
absolute position, never summing rounded increments, means no drift: the step count of a
run is exactly round(end) - round(start).

Step times [ticks of the board's 2 MHz timer] become the firmware's moves: count events,
the first `interval` ticks after the previous one, each next one `add` ticks longer
(Klipper's compression), each event within TOLERANCE_TICKS of its planned time. A gap too
long for one 16-bit interval becomes a dwell.

Every move is one frame on the serial link, so a plan must not need moves faster than the
link carries them (:func:`link_moves_per_s`) beyond what the board's queue holds: that is
checked while the moves are made, so a plan that cannot be fed is refused after a few
hundred moves, not planned to its end first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hw import protocol as p
from hw.config import (
    FIRMWARE_BAUD,
    MAX_INTERVAL,
    MIN_INTERVAL,
    TICK_HZ,
    TOLERANCE_TICKS,
    AxisConfig,
    StepperConfig,
    radians_to_steps,
)
from hw.errors import LimitError

__all__ = [
    "BOARD_QUEUE_MOVES",
    "FLAG_DIR",
    "FLAG_DWELL",
    "FLAG_LAST",
    "LINK_MOVES_PER_S",
    "MAX_DURATION_S",
    "MAX_INTERVAL",
    "MIN_INTERVAL",
    "TICK_HZ",
    "TOLERANCE_TICKS",
    "AxisPlan",
    "StepPlan",
    "check_feed",
    "check_limits",
    "compress_moves",
    "expand_moves",
    "link_moves_per_s",
    "move_due_ticks",
    "plan_steps",
    "rest_to_rest",
    "worst_frame_bytes",
]

FLAG_DIR, FLAG_DWELL, FLAG_LAST = p.FLAG_DIR, p.FLAG_DWELL, p.FLAG_LAST
#: The longest trajectory a run may take [s]: 10 hours.
MAX_DURATION_S = 36_000.0
#: Moves one axis' queue on the board holds (P2R_QUEUE_LEN - 1, as IDENTIFY reports it).
BOARD_QUEUE_MOVES = 55
ACK_PAYLOAD_BYTES = (
    9  # an acknowledgement: code, session, expected, got, early (2), free (2), refused
)
STATUS_PAYLOAD_BYTES = 16  # a STATUS reply
STATUS_PER_S = 10.0  # hw.runner asks for a STATUS every 0.1 s while a run goes on
BITS_PER_BYTE = 10  # 8N1: a start bit, 8 data bits, a stop bit


def worst_frame_bytes(payload_bytes: int) -> int:
    """The most bytes a frame of ``payload_bytes`` takes on the wire [bytes]: SYNC, then LEN,
    SEQ, the payload and the CRC-32 with every one of them stuffed into two bytes."""
    return 1 + 2 * (2 + payload_bytes + 4)


#: A QUEUE_MOVE frame on the wire at its worst-case stuffing [bytes].
MOVE_FRAME_BYTES = worst_frame_bytes(len(p.cmd_queue_move(0, MIN_INTERVAL, 1, 0, 0)))


def link_moves_per_s(baud: int = FIRMWARE_BAUD) -> float:
    """How many QUEUE_MOVE frames the serial link carries per second at worst [moves/s].

    Each move is one frame to the board and, at worst, one acknowledgement back (the board
    acknowledges once per burst of bytes it received); the line is full duplex, so the
    busier direction sets the pace. Both directions also carry the run's STATUS requests and
    replies. Every frame is taken at its worst-case stuffing, on a clean line (one copy of
    each frame: a line that damages frames gets two or three, and carries less).
    """
    line_bytes_s = baud / BITS_PER_BYTE
    ack = worst_frame_bytes(ACK_PAYLOAD_BYTES)
    to_board = (
        line_bytes_s - STATUS_PER_S * worst_frame_bytes(len(p.cmd_status()))
    ) / MOVE_FRAME_BYTES
    to_host = (line_bytes_s - STATUS_PER_S * worst_frame_bytes(STATUS_PAYLOAD_BYTES)) / ack
    return min(to_board, to_host)


#: What the link carries at the firmware's baud rate [moves/s] (about 790).
LINK_MOVES_PER_S = link_moves_per_s()
IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AxisPlan:
    """The steps of one axis.

    Attributes:
        config: the axis.
        start_steps: position at the start [micro-steps].
        end_steps: position at the end [micro-steps].
        step_ticks: planned time of each step from the run's start, shape (S,) [ticks].
        step_dirs: +1 or -1 for each step, shape (S,).
        moves: the firmware moves (interval, count, add, flags), shape (K, 4).
    """

    config: AxisConfig
    start_steps: int
    end_steps: int
    step_ticks: IntArray
    step_dirs: IntArray
    moves: IntArray

    @property
    def peak_step_rate_hz(self) -> float:
        """Highest step rate between two consecutive steps [steps/s]."""
        if self.step_ticks.size < 2:
            return 0.0
        return float(TICK_HZ / np.diff(self.step_ticks).min())


@dataclass(frozen=True)
class StepPlan:
    """Both axes' steps for one trajectory.

    Attributes:
        axes: (shoulder, elbow).
        duration_s: motion time of the trajectory [s].
    """

    axes: tuple[AxisPlan, AxisPlan]
    duration_s: float

    def summary(self) -> str:
        """The plan in a few lines, as ``--dry-run`` prints it."""
        lines = [f"duration {self.duration_s:.3f} s"]
        for ax in self.axes:
            net = ax.end_steps - ax.start_steps
            lines.append(
                f"{ax.config.name:>8}: {ax.step_ticks.size} steps (net {net:+d}, from "
                f"{ax.start_steps} to {ax.end_steps}), {len(ax.moves)} moves, peak "
                f"{ax.peak_step_rate_hz:.0f} steps/s"
            )
        return "\n".join(lines)


def check_limits(
    config: StepperConfig, time_s: FloatArray, q_rad: FloatArray, *, acceleration: bool = True
) -> None:
    """Check every sample against the configured angle, speed, acceleration, step-rate limits.

    Args:
        config: the stepper configuration.
        time_s: sample times, increasing, shape (N,) [s].
        q_rad: joint angles, shape (N, 2) [rad].
        acceleration: check the acceleration limits too (False: the motion is held to the
            motors' torque instead, :func:`hw.preflight.check_torque`).

    Raises:
        LimitError: naming the first sample, the joint and the limit broken, or a trajectory
            longer than MAX_DURATION_S.
    """
    if time_s[-1] > MAX_DURATION_S:
        raise LimitError(
            f"time_s: the trajectory lasts {time_s[-1]:.6g} s, more than the "
            f"{MAX_DURATION_S:g} s (10 hours) a run may take: are the times in seconds?"
        )
    # Huge values or tiny steps overflow to inf, which breaks the limit as it should.
    with np.errstate(over="ignore", invalid="ignore"):
        _check_limits(config, time_s, q_rad, acceleration)


def _check_limits(
    config: StepperConfig, time_s: FloatArray, q_rad: FloatArray, acceleration: bool
) -> None:
    h = np.diff(time_s)
    qd = np.diff(q_rad, axis=0) / h[:, None]
    qdd = np.diff(qd, axis=0) / ((h[:-1] + h[1:]) / 2.0)[:, None]
    for j, ax in enumerate(config.axes):
        lo, hi = ax.angle_limits_rad
        checks = [
            (q_rad[:, j] < lo - 1e-9, q_rad[:, j], "angle", f"[{lo:.4f}, {hi:.4f}] rad"),
            (q_rad[:, j] > hi + 1e-9, q_rad[:, j], "angle", f"[{lo:.4f}, {hi:.4f}] rad"),
            (
                np.abs(qd[:, j]) > ax.max_velocity_rad_s * (1 + 1e-9),
                qd[:, j],
                "speed",
                f"{ax.max_velocity_rad_s:g} rad/s",
            ),
            (
                acceleration & (np.abs(qdd[:, j]) > ax.max_acceleration_rad_s2 * (1 + 1e-9)),
                qdd[:, j],
                "acceleration",
                f"{ax.max_acceleration_rad_s2:g} rad/s^2",
            ),
            (
                np.abs(qd[:, j] * ax.steps_per_rad) > ax.max_step_rate_hz,
                qd[:, j] * ax.steps_per_rad,
                "step rate",
                f"{ax.max_step_rate_hz:g} steps/s",
            ),
        ]
        for bad, values, what, limit in checks:
            if np.any(bad):
                i = int(np.argmax(bad))
                raise LimitError(
                    f"q_rad sample {i} (t = {time_s[i]:.3f} s): {ax.name} {what} "
                    f"{values[i]:.4g} breaks the limit {limit}"
                )


def _step_events(time_s: FloatArray, s: FloatArray) -> tuple[FloatArray, IntArray]:
    """Times [s] and directions of the integer changes of round(s(t)), s linear in t."""
    times, dirs = [], []
    for i in range(s.size - 1):
        a, b = s[i], s[i + 1]
        na, nb = round(a), round(b)
        if na == nb:
            continue
        d = 1 if nb > na else -1
        # The half-steps crossed between a and b: na + d/2, na + 3d/2, ...
        for k in range(abs(nb - na)):
            boundary = na + d * (k + 0.5)
            frac = (boundary - a) / (b - a)
            times.append(time_s[i] + frac * (time_s[i + 1] - time_s[i]))
            dirs.append(d)
    return np.asarray(times, dtype=float), np.asarray(dirs, dtype=np.int64)


def _dwell_moves(ticks: int) -> list[tuple[int, int, int, int]]:
    """Dwell moves that wait exactly `ticks` (>= MIN_INTERVAL) without stepping."""
    pieces = math.ceil(ticks / 60000)
    base, rem = divmod(ticks, pieces)
    out = []
    if rem:
        out.append((base + 1, rem, 0, FLAG_DWELL))
    if pieces - rem:
        out.append((base, pieces - rem, 0, FLAG_DWELL))
    return out


def _fit(first_gap: int, planned: IntArray, t0: int, n: int) -> tuple[int, int] | None:
    """(interval, add) for the next n events after t0, each within tolerance of its plan.

    Candidates: the integer neighbours of the least-squares fit of
    t_k = t0 + k interval + add k (k - 1) / 2, and of the fit that keeps the first gap
    (``planned[0] - t0``) and lands the last event exactly. Of those within tolerance, the
    one whose last event is closest to its plan wins, so that no offset is handed on to the
    next move.
    """
    if n == 1:
        # The previous move may have ended up to the tolerance late, leaving a gap below the
        # shortest interval although the planned steps are far enough apart: clamp it.
        interval = min(max(first_gap, MIN_INTERVAL), MAX_INTERVAL)
        return (interval, 0) if abs(t0 + interval - int(planned[0])) <= TOLERANCE_TICKS else None
    k = np.arange(1, n + 1)
    target = (planned[:n] - t0).astype(float)
    tri = k * (k - 1) / 2.0
    (i_ls, a_ls), *_ = np.linalg.lstsq(np.column_stack([k, tri]), target, rcond=None)
    first = float(first_gap)
    a_end = (target[-1] - n * first) / tri[-1]
    i_flat = target[-1] / n
    candidates = {
        (i, a)
        for i_real, a_real in ((i_ls, a_ls), (first, a_end), (i_flat, 0.0))
        for i in (math.floor(i_real), math.ceil(i_real))
        for a in (math.floor(a_real), math.ceil(a_real))
    }
    best: tuple[int, int] | None = None
    best_end = math.inf
    for interval, add in candidates:
        if abs(add) > 32767:
            continue
        last = interval + add * (n - 1)
        if min(interval, last) < MIN_INTERVAL or max(interval, last) > MAX_INTERVAL:
            continue
        err = t0 + k * interval + add * k * (k - 1) // 2 - planned[:n]
        if np.abs(err).max() <= TOLERANCE_TICKS and abs(err[-1]) < best_end:
            best, best_end = (interval, add), abs(err[-1])
    return best


class _Feed:
    """Checks, one move at a time, that the serial link can feed the moves made so far.

    A move must be on the board when the one before it ends (its "due" time). The moves due
    in a window [t_i, t_k] must fit into what the queue held at t_i (at most ``queue``) plus
    what the link carries from t_i to t_k: k - i + 1 <= queue + rate (t_k - t_i). With
    g_i = i - rate t_i that is g_k - min(g_i, i <= k) <= queue - 1: one comparison per move,
    so a plan that cannot be fed is refused as soon as its moves show it.
    """

    def __init__(self, moves_per_s: float, queue: int, label: str) -> None:
        self.per_tick = moves_per_s / TICK_HZ
        self.moves_per_s = moves_per_s
        self.queue = queue
        self.label = label
        self.count = 0
        self.lowest = math.inf
        self.lowest_at = (0, 0)  # (move index, due tick) of the lowest g so far

    def add(self, due_tick: int) -> None:
        """Count one more move, due at ``due_tick`` [ticks from the start].

        Raises:
            LimitError: the moves due in some window outrun the queue and the link.
        """
        if math.isinf(self.per_tick):  # no limit to check against
            self.count += 1
            return
        g = self.count - self.per_tick * due_tick
        if g < self.lowest:
            self.lowest, self.lowest_at = g, (self.count, due_tick)
        if g - self.lowest > self.queue - 1:
            i, t_i = self.lowest_at
            n = self.count - i + 1
            span_s = (due_tick - t_i) / TICK_HZ
            rate = n / span_s if span_s > 0 else math.inf
            raise LimitError(
                f"{self.label} needs {n} moves within {1e3 * span_s:.1f} ms from "
                f"t = {t_i / TICK_HZ:.3f} s ({rate:.0f} moves/s), more than the board's "
                f"queue of {self.queue} moves and the serial link can feed: "
                f"{self.moves_per_s:.0f} moves/s at {FIRMWARE_BAUD} baud ({MOVE_FRAME_BYTES} "
                "bytes a move frame, and as many for its acknowledgement, at worst); the board "
                "would run dry. Plan it slower there, or lower max_step_rate_hz"
            )
        self.count += 1


def compress_moves(
    ticks: IntArray,
    dirs: IntArray,
    *,
    moves_per_s: float = LINK_MOVES_PER_S,
    queue_moves: int = BOARD_QUEUE_MOVES,
    label: str = "the plan",
) -> IntArray:
    """Moves for steps at absolute `ticks` with directions `dirs`.

    Args:
        ticks: planned step times from the start, increasing, shape (S,) [ticks].
        dirs: +1 or -1 for each step, shape (S,).
        moves_per_s: the moves the link carries [moves/s] (:func:`link_moves_per_s`).
        queue_moves: the moves the board's queue of this axis holds.
        label: what the steps are, for the error ("the shoulder").

    Returns:
        The moves (interval, count, add, flags), shape (K, 4).

    Raises:
        LimitError: a step cannot be timed, or the moves come faster than the link and the
            queue can feed them (raised while they are made, at the first move that shows it).
    """
    moves: list[tuple[int, int, int, int]] = []
    feed = _Feed(moves_per_s, queue_moves, label)
    # Where each run of same-direction steps with every gap in range ends: a break after
    # index b. One search per move instead of a walk over the rest of the run.
    breaks = np.flatnonzero((dirs[1:] != dirs[:-1]) | (np.diff(ticks) > MAX_INTERVAL))
    now = 0  # actual time of the last event the moves produce
    i = 0
    while i < ticks.size:
        gap = int(ticks[i]) - now
        if gap > MAX_INTERVAL:
            wait = gap - 30000
            for dwell in _dwell_moves(wait):
                feed.add(now)
                moves.append(dwell)
                now += dwell[0] * dwell[1]
            gap = 30000
        flags = FLAG_DIR if dirs[i] < 0 else 0
        # The longest run of same-direction steps, each gap in range, that one move fits.
        b = int(np.searchsorted(breaks, i))
        j = int(breaks[b]) if b < breaks.size else ticks.size - 1
        planned = ticks[i : min(j + 1, i + 65535)]
        best, n = _fit(gap, planned, now, 1), 1
        lo, hi = 1, planned.size
        probe = 2
        while probe <= hi and (fit := _fit(gap, planned, now, probe)) is not None:
            best, lo = fit, probe
            probe *= 2
        hi = min(probe - 1, hi)
        while lo < hi:  # the largest count that still fits, between lo and hi
            mid = (lo + hi + 1) // 2
            fit = _fit(gap, planned, now, mid)
            if fit is not None:
                best, lo = fit, mid
            else:
                hi = mid - 1
        n = lo
        if best is None:
            raise LimitError(
                f"{ticks.size} steps: step {i} at tick {int(ticks[i])} cannot be timed within "
                f"{TOLERANCE_TICKS} ticks by the firmware's {MIN_INTERVAL} to {MAX_INTERVAL}"
                "-tick intervals"
            )
        interval, add = best
        feed.add(now)
        moves.append((interval, n, add, flags))
        now = int(now + n * interval + add * n * (n - 1) // 2)
        i += n
    out = np.asarray(moves, dtype=np.int64).reshape(-1, 4)
    if out.size:
        out[-1, 3] |= FLAG_LAST
    return out


def move_due_ticks(moves: IntArray) -> IntArray:
    """When each move must be on the board: when the one before it ends [ticks from the
    start]; shape (K,)."""
    interval, count, add = (moves[:, c].astype(np.int64) for c in range(3))
    duration = count * interval + add * count * (count - 1) // 2
    return (np.cumsum(duration) - duration).astype(np.int64)


def check_feed(
    plan_axes: tuple[IntArray, IntArray],
    *,
    moves_per_s: float = LINK_MOVES_PER_S,
    queue_moves: int = BOARD_QUEUE_MOVES,
) -> None:
    """Check that the link can feed both axes' moves together (they share it; each axis has
    its own queue).

    Raises:
        LimitError: the moves of both axes, in the order they are due, outrun the two
            queues and the link.
    """
    due = sorted(int(t) for moves in plan_axes for t in move_due_ticks(moves).tolist())
    feed = _Feed(moves_per_s, 2 * queue_moves, "the plan (both axes)")
    for tick in due:
        feed.add(tick)


def expand_moves(moves: IntArray) -> tuple[IntArray, IntArray]:
    """The step times [ticks] and directions a list of moves produces, as the firmware runs it.

    An independent re-implementation of the firmware's rule, for checking plans.
    """
    now = 0
    times, dirs = [], []
    for interval, count, add, flags in moves:
        ival = int(interval)
        for _ in range(int(count)):
            now += ival
            if not flags & FLAG_DWELL:
                times.append(now)
                dirs.append(-1 if flags & FLAG_DIR else 1)
            ival += int(add)
    return np.asarray(times, dtype=np.int64), np.asarray(dirs, dtype=np.int64)


def plan_steps(
    config: StepperConfig,
    time_s: FloatArray,
    q_rad: FloatArray,
    *,
    moves_per_s: float = LINK_MOVES_PER_S,
    torque_limited: bool = False,
) -> StepPlan:
    """Check the limits, then plan both axes' steps and moves.

    Args:
        config: the stepper configuration.
        time_s: sample times, increasing, shape (N,) [s].
        q_rad: joint angles, shape (N, 2) [rad].
        moves_per_s: the moves the serial link carries [moves/s]: the plan is refused when
            it needs more than that beyond what the board's queues hold.
        torque_limited: the motion was timed by the torque law
            (:func:`hw.preflight.torque_limited`): its accelerations are held to the motors' torque
            (:func:`hw.preflight.check_torque`, which the caller runs) instead of the
            configuration's acceleration limits; every other limit still holds.

    Raises:
        LimitError: a sample breaks a limit of the configuration, or the moves come faster
            than the serial link can feed them (found while they are made).
    """
    check_limits(config, time_s, q_rad, acceleration=not torque_limited)
    axes = []
    for j, ax in enumerate(config.axes):
        s = radians_to_steps(ax, q_rad[:, j])
        t, dirs = _step_events(time_s, s)
        # Planned ticks from the start; at least MIN_INTERVAL after the start and apart.
        ticks = np.round(t * TICK_HZ).astype(np.int64)
        ticks = np.maximum(ticks, MIN_INTERVAL)
        for k in range(1, ticks.size):
            ticks[k] = max(ticks[k], ticks[k - 1] + MIN_INTERVAL)
        axes.append(
            AxisPlan(
                config=ax,
                start_steps=round(s[0]),
                end_steps=round(s[-1]),
                step_ticks=ticks,
                step_dirs=dirs,
                moves=compress_moves(ticks, dirs, moves_per_s=moves_per_s, label=f"the {ax.name}"),
            )
        )
    check_feed((axes[0].moves, axes[1].moves), moves_per_s=moves_per_s)
    return StepPlan((axes[0], axes[1]), float(time_s[-1]))


def rest_to_rest(
    config: StepperConfig, q0_rad: FloatArray, q1_rad: FloatArray, share: float = 0.4
) -> tuple[FloatArray, FloatArray]:
    """A smooth joint-space move from rest to rest, at ``share`` of the speed limits.

    Each joint follows s(u) = 3u^2 - 2u^3 (peak speed 1.5 dq/T, peak acceleration 6 dq/T^2).

    Returns:
        (time_s, q_rad): sample times, shape (N,) [s], and joint angles, shape (N, 2) [rad].
    """
    q0, q1 = np.asarray(q0_rad, dtype=float), np.asarray(q1_rad, dtype=float)
    dq = np.abs(q1 - q0)
    vmax = share * np.array([ax.max_velocity_rad_s for ax in config.axes])
    amax = share * np.array([ax.max_acceleration_rad_s2 for ax in config.axes])
    duration = float(max((1.5 * dq / vmax).max(), np.sqrt((6 * dq / amax).max()), 0.1))
    t = np.linspace(0.0, duration, max(int(duration / 0.01), 2) + 1)
    u = t / duration
    shape = 3 * u**2 - 2 * u**3
    return t, q0 + shape[:, None] * (q1 - q0)
