"""The planar2r wire protocol on the host: frames, CRC-16, commands and replies.

Mirrors ``hw/firmware/planar2r/protocol.h``; the CRC is CRC-16/CCITT-FALSE, which Python's
``binascii.crc_hqx`` computes with an initial value of 0xFFFF.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from enum import IntEnum

__all__ = [
    "MAX_PAYLOAD",
    "PROTOCOL_VERSION",
    "SYNC",
    "Cmd",
    "FrameParser",
    "Rsp",
    "crc16",
    "encode_frame",
]

SYNC = 0x7E
MAX_PAYLOAD = 24
PROTOCOL_VERSION = 1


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


class Rsp(IntEnum):
    """Board-to-host reply codes."""

    ACK = 0x80
    NAK = 0x81
    IDENTIFY = 0x82
    STATUS = 0x83
    BOOT = 0x84


NAK_REASONS = {
    1: "corrupt frame",
    2: "out of sequence",
    3: "bad command",
    4: "refused in this state",
}
STATE_NAMES = {0: "idle", 1: "running", 2: "error"}
ERR_UNDERRUN, ERR_STOPPED = 0x01, 0x02


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data``."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_frame(seq: int, payload: bytes) -> bytes:
    """One frame: SYNC, LEN, SEQ, PAYLOAD, CRC (little-endian)."""
    if not 1 <= len(payload) <= MAX_PAYLOAD:
        raise ValueError(f"payload must be 1 to {MAX_PAYLOAD} bytes (got {len(payload)})")
    body = bytes([len(payload), seq & 0xFF]) + payload
    return bytes([SYNC]) + body + struct.pack("<H", crc16(body))


@dataclass(frozen=True)
class Frame:
    """A received frame whose CRC checked."""

    seq: int
    payload: bytes


class FrameParser:
    """Incremental frame parser: feed bytes, collect whole frames; corrupt ones are counted."""

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.corrupt = 0

    def feed(self, data: bytes) -> list[Frame]:
        """Add received bytes; return the frames completed by them."""
        self.buffer += data
        frames: list[Frame] = []
        while True:
            start = self.buffer.find(SYNC)
            if start < 0:
                self.buffer.clear()
                return frames
            del self.buffer[:start]
            if len(self.buffer) < 2:
                return frames
            length = self.buffer[1]
            if not 1 <= length <= MAX_PAYLOAD:
                self.corrupt += 1
                del self.buffer[:1]
                continue
            total = length + 5
            if len(self.buffer) < total:
                return frames
            body = bytes(self.buffer[1 : 3 + length])
            (crc,) = struct.unpack_from("<H", self.buffer, 3 + length)
            if crc == crc16(body):
                frames.append(Frame(body[1], body[2:]))
                del self.buffer[:total]
            else:
                self.corrupt += 1
                del self.buffer[:1]  # resynchronise on the next SYNC byte


def cmd_identify(session: int) -> bytes:
    """IDENTIFY: opens a session."""
    return bytes([Cmd.IDENTIFY, session])


def cmd_enable(on: bool) -> bytes:
    """ENABLE: drivers on or off."""
    return bytes([Cmd.ENABLE, int(on)])


def cmd_set_position(shoulder: int, elbow: int) -> bytes:
    """SET_POSITION [steps]."""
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
    """STOP: emergency stop."""
    return bytes([Cmd.STOP])


def cmd_clear() -> bytes:
    """CLEAR: leave the error state."""
    return bytes([Cmd.CLEAR])
