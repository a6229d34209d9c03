"""A board in Python, for host tests where the firmware is not what is tested: it answers
IDENTIFY with the fields it is given, acknowledges every frame in order, replies to STATUS
with the state it is given, refuses what it is told to, and records every command."""

from __future__ import annotations

import struct
from collections.abc import Callable

from hw import protocol as p
from hw.build import firmware_build_id
from hw.plan import BOARD_QUEUE_MOVES, TICK_HZ


class FakeBoard:
    """A byte stream with a board behind it (what :class:`hw.link.Link` and
    :func:`hw.session.start_session` need of a port).

    Args:
        protocol: the protocol version IDENTIFY reports.
        tick_hz: the step timer rate IDENTIFY reports [Hz].
        build_id: the build id IDENTIFY reports; None: the sources' own.
        errors, flags: what STATUS reports (p.ERR_*, p.STATUS_*).
        refuse: the refusal reason for a command's payload, 0 to accept it.
    """

    def __init__(
        self,
        *,
        protocol: int = p.PROTOCOL_VERSION,
        tick_hz: int = TICK_HZ,
        build_id: int | None = None,
        errors: int = 0,
        flags: int = 0,
        refuse: Callable[[bytes], int] = lambda payload: 0,
    ) -> None:
        self.protocol, self.tick_hz = protocol, tick_hz
        self.build_id = firmware_build_id() if build_id is None else build_id
        self.errors, self.flags = errors, flags
        self.refuse = refuse
        self.position = (0, 0)
        self.commands: list[bytes] = []  # every command executed, in order
        self.closed = False
        self._parser = p.FrameParser()
        self._out = bytearray()
        self._session = 0
        self._expected = 0
        self._refused = 0
        self._seq = 0

    # -- the stream -----------------------------------------------------------------------

    def write(self, data: bytes) -> int:
        for frame in self._parser.feed(data):
            self._handle(frame)
        return len(data)

    def read(self, size: int = 1) -> bytes:
        data = bytes(self._out[:size])
        del self._out[:size]
        return data

    @property
    def in_waiting(self) -> int:
        return len(self._out)

    def reset_input_buffer(self) -> None:
        self._out.clear()

    def close(self) -> None:
        self.closed = True

    # -- the board ------------------------------------------------------------------------

    def _send(self, payload: bytes) -> None:
        self._out += p.encode_frame(self._seq, payload)
        self._seq = (self._seq + 1) & 0xFF

    def _ack(self, got: int) -> None:
        free = BOARD_QUEUE_MOVES
        self._send(
            bytes([p.Rsp.ACK, self._session, self._expected, got, 0, 0, free, free, self._refused])
        )

    def _handle(self, frame: p.Frame) -> None:
        payload = frame.payload
        if payload[0] == p.Cmd.IDENTIFY:
            self._session, self._expected = payload[1], (frame.seq + 1) & 0xFF
            fields = bytes([p.Rsp.IDENTIFY, self._session, self.protocol, 3, BOARD_QUEUE_MOVES, 16])
            self._send(fields + struct.pack("<II", self.tick_hz, self.build_id))
            return
        if frame.seq != self._expected:  # a resend of something done, or a heartbeat
            self._ack(frame.seq)
            return
        self._expected = (self._expected + 1) & 0xFF
        reason = self.refuse(payload)
        if payload == bytes([p.Cmd.CLEAR]) and self.errors & p.ERR_ESTOP:
            reason = 8  # protocol 3: a plain CLEAR leaves a latched e-stop latched
        if reason:
            self._refused = (self._refused + 1) & 0xFF
            self._send(bytes([p.Rsp.REFUSED, self._session, frame.seq, payload[0], reason]))
            return
        self.commands.append(payload)
        if payload[0] == p.Cmd.SET_POSITION:
            self.position = struct.unpack_from("<ii", payload, 1)
            self.flags |= p.STATUS_SET
        elif payload[0] == p.Cmd.CLEAR and payload[1:] == b"\x01":
            self.errors &= ~p.ERR_ESTOP
        self._ack(frame.seq)
        if payload[0] == p.Cmd.STATUS:
            state = 2 if self.errors else 0
            self._send(
                struct.pack(
                    "<BBBBBiiBBB",
                    p.Rsp.STATUS,
                    self._session,
                    frame.seq,
                    state,
                    self.errors,
                    *self.position,
                    0,
                    self.flags,
                    0,
                )
            )
