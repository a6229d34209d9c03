"""The simulated UNO: the firmware running in simavr (``uno_sim``) behind a pty, with its
pin log. :class:`SimavrProcess` starts and supervises one ``uno_sim``; :class:`SimulatedUno`
is the board with the firmware already in its flash, ``hw.optiboot.BootloaderUno`` the board
as it comes, with Optiboot."""

from __future__ import annotations

import os
import signal
import subprocess
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Self

from hw.build import ELF, SIMULATOR, build_all
from hw.config import StepperConfig, load_config, radians_to_steps
from hw.errors import HardwareError
from hw.faults import FaultCounts, FaultSchedule, parse_fault_report
from hw.pinlog import PinLog, read_pin_log

__all__ = ["SimavrProcess", "SimulatedUno", "arm_arguments", "switch_steps"]

MAX_SPEED = 4.0  # the host feeds frames at this multiple of the line's rate: keep it small
STOP_TIMEOUT_S = 5.0  # how long a SIGTERMed simulator may take to flush its log and end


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


class SimavrProcess:
    """One ``uno_sim`` process: started, its pty read from its output, stopped on close.

    Use as a context manager; :meth:`pins` reads the pin log once the simulator stopped.
    The pin log (``pins.bin``) and simavr's own messages (``sim.log``) go to ``log_dir``,
    else to the folder named by the PLANAR2R_SIM_LOG_DIR variable, else to a temporary one
    (kept when PLANAR2R_KEEP_SIM is set).

    Args:
        firmware: the ELF in the MCU's flash, or "-" for none (only with a bootloader).
        options: ``uno_sim``'s options after the firmware and the pin log.
        log_dir: where the logs go.
        prefix: the temporary folder's name prefix.

    Raises:
        HardwareError: the simulator ended before it named its pty; says what it wrote.
    """

    def __init__(
        self, firmware: str, options: list[str], *, log_dir: Path | None, prefix: str
    ) -> None:
        build_all(quiet=True)
        env_dir = os.environ.get("PLANAR2R_SIM_LOG_DIR")
        log_dir = log_dir or (Path(env_dir) if env_dir else None)
        self._tmp = None if log_dir else tempfile.TemporaryDirectory(prefix=prefix)
        folder = log_dir or Path(self._tmp.name)  # type: ignore[union-attr]
        self.pin_log = folder / "pins.bin"
        self.sim_log = folder / "sim.log"
        cmd = [str(SIMULATOR), firmware, str(self.pin_log), *options]
        # simavr's own messages go to a file: a pipe nobody reads fills up and then blocks
        # the whole simulation in its logger (seen after a few thousand frames).
        # Its own session: a Ctrl-C meant for the host must not end the simulated board.
        with self.sim_log.open("wb") as err_file:
            self.process = subprocess.Popen(
                cmd, stdout=subprocess.PIPE, stderr=err_file, text=True, start_new_session=True
            )
        assert self.process.stdout is not None
        for line in self.process.stdout:  # simavr itself may print lines before ours
            if line.startswith("PTY "):
                self.port = line.split(maxsplit=1)[1].strip()
                break
        else:
            self.close()
            raise HardwareError(f"the simulator did not start: {self.stderr_text()}")

    @property
    def pid(self) -> int:
        """The simulator's process id."""
        return self.process.pid

    def stderr_text(self) -> str:
        """What the simulator wrote to stderr so far."""
        return self.sim_log.read_text(errors="replace").strip()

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
                self.process.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stdout:
            self.process.stdout.close()

    def pins(self) -> PinLog:
        """The pin log so far (call after :meth:`close` for all of it)."""
        return read_pin_log(self.pin_log)

    def fault_counts(self) -> dict[int, FaultCounts]:
        """The bytes each direction carried and the faults among them, by direction
        (hw.faults.HOST, BOARD), as the simulator reports them when it ends: call after
        :meth:`close`. Empty without a fault schedule."""
        return parse_fault_report(self.stderr_text())

    def __enter__(self) -> Self:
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


class SimulatedUno(SimavrProcess):
    """The firmware in simavr; ``port`` is the pty a host opens like a serial port.

    The simulated arm stands at ``start_steps`` (the joint angles in steps, kept across
    resets) and has the endstop switches of ``config`` (the default configuration's).
    ``speed`` runs simulated time that many times as fast as the wall clock (1: real time,
    what the host's time-outs and the board's watchdog are set for; more only where the
    host's timing is not what is tested).

    The line and the arm can be made to fail, each on a fixed schedule (see ``uno_sim``):
    ``faults`` corrupts, drops and duplicates bytes both ways; ``stall`` (host byte index,
    ms) holds the host's bytes back for that long of simulated time from that byte on;
    ``estop_at`` (axis, steps, n) presses the e-stop when a step brings the axis to that
    position for the n-th time; ``glitch`` (axis, steps, n, us) makes the axis' switch read
    triggered for that long [us] when a step brings the axis there for the n-th time.
    """

    def __init__(
        self,
        *,
        firmware: Path = ELF,
        speed: float = 1.0,
        log_dir: Path | None = None,
        start_steps: tuple[int, int] = (0, 0),
        config: StepperConfig | None = None,
        faults: FaultSchedule | None = None,
        stall: tuple[int, int] | None = None,
        estop_at: tuple[int, int, int] | None = None,
        glitch: tuple[int, int, int, int] | None = None,
    ) -> None:
        if not 0 < speed <= MAX_SPEED:
            raise ValueError(f"simulator speed must be in (0, {MAX_SPEED:g}], got {speed!r}")
        options = ([] if speed == 1.0 else ["--speed", repr(float(speed))]) + arm_arguments(
            start_steps, config
        )
        if faults is not None:
            options += faults.option()
        if stall is not None:
            options += ["--stall", f"{stall[0]}:{stall[1]}"]
        if estop_at is not None:
            options += ["--estop-at", ":".join(map(str, estop_at))]
        if glitch is not None:
            options += ["--glitch", ":".join(map(str, glitch))]
        super().__init__(str(firmware), options, log_dir=log_dir, prefix="planar2r-sim-")
