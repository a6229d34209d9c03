"""``python -m hw.flash``: upload the firmware through the UNO's bootloader, then check it.

As the Arduino IDE does: ``avrdude -c arduino -p atmega328p -b 115200 -D`` (the ``arduino``
programmer pulses DTR to reset the board into Optiboot and reads the signature with
STK_READ_SIGN). Afterwards the port is opened again, which resets the board into the new
firmware, and IDENTIFY must report this host's protocol version and the build id of the
sources here (:func:`hw.build.firmware_build_id`).

Why ``-c arduino`` and not ``-c stk500v1``: Optiboot answers the STK500 "universal" SPI
command with 0x00 whatever is asked, and ``stk500v1`` reads the device signature through it,
so it reads 00 00 00 and needs ``-F``; ``arduino`` asks with STK_READ_SIGN, which Optiboot
answers with 1E 95 0F. On a pseudo-terminal (the simulator) avrdude's DTR pulse fails
(``ioctl TIOCMGET``: a pty has no modem lines) and avrdude carries on; the simulated board
takes the opening of its pty as the reset instead.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from hw import protocol as p
from hw.build import HEX, build_all, firmware_build_id
from hw.command import run_command
from hw.config import DEFAULT_CONFIG, load_config
from hw.errors import HardwareError, NoAnswerError, ProtocolError
from hw.link import Stream
from hw.session import find_board, open_board

__all__ = [
    "BOOTLOADER_BAUD",
    "FirmwareIdentity",
    "FlashError",
    "UploadReport",
    "check_firmware",
    "main",
    "read_identity",
    "upload",
]

BOOTLOADER_BAUD = 115200  # Optiboot on an UNO
UPLOAD_TIMEOUT_S = 120.0
IDENTIFY_TIMEOUT_S = 2.0
ATMEGA328P_SIGNATURE = "0x1e950f"


class FlashError(HardwareError):
    """avrdude is missing or failed, or the board does not run this firmware afterwards."""


@dataclass(frozen=True)
class UploadReport:
    """What avrdude did.

    Attributes:
        signature: the device signature avrdude read, e.g. "0x1e950f".
        bytes_written: flash bytes written and verified [bytes].
        log: avrdude's output, without its complaints about a pty's missing modem lines.
    """

    signature: str
    bytes_written: int
    log: str


@dataclass(frozen=True)
class FirmwareIdentity:
    """The board's IDENTIFY reply.

    Attributes:
        protocol_version: the protocol it speaks.
        firmware_version: its firmware version.
        build_id: the hash of the sources it was built from (0: built by the Arduino IDE).
    """

    protocol_version: int
    firmware_version: int
    build_id: int


def _avrdude_text(out: str) -> str:
    return "\n".join(line for line in out.splitlines() if "TIOCM" not in line).strip()


def upload(
    port: str,
    image: Path = HEX,
    *,
    avrdude: str = "avrdude",
    timeout_s: float = UPLOAD_TIMEOUT_S,
    attempts: int = 2,
) -> UploadReport:
    """Write ``image`` (Intel hex) to the board's flash through its bootloader and verify it.

    Optiboot listens for about a second after the reset; an avrdude that starts late misses
    it, so a failure to get in sync is tried again (each try resets the board anew), up to
    ``attempts`` times.

    Raises:
        FlashError: avrdude is missing, or failed; the message gives avrdude's own words.
    """
    exe = shutil.which(avrdude)
    if exe is None:
        raise FlashError(
            f"{avrdude} not found: install Debian's avrdude (`make flash` does) or give --avrdude"
        )
    if not image.is_file():
        raise FlashError(f"firmware image {image} is missing: run `make firmware`")
    cmd = [exe, "-c", "arduino", "-p", "atmega328p", "-P", port, "-b", str(BOOTLOADER_BAUD)]
    cmd += ["-D", "-U", f"flash:w:{image}:i"]
    for attempt in range(1, attempts + 1):
        try:
            done = subprocess.run(
                cmd, capture_output=True, text=True, timeout=timeout_s, check=False
            )
        except subprocess.TimeoutExpired:
            raise FlashError(f"avrdude did not finish in {timeout_s:g} s on {port}") from None
        log = _avrdude_text(done.stdout + done.stderr)
        unsynced = "not in sync" in log or "not responding" in log
        if not (done.returncode and unsynced and attempt < attempts):
            break
    signature = re.search(r"device signature = (0x[0-9a-fA-F]+)", log)
    written = re.search(r"(\d+) bytes of flash verified", log)
    if done.returncode or written is None:
        if unsynced:
            why = (
                "no bootloader answered: is it an UNO (or a board with Optiboot), is the port "
                "right, does another program hold it?"
            )
        else:
            why = "avrdude failed"
        tail = "\n".join(log.splitlines()[-6:])
        raise FlashError(f"uploading to {port}: {why}\navrdude said:\n{tail}")
    if signature is None or signature.group(1).lower() != ATMEGA328P_SIGNATURE:
        found = signature.group(1) if signature else "none"
        raise FlashError(f"{port}: device signature {found}, an UNO's is {ATMEGA328P_SIGNATURE}")
    return UploadReport(signature.group(1).lower(), int(written.group(1)), log)


def read_identity(stream: Stream, timeout_s: float = IDENTIFY_TIMEOUT_S) -> FirmwareIdentity:
    """Send IDENTIFY until a reply comes; the build id is the reply's last 4 bytes.

    Raises:
        NoAnswerError: no IDENTIFY reply within ``timeout_s``; says what bytes came instead.
    """
    parser = p.FrameParser()
    seen = bytearray()
    session = 0x5A
    deadline = time.monotonic() + timeout_s
    next_send = 0.0
    while time.monotonic() < deadline:
        now = time.monotonic()
        try:
            if now >= next_send:
                stream.write(p.encode_frame(0, p.cmd_identify(session)))
                next_send = now + 0.25
            data = stream.read(stream.in_waiting or 1)
        except OSError as e:  # pyserial's SerialException is one
            raise NoAnswerError(f"the port failed while waiting for IDENTIFY: {e}") from None
        seen += data
        for frame in parser.feed(data):
            reply = frame.payload
            if reply[0] == p.Rsp.IDENTIFY and len(reply) >= 10 and reply[1] == session:
                return FirmwareIdentity(reply[2], reply[3], p.identify_build_id(reply))
        if not data:
            time.sleep(0.005)
    if not seen:
        found = "nothing at all came back"
    else:
        # 64 bytes: whole lines of a chatty sketch, wherever the reading began in them
        text = bytes(seen[:64]).decode("ascii", errors="replace")
        found = f"{len(seen)} bytes came back, none a planar2r reply, starting {text!r}"
    raise NoAnswerError(f"no planar2r firmware answered IDENTIFY within {timeout_s:g} s: {found}")


def check_firmware(identity: FirmwareIdentity, expected_build_id: int) -> None:
    """Refuse another protocol version or a build of other sources.

    Raises:
        ProtocolError: the protocol version differs.
        FlashError: the build id differs (a stale or foreign firmware).
    """
    if identity.protocol_version != p.PROTOCOL_VERSION:
        raise ProtocolError(
            f"the board runs planar2r firmware of protocol version {identity.protocol_version}, "
            f"this host speaks {p.PROTOCOL_VERSION}: flash it with `make flash`"
        )
    if identity.build_id != expected_build_id:
        what = (
            "a build without a build id (the Arduino IDE's)"
            if identity.build_id == 0
            else f"build 0x{identity.build_id:08x}"
        )
        raise FlashError(
            f"the board runs {what}, the sources here are build 0x{expected_build_id:08x}: "
            "flash it with `make flash`"
        )


def verify_port(port: str, baud: int, expected_build_id: int) -> FirmwareIdentity:
    """Open the port (which resets an UNO), wait for the firmware and check its identity."""
    stream = open_board(port, baud)
    try:
        identity = read_identity(stream)
    finally:
        stream.close()
    check_firmware(identity, expected_build_id)
    return identity


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m hw.flash``."""
    parser = argparse.ArgumentParser(
        prog="python -m hw.flash",
        description="Upload the planar2r firmware to an Arduino UNO and check what it runs.",
    )
    parser.add_argument("--port", help="serial port (default: find the board)")
    parser.add_argument("--config", default=str(DEFAULT_CONFIG), help="stepper configuration")
    parser.add_argument("--avrdude", default="avrdude", help="the avrdude program")
    parser.add_argument(
        "--check-only", action="store_true", help="upload nothing; check what the board runs"
    )
    parser.add_argument(
        "--sim",
        action="store_true",
        help="flash a simulated bare UNO with Optiboot instead of a board (the whole chain)",
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Everything after parsing."""
    config = load_config(args.config)
    build_all(quiet=True)
    if args.sim:
        from hw.optiboot import BootloaderUno

        with BootloaderUno() as sim:
            print(f"simulated UNO with Optiboot on {sim.port}")
            return _flash_and_check(sim.port, args, config.baud)
    return _flash_and_check(args.port or find_board(), args, config.baud)


def _flash_and_check(port: str, args: argparse.Namespace, baud: int) -> int:
    expected = firmware_build_id()
    if not args.check_only:
        report = upload(port, HEX, avrdude=args.avrdude)
        print(
            f"{port}: signature {report.signature}, {report.bytes_written} bytes written and "
            "verified"
        )
    identity = verify_port(port, baud, expected)
    print(
        f"{port}: planar2r firmware {identity.firmware_version}, protocol "
        f"{identity.protocol_version}, build 0x{identity.build_id:08x} (the sources here)"
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    return run_command(lambda: run(args), interrupted="interrupted")


if __name__ == "__main__":
    sys.exit(main())
