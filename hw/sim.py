"""The simulated UNO: the firmware running in simavr behind a pty, with its pin log."""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType

import numpy as np
from numpy.typing import NDArray

from hw.build import ELF, SIMULATOR, build_all
from hw.config import StepperConfig, load_config, radians_to_steps
from hw.errors import HardwareError

__all__ = ["PinLog", "SimulatedUno", "arm_arguments", "read_pin_log", "switch_steps"]

F_CPU = 16_000_000
PIN_STEP = (4, 6)
PIN_DIR = (5, 7)
PIN_ENABLE = 8
PIN_ESTOP = 2
PIN_UART_RX = 254
PIN_PARENT_GONE = 253
PIN_RESET = 255
RECORD = np.dtype([("cycle", "<u8"), ("pin", "u1"), ("level", "u1")])


@dataclass(frozen=True)
class PinLog:
    """STEP pulses the simulated board emitted, per axis.

    Attributes:
        step_us: time of each STEP rising edge, per axis [us of simulated time].
        step_dirs: +1, or -1 where DIR was high at that edge, per axis.
        resets: times of MCU resets [us].
        enable_us: times of the ENABLE pin's edges [us]; enable_levels their levels (0: on).
        estop_us: times the simulator switched the e-stop input; estop_levels (1: pressed).
        rx_us: times bytes were handed to the board's UART [us]; rx_bytes those bytes.
        parent_gone_us: when the simulator found its parent gone [us], or None.
    """

    step_us: tuple[NDArray[np.float64], NDArray[np.float64]]
    step_dirs: tuple[NDArray[np.int64], NDArray[np.int64]]
    resets: NDArray[np.float64]
    enable_us: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    enable_levels: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    estop_us: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    estop_levels: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    rx_us: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    rx_bytes: bytes = b""
    parent_gone_us: float | None = None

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

    def pick(pin: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        sel = rec["pin"] == pin
        return us[sel].astype(float), rec["level"][sel].astype(np.int64)

    gone = us[rec["pin"] == PIN_PARENT_GONE]
    en_us, en_levels = pick(PIN_ENABLE)
    es_us, es_levels = pick(PIN_ESTOP)
    rx_us, rx_levels = pick(PIN_UART_RX)
    return PinLog(
        (step_us[0], step_us[1]),
        (step_dirs[0], step_dirs[1]),
        us[rec["pin"] == PIN_RESET].astype(float),
        en_us,
        en_levels,
        es_us,
        es_levels,
        rx_us,
        bytes(rx_levels.astype(np.uint8)),
        float(gone[0]) if gone.size else None,
    )


def switch_steps(config: StepperConfig) -> list[tuple[int, int, int, int]]:
    """The simulated switches of a configuration: (axis, pin, trip position [steps], side).

    The simulated arm's position is the joint angle in steps; each switch trips where the
    configuration says (its home offset), on the side of its home direction.
    """
    out = []
    for a, ax in enumerate(config.axes):
        h = ax.homing
        if h is not None:
            trip = round(float(radians_to_steps(ax, h.offset_rad)))
            side = 1 if h.direction * ax.steps_per_rad > 0 else -1
            out.append((a, h.pin, trip, side))
    return out


def arm_arguments(start_steps: tuple[int, int], config: StepperConfig | None) -> list[str]:
    """``uno_sim``'s options for the simulated arm: where each axis starts [steps] and the
    endstop switches of ``config`` (the default configuration's when None)."""
    args = []
    for axis, steps in enumerate(start_steps):
        args += ["--start", f"{axis}:{steps}"]
    for axis, pin, trip, side in switch_steps(config or load_config()):
        args += ["--endstop", f"{axis}:{pin}:{trip}:{side}"]
    return args


class SimulatedUno:
    """Start the firmware in simavr; ``port`` is the pty a host opens like a serial port.

    Use as a context manager; :meth:`pins` reads the pin log once the simulator stopped.
    The simulated arm stands at ``start_steps`` (the joint angles in steps, kept across
    resets) and has the endstop switches of ``config`` (the default configuration's).
    ``log_dir`` (or the PLANAR2R_SIM_LOG_DIR variable) keeps the pin log there.
    """

    def __init__(
        self,
        *,
        firmware: Path = ELF,
        fast: bool = False,
        log_dir: Path | None = None,
        start_steps: tuple[int, int] = (0, 0),
        config: StepperConfig | None = None,
    ) -> None:
        build_all(quiet=True)
        env_dir = os.environ.get("PLANAR2R_SIM_LOG_DIR")
        log_dir = log_dir or (Path(env_dir) if env_dir else None)
        self._tmp = None if log_dir else tempfile.TemporaryDirectory(prefix="planar2r-sim-")
        folder = log_dir or Path(self._tmp.name)  # type: ignore[union-attr]
        self.pin_log = folder / "pins.bin"
        cmd = [str(SIMULATOR), str(firmware), str(self.pin_log)] + (["--fast"] if fast else [])
        cmd += arm_arguments(start_steps, config)
        # simavr's own messages go to a file: a pipe nobody reads fills up and then blocks
        # the whole simulation in its logger (seen after a few thousand frames).
        self.sim_log = folder / "sim.log"
        # Its own session: a Ctrl-C meant for the host must not end the simulated board.
        with self.sim_log.open("wb") as err_file:
            self.process = subprocess.Popen(
                cmd, stdout=subprocess.PIPE, stderr=err_file, text=True, start_new_session=True
            )
        assert self.process.stdout is not None
        for line in self.process.stdout:
            if line.startswith("PTY "):
                self.port = line.split(maxsplit=1)[1].strip()
                break
        else:
            self.process.wait()
            err = self.sim_log.read_text(errors="replace")
            raise HardwareError(f"the simulator did not start: {err.strip()}")

    @property
    def pid(self) -> int:
        """The simulator's process id."""
        return self.process.pid

    def toggle_estop(self) -> None:
        """Press the e-stop button, or release it if pressed."""
        self.process.send_signal(signal.SIGUSR2)

    def reset(self) -> None:
        """Reset the simulated MCU, as a press on the UNO's reset button would."""
        self.process.send_signal(signal.SIGUSR1)

    def close(self) -> None:
        """Stop the simulator and flush its pin log."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        for stream in (self.process.stdout, self.process.stderr):
            if stream:
                stream.close()

    def pins(self) -> PinLog:
        """The pin log so far (call after :meth:`close` for all of it)."""
        return read_pin_log(self.pin_log)

    def __enter__(self) -> SimulatedUno:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
        if self._tmp is not None and os.environ.get("PLANAR2R_KEEP_SIM") is None:
            self._tmp.cleanup()
