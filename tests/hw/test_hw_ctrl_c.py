"""Ctrl-C while the arm moves outside a run (homing in ``hw.replay --home``, a jog): both
axes stop at the stop bytes, the counters are read back, one line, exit status 130.

Each test runs the command line in a subprocess against its own simulated UNO, waits on the
pin log until the arm moves, sends SIGINT and reads the STEP pulses the board made."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from hw.config import radians_to_steps
from hw.pinlog import read_pin_log
from tests.conftest import ROOT
from tests.hw.simboard import CONFIG, default_sigint
from tests.hw.simwait import DEADLINE_S, stop_bytes_taken_us, wait_for_log


def _interrupt(argv: list[str], log_dir: Path, moving_axis: int, pulses: int) -> tuple[str, str]:
    """Run ``python -m ARGV --sim`` with its pin log in ``log_dir``; once ``moving_axis`` made
    ``pulses`` STEP pulses, send SIGINT. Returns stdout and stderr; the exit status must be
    130."""
    proc = subprocess.Popen(
        [sys.executable, "-m", *argv, "--sim"],
        cwd=ROOT,
        env={**os.environ, "PYTHONUNBUFFERED": "1", "PLANAR2R_SIM_LOG_DIR": str(log_dir)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    try:
        wait_for_log(
            log_dir / "pins.bin",
            lambda pins: pins.step_us[moving_axis].size >= pulses,
            f"{pulses} pulses of axis {moving_axis}",
            proc=proc,
        )
        proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=DEADLINE_S)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"no end within {DEADLINE_S:g} s of the Ctrl-C") from None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, (proc.returncode, out, err)
    assert "Traceback" not in err, err
    return out, err


def _counted(err: str) -> tuple[int, int]:
    """The counters the one line of stderr reports."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    found = re.search(r"the board counted \((-?\d+), (-?\d+)\) steps", lines[0])
    assert found is not None, err
    return int(found.group(1)), int(found.group(2))


def _check_stopped_at_the_stop_bytes(log: Path, axis: int, interval_us: float) -> None:
    """Every pulse of both axes came before the board acted on the stop bytes (its receive
    interrupt stops both timers first), and ``axis`` was still stepping then: its last pulse
    is within two of its step intervals of the stop."""
    pins = read_pin_log(log)
    stop_us = stop_bytes_taken_us(pins)
    assert stop_us is not None, "the board never acted on the stop bytes"
    for a in (0, 1):
        if pins.step_us[a].size:
            assert pins.step_us[a][-1] < stop_us, (a, pins.step_us[a][-1] - stop_us)
    assert stop_us - pins.step_us[axis][-1] < 2 * interval_us


def test_ctrl_c_while_replay_homes_stops_both_axes_and_reads_the_counters(
    planned, tmp_path
) -> None:
    elbow = CONFIG.axes[1]
    assert elbow.homing is not None
    # The shoulder homes in about a second; the elbow's fast approach then takes seconds.
    _, err = _interrupt(
        ["hw.replay", str(planned["case1_bezier"]), "--home", "--quiet"], tmp_path, 1, 100
    )
    fast_us = 1e6 / (elbow.homing.fast_rad_s * abs(elbow.steps_per_rad))
    _check_stopped_at_the_stop_bytes(tmp_path / "pins.bin", 1, fast_us)
    pins = read_pin_log(tmp_path / "pins.bin")
    shoulder_home = CONFIG.axes[0].homing
    assert shoulder_home is not None
    # Read back: the shoulder stands at its home offset, the elbow where its pulses took it
    # from the counter's boot value (the simulated arm starts at 0 steps).
    assert _counted(err) == (
        round(float(radians_to_steps(CONFIG.axes[0], shoulder_home.offset_rad))),
        pins.net_steps(1),
    )
    assert pins.net_steps(1) < 0 and pins.step_us[1].size < 1000  # mid-approach, not done


def test_ctrl_c_during_a_jog_stops_both_axes_and_reads_the_counters(tmp_path) -> None:
    _, err = _interrupt(["hw.jog", "elbow", "1.0", "--at", "0.5", "0.0"], tmp_path, 1, 60)
    pins = read_pin_log(tmp_path / "pins.bin")
    elbow = CONFIG.axes[1]
    # Early in the move the elbow speeds up: its next interval is shorter than its last.
    last_interval_us = float(np.diff(pins.step_us[1])[-1])
    _check_stopped_at_the_stop_bytes(tmp_path / "pins.bin", 1, last_interval_us)
    start = round(float(radians_to_steps(CONFIG.axes[0], 0.5)))  # --at set the counters
    assert _counted(err) == (start, pins.net_steps(1))
    whole = round(float(radians_to_steps(elbow, 1.0)))
    assert 60 <= pins.net_steps(1) < whole and pins.step_us[0].size == 0
