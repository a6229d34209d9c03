"""What the hardware tests set up around the simulated board: a configuration with faster
homing, a session opened without a reset, a trajectory's step plan, and
``hw.replay`` in a subprocess."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from harness.core.trajectory import load_trajectory
from hw.config import StepperConfig, load_config
from hw.link import Link
from hw.plan import StepPlan, plan_steps
from hw.session import Port, open_port, start_session
from hw.simulator import SimavrProcess
from tests.conftest import ROOT

CONFIG = load_config()

# The simulated board's clock against real time in tests where the host's timing is not
# what is tested (a run's pulses, the twin, the sequence of a user's commands): the pulses
# are checked in simulated time, so they are as exact at 3x, and the host must still keep
# the board fed. The board's watchdog and idle times are scaled with it (FAST_CONFIG,
# edited_config's clock_speed), so that the host has a real board's wall-clock margins.
# Tests of watchdogs, stalls, faults and stops run at 1x.
FAST_SIM = 3.0
FAST_CONFIG = CONFIG.at_clock_speed(FAST_SIM)


def edited_config(folder: Path, *, fast_homing: bool = False, clock_speed: float = 1.0) -> Path:
    """The default configuration, written into ``folder``, with (``fast_homing``) faster
    homing, so that homing tests are short, and the board's times scaled for a simulated
    clock of ``clock_speed`` (see :data:`FAST_SIM`). At 1x the watchdog stays the real 250 ms."""
    text = (ROOT / "hw" / "steppers.toml").read_text()
    scaled = CONFIG.at_clock_speed(clock_speed)
    for key, old, new in (
        ("watchdog_ms", CONFIG.watchdog_ms, scaled.watchdog_ms),
        ("idle_disable_ms", CONFIG.idle_disable_ms, scaled.idle_disable_ms),
    ):
        assert f"{key} = {old}" in text, key
        text = text.replace(f"{key} = {old}", f"{key} = {new}")
    if fast_homing:
        text = (
            text.replace("home_fast_rad_s = 0.5", "home_fast_rad_s = 2.0")
            .replace("home_fast_rad_s = 0.6", "home_fast_rad_s = 3.0")
            .replace("home_slow_rad_s = 0.1", "home_slow_rad_s = 1.0")
        )
    path = folder / ("fast.toml" if fast_homing else "default.toml")
    path.write_text(text)
    return path


def session(sim: SimavrProcess, config: StepperConfig = CONFIG) -> tuple[Port, Link]:
    """The port and a link with an open, configured session, the board not reset first."""
    opened = start_session(open_port(sim.port, config.baud), config)
    return opened.stream, opened.link


def step_plan(trajectory: Path, config: StepperConfig = CONFIG) -> StepPlan:
    """The step plan of a trajectory file, as ``hw.replay`` makes it."""
    planned = load_trajectory(trajectory)
    return plan_steps(config, planned.time_s, planned.q_rad)


def default_sigint() -> None:
    """For a child process that a test interrupts: Ctrl-C (SIGINT) as a terminal delivers it.
    A suite started in the background (``make test &``) ignores SIGINT, and its children
    would inherit that."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_replay(trajectory: Path, log_dir: Path, *, stderr: int) -> subprocess.Popen[str]:
    """``python -m hw.replay TRAJECTORY --sim --quiet`` in a subprocess, unbuffered, its
    simulator's pin log in ``log_dir``; its stdout is a pipe, its stderr ``stderr``."""
    return subprocess.Popen(
        [sys.executable, "-m", "hw.replay", str(trajectory), "--sim", "--quiet"],
        cwd=ROOT,
        env={**os.environ, "PYTHONUNBUFFERED": "1", "PLANAR2R_SIM_LOG_DIR": str(log_dir)},
        stdout=subprocess.PIPE,
        stderr=stderr,
        text=True,
        preexec_fn=default_sigint,
    )
