"""The simulated UNO: the firmware running in simavr behind a pty, with its pin log."""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np
from numpy.typing import NDArray

from hw.build import ELF, SIMULATOR, build_all
from hw.errors import HardwareError

__all__ = ["PinLog", "SimulatedUno", "read_pin_log"]

F_CPU = 16_000_000
PIN_STEP = (4, 6)
PIN_DIR = (5, 7)
PIN_ENABLE = 8
PIN_RESET = 255
RECORD = np.dtype([("cycle", "<u8"), ("pin", "u1"), ("level", "u1")])


@dataclass(frozen=True)
class PinLog:
    """STEP pulses the simulated board emitted, per axis.

    Attributes:
        step_us: time of each STEP rising edge, per axis [us of simulated time].
        step_dirs: +1, or -1 where DIR was high at that edge, per axis.
        resets: times of MCU resets [us].
    """

    step_us: tuple[NDArray[np.float64], NDArray[np.float64]]
    step_dirs: tuple[NDArray[np.int64], NDArray[np.int64]]
    resets: NDArray[np.float64]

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
    resets = rec["cycle"][rec["pin"] == PIN_RESET] / (F_CPU / 1e6)
    return PinLog((step_us[0], step_us[1]), (step_dirs[0], step_dirs[1]), resets.astype(float))


class SimulatedUno:
    """Start the firmware in simavr; ``port`` is the pty a host opens like a serial port.

    Use as a context manager; :meth:`pins` reads the pin log once the simulator stopped.
    """

    def __init__(
        self, *, firmware: Path = ELF, fast: bool = False, log_dir: Path | None = None
    ) -> None:
        build_all(quiet=True)
        self._tmp = None if log_dir else tempfile.TemporaryDirectory(prefix="planar2r-sim-")
        folder = log_dir or Path(self._tmp.name)  # type: ignore[union-attr]
        self.pin_log = folder / "pins.bin"
        cmd = [str(SIMULATOR), str(firmware), str(self.pin_log)] + (["--fast"] if fast else [])
        # Its own session: a Ctrl-C meant for the host must not end the simulated board.
        self.process = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
        )
        assert self.process.stdout is not None
        for line in self.process.stdout:
            if line.startswith("PTY "):
                self.port = line.split(maxsplit=1)[1].strip()
                break
        else:
            err = self.process.stderr.read() if self.process.stderr else ""
            raise HardwareError(f"the simulator did not start: {err.strip()}")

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
