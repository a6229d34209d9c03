"""The simulator's pin log: every STEP, DIR and ENABLE edge with its cycle count, read back.

``uno_sim`` writes 10-byte little-endian records (cycle u64, pin u8, level u8); see
``uno_sim/uno_sim.c`` for the pin numbers. :func:`read_pin_log` turns them into the STEP
pulses per axis, and :func:`run_start_us` and :func:`timing_errors_us` line those pulses up
with the plan they came from.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hw.plan import TICK_HZ, StepPlan

__all__ = [
    "F_CPU",
    "PIN_DIR",
    "PIN_RESET",
    "PIN_STEP",
    "RECORD",
    "PinLog",
    "last_run",
    "read_pin_log",
    "run_start_us",
    "timing_errors_us",
]

F_CPU = 16_000_000  # the simulated MCU's clock [Hz]
PIN_STEP = (4, 6)
PIN_DIR = (5, 7)
PIN_ENABLE = 8
PIN_ESTOP = 2
PIN_UART_RX = 254
PIN_PARENT_GONE = 253
PIN_STALL = 252
PIN_RESET = 255
RECORD = np.dtype([("cycle", "<u8"), ("pin", "u1"), ("level", "u1")])
US_PER_TICK = 1e6 / TICK_HZ  # the firmware's timer tick [us]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class PinLog:
    """STEP pulses the simulated board emitted, per axis.

    Attributes:
        step_us: time of each STEP rising edge, per axis [us of simulated time].
        step_dirs: +1, or -1 where DIR was high at that edge, per axis.
        resets: times of MCU resets [us]; reset_levels 0 for the simulator's own (a signal,
            a port's DTR line), 1 for the MCU's hardware watchdog.
        enable_us: times of the ENABLE pin's edges [us]; enable_levels their levels (0: on).
        estop_us: times the simulator switched the e-stop input; estop_levels (1: pressed).
        rx_us: times bytes were handed to the board's UART [us]; rx_bytes those bytes.
        parent_gone_us: when the simulator found its parent gone [us], or None.
        stall_us: when a line stall (``uno_sim --stall``) began (stall_levels 1) and ended
            (0) [us].
    """

    step_us: tuple[FloatArray, FloatArray]
    step_dirs: tuple[IntArray, IntArray]
    resets: FloatArray
    enable_us: FloatArray = field(default_factory=lambda: np.zeros(0))
    enable_levels: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    estop_us: FloatArray = field(default_factory=lambda: np.zeros(0))
    estop_levels: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    rx_us: FloatArray = field(default_factory=lambda: np.zeros(0))
    rx_bytes: bytes = b""
    parent_gone_us: float | None = None
    reset_levels: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    stall_us: FloatArray = field(default_factory=lambda: np.zeros(0))
    stall_levels: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))

    def net_steps(self, axis: int) -> int:
        """Signed step count of an axis [micro-steps]."""
        return int(self.step_dirs[axis].sum())


def read_pin_log(path: Path) -> PinLog:
    """Parse the simulator's pin log: rising STEP edges with the DIR level at that moment."""
    rec = np.fromfile(path, dtype=RECORD)
    step_us, step_dirs = [], []
    for axis in (0, 1):
        dir_level = 0
        times, dirs = [], []
        for cycle, pin, level in rec[
            np.isin(rec["pin"], (PIN_STEP[axis], PIN_DIR[axis], PIN_RESET))
        ]:
            if pin == PIN_DIR[axis]:
                dir_level = int(level)
            elif pin == PIN_RESET:
                dir_level = 0
            elif level == 1:
                times.append(cycle / (F_CPU / 1e6))
                dirs.append(-1 if dir_level else 1)
        step_us.append(np.asarray(times, dtype=float))
        step_dirs.append(np.asarray(dirs, dtype=np.int64))
    us = rec["cycle"] / (F_CPU / 1e6)

    def pick(pin: int) -> tuple[FloatArray, IntArray]:
        sel = rec["pin"] == pin
        return us[sel].astype(float), rec["level"][sel].astype(np.int64)

    gone = us[rec["pin"] == PIN_PARENT_GONE]
    en_us, en_levels = pick(PIN_ENABLE)
    es_us, es_levels = pick(PIN_ESTOP)
    rx_us, rx_levels = pick(PIN_UART_RX)
    reset_us, reset_levels = pick(PIN_RESET)
    stall_us, stall_levels = pick(PIN_STALL)
    return PinLog(
        (step_us[0], step_us[1]),
        (step_dirs[0], step_dirs[1]),
        reset_us,
        en_us,
        en_levels,
        es_us,
        es_levels,
        rx_us,
        bytes(rx_levels.astype(np.uint8)),
        float(gone[0]) if gone.size else None,
        reset_levels,
        stall_us,
        stall_levels,
    )


def last_run(pins: PinLog) -> tuple[tuple[FloatArray, FloatArray], tuple[IntArray, IntArray]]:
    """The STEP edges after the last reset (a flash or a port open resets the board):
    (times [us], directions) per axis."""
    since = pins.resets.max() if pins.resets.size else -np.inf
    keep = [pins.step_us[a] > since for a in (0, 1)]
    times = (pins.step_us[0][keep[0]], pins.step_us[1][keep[1]])
    dirs = (pins.step_dirs[0][keep[0]], pins.step_dirs[1][keep[1]])
    return times, dirs


def run_start_us(plan: StepPlan, pins: PinLog) -> float:
    """Pin-log time of the run's start [us]: the first logged edge since the last reset less
    its planned time, on the axis whose first step is planned earliest. Without a step on
    either axis, the last reset (or 0)."""
    times, _ = last_run(pins)
    axes = [a for a in (0, 1) if plan.axes[a].step_ticks.size and times[a].size]
    if not axes:
        return float(pins.resets.max()) if pins.resets.size else 0.0
    a = min(axes, key=lambda k: int(plan.axes[k].step_ticks[0]))
    return float(times[a][0] - plan.axes[a].step_ticks[0] * US_PER_TICK)


def timing_errors_us(plan: StepPlan, pins: PinLog) -> tuple[FloatArray, FloatArray]:
    """Each pulse logged since the last reset minus its planned time [us], per axis, both
    axes aligned by one offset, :func:`run_start_us`. A pulse the plan does not have, or one
    missing, shows as arrays of different lengths: compare the counts first."""
    times, _ = last_run(pins)
    start = run_start_us(plan, pins)
    errors = []
    for a in (0, 1):
        n = min(times[a].size, plan.axes[a].step_ticks.size)
        errors.append(times[a][:n] - (plan.axes[a].step_ticks[:n] * US_PER_TICK + start))
    return errors[0], errors[1]
