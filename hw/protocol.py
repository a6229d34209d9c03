"""The planar2r wire protocol on the host: frames, byte stuffing, CRC-32, commands, replies.

Mirrors ``hw/firmware/planar2r/protocol.h``. A frame is SYNC, then LEN, SEQ, PAYLOAD and the
CRC-32 of LEN, SEQ and PAYLOAD (zlib's, little-endian), with SYNC, ESC and STOP_BYTE escaped
inside it (ESC, byte ^ 0x20): SYNC always starts a frame, and STOP_BYTE, which never occurs
in one, is the out-of-band emergency stop the board handles in its receive interrupt.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from enum import IntEnum

__all__ = [
    "ESC",
    "MAX_PAYLOAD",
    "PROTOCOL_VERSION",
    "STOP_BYTE",
    "SYNC",
    "Cmd",
    "Frame",
    "FrameParser",
    "Rsp",
    "crc32",
    "encode_frame",
    "stop_bytes",
]

SYNC = 0x7E
ESC = 0x7D
STOP_BYTE = 0xA5
STOP_RUN = 2  # that many STOP_BYTEs in a row stop the board
MAX_PAYLOAD = 24
PROTOCOL_VERSION = 3
_SPECIAL = frozenset((SYNC, ESC, STOP_BYTE))


class Cmd(IntEnum):
    """Host-to-board command codes."""

    IDENTIFY = 0x01
    ENABLE = 0x02
    SET_POSITION = 0x03
    QUEUE_MOVE = 0x04
    START = 0x05
    STATUS = 0x06
    STOP = 0x07
    CLEAR = 0x08
    CONFIGURE = 0x09
    ENDSTOP = 0x0A
    HOME = 0x0B
    PING = 0x0C


class Rsp(IntEnum):
    """Board-to-host reply codes."""

    ACK = 0x80
    REFUSED = 0x81
    IDENTIFY = 0x82
    STATUS = 0x83
    BOOT = 0x84


REFUSAL_REASONS = {
    3: "bad command",
    4: "refused in this state",
    5: "no session (the board was reset)",
    6: "the move or position would cross the axis' step limits (or none are set)",
    7: "the position is unknown: home the arm (python -m hw.home) or use --set-start",
    8: (
        "an emergency stop is latched: release the button, then clear it deliberately "
        "(python -m hw.jog --clear-estop)"
    ),
    9: "moves are queued or running: the position and the limits can only change when idle",
}
STATE_NAMES = {0: "idle", 1: "running", 2: "error", 3: "homing"}
ERR_UNDERRUN, ERR_STOPPED, ERR_WATCHDOG = 0x01, 0x02, 0x04
ERR_ENDSTOP, ERR_HOMING, ERR_ESTOP = 0x08, 0x10, 0x20
ERR_REFUSED, ERR_LATE = 0x40, 0x80
ERROR_NAMES = {
    ERR_UNDERRUN: "underrun (the host did not keep up)",
    ERR_STOPPED: "stopped by the host",
    ERR_WATCHDOG: "watchdog (no frame from the host in time)",
    ERR_ENDSTOP: "an axis met its endstop",
    ERR_HOMING: "homing failed",
    ERR_ESTOP: "emergency stop",
    ERR_REFUSED: "a move of the run was refused, so the run could not go on",
    ERR_LATE: "a step was due before its timer could be set (timer too close)",
}
# BOOT's reset cause: the MCU's reset flags.
RESET_POWER, RESET_EXTERNAL, RESET_BROWNOUT, RESET_WATCHDOG = 0x01, 0x02, 0x04, 0x08
RESET_NAMES = {
    RESET_POWER: "power-on",
    RESET_EXTERNAL: "reset pin (the reset button or the port's DTR line)",
    RESET_BROWNOUT: "brown-out (the supply dipped)",
    RESET_WATCHDOG: "hardware watchdog (the firmware hung)",
}
STATUS_HOMED0, STATUS_HOMED1, STATUS_SET = 0x01, 0x02, 0x04
STATUS_ENABLED, STATUS_ESTOP_IN, STATUS_CONFIGURED = 0x08, 0x10, 0x20
FLAG_DIR, FLAG_DWELL, FLAG_LAST = 0x01, 0x02, 0x04  # QUEUE_MOVE flags


def crc32(data: bytes) -> int:
    """CRC-32 (IEEE 802.3, as zlib computes it) of ``data``."""
    return zlib.crc32(data) & 0xFFFFFFFF


def _stuff(data: bytes) -> bytes:
    out = bytearray()
    for b in data:
        if b in _SPECIAL:
            out += bytes((ESC, b ^ 0x20))
        else:
            out.append(b)
    return bytes(out)


def encode_frame(seq: int, payload: bytes) -> bytes:
    """One frame on the wire: SYNC, then LEN, SEQ, PAYLOAD, CRC-32 stuffed."""
    if not 1 <= len(payload) <= MAX_PAYLOAD:
        raise ValueError(f"payload must be 1 to {MAX_PAYLOAD} bytes (got {len(payload)})")
    body = bytes([len(payload), seq & 0xFF]) + payload
    return bytes([SYNC]) + _stuff(body + struct.pack("<I", crc32(body)))


def stop_bytes(count: int = 8) -> bytes:
    """The out-of-band emergency stop: STOP_BYTE repeated (STOP_RUN in a row suffice)."""
    return bytes([STOP_BYTE]) * count


@dataclass(frozen=True)
class Frame:
    """A received frame whose CRC checked."""

    seq: int
    payload: bytes


class FrameParser:
    """Incremental frame parser: feed bytes, collect whole frames; damaged ones are counted."""

    def __init__(self) -> None:
        self.body: bytearray | None = None  # unstuffed bytes of the frame in progress
        self.escaped = False
        self.corrupt = 0
        self.good = 0

    def _abort(self) -> None:
        self.body = None
        self.corrupt += 1

    def feed(self, data: bytes) -> list[Frame]:
        """Add received bytes; return the frames completed by them."""
        frames: list[Frame] = []
        for b in data:
            if b == SYNC:
                if self.body is not None:
                    self.corrupt += 1
                self.body, self.escaped = bytearray(), False
                continue
            body = self.body
            if body is None:
                continue
            if b == STOP_BYTE or (self.escaped and (b ^ 0x20) not in _SPECIAL):
                self._abort()
                continue
            if b == ESC and not self.escaped:
                self.escaped = True
                continue
            if self.escaped:
                b ^= 0x20
                self.escaped = False
            body.append(b)
            if not 1 <= body[0] <= MAX_PAYLOAD:
                self._abort()
                continue
            if len(body) == body[0] + 6:
                (crc,) = struct.unpack_from("<I", body, len(body) - 4)
                if crc == crc32(bytes(body[:-4])):
                    frames.append(Frame(body[1], bytes(body[2:-4])))
                    self.good += 1
                else:
                    self.corrupt += 1
                self.body = None
        return frames


def identify_build_id(reply: bytes) -> int:
    """The build id of an IDENTIFY reply's payload: always its last 4 bytes (little-endian),
    after any field a later protocol adds; 0 when the reply has none (protocol 2's 10 bytes,
    or a firmware built without one)."""
    return struct.unpack_from("<I", reply, len(reply) - 4)[0] if len(reply) >= 14 else 0


def cmd_identify(session: int) -> bytes:
    """IDENTIFY: opens a session (1 to 255)."""
    return bytes([Cmd.IDENTIFY, session])


def cmd_enable(on: bool) -> bytes:
    """ENABLE: drivers on or off."""
    return bytes([Cmd.ENABLE, int(on)])


def cmd_set_position(shoulder: int, elbow: int) -> bytes:
    """SET_POSITION [steps]: the host vouches that the arm stands there."""
    return struct.pack("<Bii", Cmd.SET_POSITION, shoulder, elbow)


def cmd_queue_move(axis: int, interval: int, count: int, add: int, flags: int) -> bytes:
    """QUEUE_MOVE: one firmware move of one axis."""
    return struct.pack("<BBHHhB", Cmd.QUEUE_MOVE, axis, interval, count, add, flags)


def cmd_start(delay_ticks: int) -> bytes:
    """START: both axes together, ``delay_ticks`` from now."""
    return struct.pack("<BH", Cmd.START, delay_ticks)


def cmd_status() -> bytes:
    """STATUS."""
    return bytes([Cmd.STATUS])


def cmd_stop() -> bytes:
    """STOP: halt both axes, flush, drivers off (sequenced; see :func:`stop_bytes`)."""
    return bytes([Cmd.STOP])


def cmd_clear(*, estop: bool = False) -> bytes:
    """CLEAR: leave the error state. A latched emergency stop stays latched (the board
    refuses the CLEAR) unless ``estop``: the deliberate reset, once the button is released."""
    return bytes([Cmd.CLEAR, 1]) if estop else bytes([Cmd.CLEAR])


def cmd_ping() -> bytes:
    """PING: a heartbeat, only acknowledged."""
    return bytes([Cmd.PING])


def cmd_limits(axis: int, lower_steps: int, upper_steps: int) -> bytes:
    """CONFIGURE an axis' step limits [steps]; motion needs both axes' in the session."""
    return struct.pack("<BBii", Cmd.CONFIGURE, axis, lower_steps, upper_steps)


def cmd_times(watchdog_ms: int, idle_ms: int, copies: int = 1) -> bytes:
    """CONFIGURE the watchdog and the idle time after which the drivers go off [ms], and how
    often the board sends each reply (more copies on a lossy line)."""
    return struct.pack("<BBHHB", Cmd.CONFIGURE, 2, watchdog_ms, idle_ms, copies)


def cmd_endstop(axis: int, pin: int, triggered_level: int, toward_dir_flag: int) -> bytes:
    """ENDSTOP: the axis' switch input (Arduino pin number, 0: none) and its polarity."""
    return struct.pack("<BBBBB", Cmd.ENDSTOP, axis, pin, triggered_level, toward_dir_flag)


def cmd_home(
    axis: int,
    fast_ticks: int,
    slow_ticks: int,
    backoff_steps: int,
    travel_steps: int,
    home_steps: int,
) -> bytes:
    """HOME: find the axis' switch (fast, back off, slow) and set the position there."""
    return struct.pack(
        "<BBHHHIi", Cmd.HOME, axis, fast_ticks, slow_ticks, backoff_steps, travel_steps, home_steps
    )
