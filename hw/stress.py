"""Both axes at a high step rate in the simulated UNO: the timing error of every pulse.

``python -m hw.stress`` ramps both axes to 10 kHz together, holds, and ramps down, streams
the plan through the reliable link, and compares each STEP pulse the simulator logged with
its planned time. Written to results/hw_stress.md by ``make benchmark``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.core.atomic import write_atomic
from hw.command import run_command
from hw.config import load_config
from hw.native import fuzz_frames
from hw.pinlog import FloatArray, PinLog, timing_errors_us
from hw.plan import TICK_HZ, AxisPlan, StepPlan, compress_moves
from hw.protocol import cmd_set_position
from hw.runner import RunReport, run_plan
from hw.session import open_session

__all__ = [
    "StressResult",
    "build_parser",
    "main",
    "ramp_plan",
    "report",
    "run",
    "run_stress",
]


def _ramp_ticks(rate_hz: float, ramp_s: float, hold_s: float) -> np.ndarray:
    """Step times [ticks] of a trapezoidal speed profile peaking at rate_hz."""
    accel = rate_hz / ramp_s  # [steps/s^2]
    n_ramp = int(0.5 * accel * ramp_s**2)
    n_hold = int(rate_hz * hold_s)
    k = np.arange(1, n_ramp + 1)
    up = np.sqrt(2.0 * k / accel)
    hold = ramp_s + np.arange(1, n_hold + 1) / rate_hz
    t_end_hold = ramp_s + n_hold / rate_hz
    down = t_end_hold + ramp_s - up[::-1]
    times = np.concatenate([up, hold, down[1:]])
    return np.round(times * TICK_HZ).astype(np.int64)


def ramp_plan(rate_hz: float = 10_000.0, ramp_s: float = 0.2, hold_s: float = 0.6) -> StepPlan:
    """Both axes: the same trapezoidal profile, the elbow in the negative direction."""
    config = load_config()
    ticks = _ramp_ticks(rate_hz, ramp_s, hold_s)
    axes = []
    for j, sign in ((0, 1), (1, -1)):
        dirs = np.full(ticks.size, sign, dtype=np.int64)
        axes.append(
            AxisPlan(config.axes[j], 0, sign * ticks.size, ticks, dirs, compress_moves(ticks, dirs))
        )
    return StepPlan((axes[0], axes[1]), float(ticks[-1] / TICK_HZ))


@dataclass(frozen=True)
class StressResult:
    """What one stress run measured."""

    plan: StepPlan
    report: RunReport
    pins: PinLog
    errors_us: tuple[FloatArray, FloatArray]


def run_stress(plan: StepPlan) -> StressResult:
    """Stream ``plan`` into a fresh simulated UNO and measure every pulse."""
    # The ramp runs thousands of steps one way: wide limits, no switches in the way.
    config = load_config()
    wide = (-1e3, 1e3)
    s = dataclasses.replace(config.axes[0], angle_limits_rad=wide, homing=None)
    e = dataclasses.replace(config.axes[1], angle_limits_rad=wide, homing=None)
    config = dataclasses.replace(config, axes=(s, e))
    with open_session(config, simulate=True) as session:
        session.link.call(cmd_set_position(0, 0))
        report = run_plan(session.link, plan)
        pins = session.finish_simulation()
    return StressResult(plan, report, pins, timing_errors_us(plan, pins))


def report(result: StressResult, rate_hz: float) -> tuple[str, bool]:
    """The Markdown report of a stress run, and whether every pulse came and the counts are
    exact."""
    plan = result.plan
    lines = ["# Firmware in the simulator: both axes at a high step rate", ""]
    lines.append(
        f"Both axes ramp to {rate_hz:g} steps/s together in 0.2 s, hold 0.6 s and ramp down "
        f"({plan.axes[0].step_ticks.size} steps each, {len(plan.axes[0].moves)} and "
        f"{len(plan.axes[1].moves)} moves), streamed at 250000 baud into the firmware in simavr."
    )
    lines.append("")
    lines.append(
        "| axis | pulses logged / planned | net steps counted / commanded | "
        "largest timing error [us] | 99th percentile [us] |"
    )
    lines.append("| --- | ---: | ---: | ---: | ---: |")
    ok = result.report.exact
    for a, name in enumerate(("shoulder", "elbow")):
        err = np.abs(result.errors_us[a]) if result.errors_us[a].size else np.zeros(1)
        lines.append(
            f"| {name} | {result.pins.step_us[a].size} / {plan.axes[a].step_ticks.size} | "
            f"{result.pins.net_steps(a)} / {plan.axes[a].end_steps} | {err.max():.2f} | "
            f"{np.percentile(err, 99):.2f} |"
        )
        ok &= result.pins.step_us[a].size == plan.axes[a].step_ticks.size
    lines += [
        "",
        f"Board counters {result.report.final.position_steps}, state "
        f"{result.report.final.state}, underrun {result.report.final.underrun}; "
        f"{result.report.resends} frames resent.",
        "",
    ]
    return "\n".join(lines), ok


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m hw.stress``."""
    parser = argparse.ArgumentParser(prog="python -m hw.stress")
    parser.add_argument("--rate", type=float, default=10_000.0, help="peak step rate [Hz]")
    parser.add_argument("--out", default="results/hw_stress.md")
    parser.add_argument(
        "--fuzz", type=int, metavar="N", help="instead: N damaged frames through the parser"
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Everything after parsing: the fuzz (``--fuzz``), or the stress run and its report."""
    if args.fuzz:
        t0 = time.perf_counter()
        damaged, accepted = fuzz_frames(args.fuzz)
        print(
            f"{damaged} damaged frames through the firmware's parser (CRC-32, byte stuffing): "
            f"{accepted} accepted, in {time.perf_counter() - t0:.1f} s"
        )
        return 0 if accepted == 0 else 1
    text, ok = report(run_stress(ramp_plan(args.rate)), args.rate)
    print(text)
    write_atomic(Path(args.out), lambda p: Path(p).write_text(text, encoding="utf-8"))
    return 0 if ok else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Run the 10 kHz stress test and write its figures (or, with --fuzz N, the fuzz)."""
    args = build_parser().parse_args(argv)
    return run_command(lambda: run(args))


if __name__ == "__main__":
    sys.exit(main())
