"""Finding and opening the board, and opening a configured session with it or with the
simulated UNO: what every tool does before it moves anything.

:func:`open_session` picks the port (the one given, the simulated UNO, or the one board
plugged in), opens it and lets the board boot (:func:`open_board`, the one place that knows
the UNO's DTR reset), opens a session with IDENTIFY, checks that the board runs this host's
protocol, step timer rate and firmware build (:func:`check_build`), and sends the session's
settings (:func:`hw.runner.configure_board`): the firmware refuses motion until then.
"""

from __future__ import annotations

import errno
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Protocol

from hw import protocol as p
from hw.build import firmware_build_id
from hw.config import StepperConfig
from hw.errors import HardwareError, PortError, ProtocolError
from hw.faults import FaultSchedule
from hw.link import BoardInfo, Link, Stream
from hw.pinlog import PinLog
from hw.runner import configure_board
from hw.simulator import SimulatedUno

__all__ = [
    "BOARD_VIDS",
    "Port",
    "Reset",
    "Session",
    "check_build",
    "find_board",
    "open_board",
    "open_port",
    "open_session",
    "start_session",
]

#: USB vendor ids of UNOs and their clones: Arduino, Arduino.org, WCH CH340, FTDI.
BOARD_VIDS = {0x2341, 0x2A03, 0x1A86, 0x0403}
BOOT_WAIT_S = 2.5  # an UNO's bootloader listens about a second after the reset, then boots
SIM_BOOT_WAIT_S = 0.5  # a simulated board boots at once; its BOOT frame may be lost
IDENTIFY_TIMEOUT_S = 3.0
FAULT_SEED = 1  # the line faults' seed: a run with faults meets the same faults

#: Resets the board behind a port, as opening a real UNO's port does (a simulator's reset).
Reset = Callable[[], None]


class Port(Stream, Protocol):
    """An open serial port: what the link needs, and closing it (pyserial's Serial has it)."""

    def reset_input_buffer(self) -> None: ...

    def close(self) -> None: ...


def find_board() -> str:
    """The serial port of the one board plugged in.

    Raises:
        PortError: none or several found; the message lists the ports seen and the options.
    """
    from serial.tools import list_ports

    ports = list(list_ports.comports())
    boards = [port.device for port in ports if port.vid in BOARD_VIDS]
    if len(boards) == 1:
        return boards[0]
    seen = ", ".join(f"{port.device} ({port.description})" for port in ports) or "none"
    what = "no Arduino board found" if not boards else f"several boards found: {', '.join(boards)}"
    raise PortError(
        f"{what}; serial ports seen: {seen}. Use --port PORT to choose one, --sim to run "
        "against the simulated UNO, or --dry-run to see the plan without a board."
    )


def open_port(port: str, baud: int) -> Port:
    """Open a serial port for this program alone, non-blocking (pyserial's ``Serial``).

    Raises:
        PortError: the port does not exist, is busy, or this user may not open it (then
            the message says how to join the ``dialout`` group).
    """
    import serial

    try:
        # exclusive: a port another program holds is refused instead of shared.
        return serial.Serial(port, baud, timeout=0, write_timeout=2, exclusive=True)
    except (serial.SerialException, OSError) as e:
        # pyserial wraps the OSError of open(2) in a SerialException with its errno.
        if isinstance(e, PermissionError) or getattr(e, "errno", None) == errno.EACCES:
            raise PortError(
                f"{port}: permission denied; serial ports belong to the dialout group: add "
                "yourself to it with `sudo usermod -aG dialout $USER`, then log out and in "
                "again"
            ) from None
        busy = "lock" in str(e).lower() or "busy" in str(e).lower()
        what = "is busy (another program holds it)" if busy else "cannot be opened"
        raise PortError(f"{port} {what}: {e}") from None


def open_board(port: str, baud: int, reset: Reset | None = None) -> Port:
    """Open a board's port and let it boot.

    Opening the port pulls the UNO's DTR line, which resets it: the firmware then announces
    itself with a BOOT frame. This is the one place that knows that quirk. A simulated board
    is reset through ``reset`` instead; a board that does not reset sends nothing, and the
    wait ends after BOOT_WAIT_S.

    Raises:
        PortError: the port does not exist or is busy.
    """
    stream = open_port(port, baud)
    if reset is not None:
        stream.reset_input_buffer()
        reset()
    deadline = time.monotonic() + (SIM_BOOT_WAIT_S if reset is not None else BOOT_WAIT_S)
    parser = p.FrameParser()
    while time.monotonic() < deadline:
        data = stream.read(stream.in_waiting or 1)
        if any(f.payload[:1] == bytes([p.Rsp.BOOT]) for f in parser.feed(data)):
            break
        if not data:
            time.sleep(0.01)
    return stream


@dataclass(frozen=True)
class Session:
    """An open, configured session with a board.

    Attributes:
        link: the reliable link to the board, its session opened and configured.
        info: the board's IDENTIFY reply.
        stream: the port under the link.
        simulator: the simulated UNO behind the port, when :func:`open_session` started one.
    """

    link: Link
    info: BoardInfo
    stream: Port
    simulator: SimulatedUno | None = None

    def finish_simulation(self) -> PinLog:
        """Close the port and stop the simulator; returns its whole pin log.

        Raises:
            HardwareError: no simulator was started for this session.
        """
        if self.simulator is None:
            raise HardwareError("this session runs on no simulator: there is no pin log")
        self.stream.close()
        self.simulator.close()
        return self.simulator.pins()


def check_build(info: BoardInfo, expected_build_id: int | None) -> str | None:
    """Check the board's firmware build against the sources here.

    Args:
        info: the board's IDENTIFY reply.
        expected_build_id: the build id of the sources here (:func:`firmware_build_id`),
            or None when they are not here to hash.

    Returns:
        A warning when the build cannot be checked: the board reports no build id (0: built
        without ``hw/build.py``, as the Arduino IDE does), or the sources are missing; None
        when the ids agree.

    Raises:
        ProtocolError: the board runs another build: a firmware older or newer than the
            sources here, whose behaviour this host cannot vouch for.
    """
    if expected_build_id is None:
        return (
            f"warning: the firmware sources (hw/firmware/) are not here, so the board's build "
            f"0x{info.build_id:08x} cannot be checked against them"
        )
    if info.build_id == expected_build_id:
        return None
    if info.build_id == 0:
        return (
            "warning: the board's firmware reports no build id (it was built without "
            "hw/build.py, by the Arduino IDE perhaps), so this host cannot check it against "
            f"the sources here (build 0x{expected_build_id:08x}); `make flash` installs "
            "the checked build"
        )
    raise ProtocolError(
        f"the board runs firmware build 0x{info.build_id:08x}, the sources here are build "
        f"0x{expected_build_id:08x}: flash them with `make flash` (python -m hw.flash)"
    )


def start_session(
    stream: Port,
    config: StepperConfig,
    *,
    identify_timeout_s: float = IDENTIFY_TIMEOUT_S,
    say: Callable[[str], None] | None = None,
    expected_build_id: int | None = None,
) -> Session:
    """Open a session on an open port: IDENTIFY and the firmware's checks, then the
    session's settings.

    The board must speak this host's protocol, time steps at ``hw.plan.TICK_HZ`` and run
    the build of the sources here (:func:`check_build`; a board without a build id is only
    warned about, on stderr).

    Args:
        stream: the open port.
        config: the stepper configuration whose limits, times and switches are sent.
        identify_timeout_s: how long IDENTIFY may go unanswered [s].
        say: called with a line naming the board's firmware and protocol, or None.
        expected_build_id: the build the board must run; None: the build id of the
            firmware sources in this checkout.

    Raises:
        NoAnswerError: no answer in the planar2r protocol.
        ProtocolError: the board speaks another protocol version, times steps at another
            rate, runs another build, or refused a setting.
    """
    link = Link(stream)
    info = link.identify(timeout_s=identify_timeout_s)
    expected = expected_build_id
    if expected is None:
        try:
            expected = firmware_build_id()
        except OSError:
            expected = None  # an installed copy without the C sources: warned about
    warning = check_build(info, expected)
    if warning:
        print(warning, file=sys.stderr)
    if say:
        say(
            f"board: planar2r firmware {info.firmware_version}, protocol "
            f"{info.protocol_version}, build 0x{info.build_id:08x}"
        )
    configure_board(link, config)
    return Session(link, info, stream)


@contextmanager
def open_session(
    config: StepperConfig,
    *,
    port: str | None = None,
    simulate: bool = False,
    reset: Reset | None = None,
    faults: float = 0.0,
    log_dir: Path | None = None,
    sim_speed: float = 1.0,
    identify_timeout_s: float = IDENTIFY_TIMEOUT_S,
    say: Callable[[str], None] | None = None,
) -> Iterator[Session]:
    """Open a configured session with a board, or with a simulated UNO started for it.

    Everything opened is closed when the block ends (the port, the simulator).

    Args:
        config: the stepper configuration; the simulated arm gets its endstop switches.
        port: the serial port; None finds the one board plugged in (:func:`find_board`).
            Ignored with ``simulate``.
        simulate: start a simulated UNO (:class:`hw.simulator.SimulatedUno`) and use it.
        reset: how to reset the board behind ``port`` (a simulator's), as opening a real
            UNO's port does.
        faults: with ``simulate``, the simulated line corrupts, drops and duplicates this
            share of the bytes both ways, on a fixed schedule.
        log_dir: with ``simulate``, where the simulator's pin log goes.
        sim_speed: with ``simulate``, how many times as fast as real time the simulated
            board's clock runs.
        identify_timeout_s: how long IDENTIFY may go unanswered [s].
        say: called with a line for a person on each step (the simulator, its faults, the
            board's firmware), or None.

    Raises:
        PortError: no board found, or the port does not exist or is busy.
        NoAnswerError, ProtocolError: the board does not answer in our protocol.
    """
    with ExitStack() as stack:
        simulator = None
        if simulate:
            schedule = FaultSchedule(FAULT_SEED, faults) if faults else None
            simulator = stack.enter_context(
                SimulatedUno(config=config, log_dir=log_dir, faults=schedule, speed=sim_speed)
            )
            port, reset = simulator.port, simulator.reset
            if say:
                pace = "" if sim_speed == 1.0 else f", {sim_speed:g}x real time"
                say(f"simulated UNO on {port} (pid {simulator.pid}{pace})")
                if faults:
                    say(
                        f"line faults: {100 * faults:g}% of the bytes both ways (seed {FAULT_SEED})"
                    )
        elif port is None:
            port = find_board()
        stream = open_board(port, config.baud, reset)
        stack.callback(stream.close)
        session = start_session(stream, config, identify_timeout_s=identify_timeout_s, say=say)
        yield replace(session, simulator=simulator)
