"""A reliable link to the board over any byte stream (a serial port, a simulator's pty).

Frames carry sequence numbers; the board acknowledges each good frame with the next sequence
number it expects and its free queue space, and rejects a corrupt or out-of-order one. The
host keeps at most WINDOW frames in flight and goes back to the first unacknowledged frame
on a rejection or a time-out (go-back-N); the board executes a resent duplicate once.
"""

from __future__ import annotations

import random
import struct
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

from hw import protocol as p
from hw.errors import BoardResetError, NoAnswerError, ProtocolError

__all__ = ["BoardInfo", "Link", "Status", "Stream"]

WINDOW = 8
RESEND_AFTER_S = 0.02  # a round trip at 250000 baud takes 2 to 3 ms
GIVE_UP_AFTER_S = 2.0


class Stream(Protocol):
    """What the link needs of a port: pyserial's Serial has it."""

    def write(self, data: bytes) -> int | None: ...

    def read(self, size: int = 1) -> bytes: ...

    @property
    def in_waiting(self) -> int: ...


@dataclass(frozen=True)
class BoardInfo:
    """The IDENTIFY reply."""

    protocol_version: int
    firmware_version: int
    queue_length: int
    tick_hz: int


@dataclass(frozen=True)
class Status:
    """The STATUS reply.

    Attributes:
        state: "idle", "running" or "error".
        errors: error flags (p.ERR_UNDERRUN, p.ERR_STOPPED).
        position_steps: (shoulder, elbow) [micro-steps].
        queue_depth: moves waiting on the board, both axes together.
    """

    state: str
    errors: int
    position_steps: tuple[int, int]
    queue_depth: int

    @property
    def underrun(self) -> bool:
        """The board ran out of moves before the run's last one."""
        return bool(self.errors & p.ERR_UNDERRUN)

    @property
    def stopped(self) -> bool:
        """The board was stopped by a STOP command."""
        return bool(self.errors & p.ERR_STOPPED)


@dataclass
class _Pending:
    seq: int
    payload: bytes
    sent_at: float


@dataclass
class Link:
    """The host's end of the protocol.

    Attributes:
        stream: the byte stream to the board.
        resend_after_s: time-out before the unacknowledged frames are sent again [s].
        give_up_after_s: how long a frame may stay unacknowledged before the board is
            declared silent [s].
    """

    stream: Stream
    resend_after_s: float = RESEND_AFTER_S
    give_up_after_s: float = GIVE_UP_AFTER_S
    session: int = 0
    next_seq: int = 0
    free: list[int] = field(default_factory=lambda: [0, 0])
    resends: int = 0
    _parser: p.FrameParser = field(default_factory=p.FrameParser)
    _pending: deque[_Pending] = field(default_factory=deque)
    _replies: deque[p.Frame] = field(default_factory=deque)
    _oldest_since: float = 0.0
    _in_flight_moves: dict[int, int] = field(default_factory=dict)
    _last_resend: float = 0.0
    _identified: bool = False

    # -- sending --------------------------------------------------------------------------

    def _write(self, seq: int, payload: bytes) -> None:
        self.stream.write(p.encode_frame(seq, payload))

    def send(self, payload: bytes) -> int:
        """Send a command once the window allows; returns its sequence number."""
        while len(self._pending) >= WINDOW:
            self.poll(0.005)
        seq = self.next_seq
        self.next_seq = (self.next_seq + 1) & 0xFF
        if not self._pending:
            self._oldest_since = time.monotonic()
        self._pending.append(_Pending(seq, payload, time.monotonic()))
        if payload[0] == p.Cmd.QUEUE_MOVE:
            self._in_flight_moves[seq] = payload[1]
        self._write(seq, payload)
        return seq

    def flush(self, timeout_s: float | None = None) -> None:
        """Wait until every sent command is acknowledged."""
        deadline = time.monotonic() + (timeout_s if timeout_s is not None else 1e9)
        while self._pending:
            if time.monotonic() > deadline:
                raise NoAnswerError("the board did not acknowledge in time")
            self.poll(0.005)

    @property
    def busy(self) -> bool:
        """Some sent command is not acknowledged yet."""
        return bool(self._pending)

    def request_status(self) -> None:
        """Ask for a STATUS without waiting; :meth:`take_status` returns it when it arrives.

        Every acknowledgement also brings fresh queue space, so this is how a host that has
        nothing else to send learns that the board has room again.
        """
        self.send(p.cmd_status())

    def take_status(self) -> Status | None:
        """The newest STATUS reply received since the last call, if any."""
        newest = None
        kept: deque[p.Frame] = deque()
        for frame in self._replies:
            if frame.payload[0] == p.Rsp.STATUS:
                newest = frame
            else:
                kept.append(frame)
        self._replies = kept
        return self._parse_status(newest) if newest is not None else None

    def _parse_status(self, frame: p.Frame) -> Status:
        payload = frame.payload
        self._check_session(payload[1])
        state, errors = payload[2], payload[3]
        pos0, pos1 = struct.unpack_from("<ii", payload, 4)
        return Status(p.STATE_NAMES.get(state, f"?{state}"), errors, (pos0, pos1), payload[12])

    def free_slots(self, axis: int) -> int:
        """Queue slots of `axis` known free on the board, less the moves still in flight."""
        in_flight = sum(1 for a in self._in_flight_moves.values() if a == axis)
        return self.free[axis] - in_flight

    # -- receiving ------------------------------------------------------------------------

    def poll(self, wait_s: float = 0.0) -> None:
        """Read what the board sent, handle acknowledgements, resend on time-out."""
        deadline = time.monotonic() + wait_s
        while True:
            n = self.stream.in_waiting
            if n:
                for frame in self._parser.feed(self.stream.read(n)):
                    self._handle(frame)
            now = time.monotonic()
            if self._pending:
                if now - self._oldest_since > self.give_up_after_s:
                    raise NoAnswerError(
                        f"the board has not acknowledged frame {self._pending[0].seq} for "
                        f"{self.give_up_after_s:g} s"
                    )
                if now - self._pending[0].sent_at > self.resend_after_s:
                    self._resend_all(now)
            if now >= deadline:
                return
            if not n:
                time.sleep(0.0005)

    def _resend_all(self, now: float) -> None:
        self._last_resend = now
        for item in self._pending:
            item.sent_at = now
            self._write(item.seq, item.payload)
            self.resends += 1

    def _acknowledge(self, expected: int, free: tuple[int, int] | None = None) -> None:
        """Everything before `expected` (mod 256, within the window) is done on the board.

        An ACK brings the queue space left after it; a NAK does not, so the moves it confirms
        are taken off the last known space here, or the host would count them twice.
        """
        while self._pending and ((expected - self._pending[0].seq) & 0xFF) in range(1, WINDOW + 1):
            done = self._pending.popleft()
            axis = self._in_flight_moves.pop(done.seq, None)
            if axis is not None and free is None:
                self.free[axis] -= 1
            self._oldest_since = time.monotonic()
        if free is not None:
            self.free = list(free)

    def _check_session(self, session: int) -> None:
        if session != self.session:
            raise BoardResetError(
                "the board was reset during the run (its session is gone); the arm stopped "
                "where it was: check it before running again"
            )

    def _handle(self, frame: p.Frame) -> None:
        code = frame.payload[0]
        if code == p.Rsp.BOOT:
            if self._identified:
                raise BoardResetError(
                    "the board was reset during the run (it sent a boot message); the arm "
                    "stopped where it was: check it before running again"
                )
            return
        if len(frame.payload) < 2:
            return
        if code in (p.Rsp.ACK, p.Rsp.NAK) and self._identified:
            self._check_session(frame.payload[1])
        if code == p.Rsp.ACK and len(frame.payload) == 5:
            _, _, expected, free0, free1 = frame.payload
            self._acknowledge(expected, (free0, free1))
        elif code == p.Rsp.NAK and len(frame.payload) == 4:
            _, _, expected, reason = frame.payload
            self._acknowledge(expected)
            if reason in (3, 4) and self._pending and self._pending[0].seq == expected:
                refused = self._pending[0].payload
                raise ProtocolError(
                    f"the board refused command 0x{refused[0]:02x}: {p.NAK_REASONS[reason]}"
                )
            # One loss makes the board reject every frame after it: go back once for all.
            now = time.monotonic()
            if self._pending and now - self._last_resend > self.resend_after_s / 4:
                self._resend_all(now)
        else:
            self._replies.append(frame)

    def _reply(self, code: int, timeout_s: float) -> p.Frame:
        deadline = time.monotonic() + timeout_s
        while True:
            while self._replies:
                frame = self._replies.popleft()
                if frame.payload[0] == code:
                    return frame
            if time.monotonic() > deadline:
                raise NoAnswerError(f"no reply 0x{code:02x} from the board in {timeout_s:g} s")
            self.poll(0.005)

    # -- commands -------------------------------------------------------------------------

    def identify(self, timeout_s: float = 1.0) -> BoardInfo:
        """Open a session and read the board's versions.

        Raises:
            NoAnswerError: nothing, or nothing of our protocol, came back.
            ProtocolError: the board speaks another protocol version.
        """
        self.session = random.randint(1, 255)
        self._identified = False
        deadline = time.monotonic() + timeout_s
        while True:
            self._pending.clear()
            self._in_flight_moves.clear()
            self._write(self.next_seq, p.cmd_identify(self.session))
            try:
                frame = self._reply(
                    p.Rsp.IDENTIFY, min(0.3, max(deadline - time.monotonic(), 0.01))
                )
                break
            except NoAnswerError:
                if time.monotonic() > deadline:
                    raise NoAnswerError(
                        f"no answer in the planar2r protocol within {timeout_s:g} s "
                        f"(garbled bytes seen: {self._parser.corrupt})"
                    ) from None
        self.next_seq = (self.next_seq + 1) & 0xFF
        session, version, firmware, queue_len = frame.payload[1:5]
        (tick_hz,) = struct.unpack_from("<I", frame.payload, 5)
        if session != self.session:
            raise NoAnswerError("the board answered for another session")
        if version != p.PROTOCOL_VERSION:
            raise ProtocolError(
                f"the board speaks protocol version {version}, this host speaks "
                f"{p.PROTOCOL_VERSION}: flash hw/firmware/planar2r again"
            )
        self.free = [queue_len, queue_len]
        self._identified = True
        return BoardInfo(version, firmware, queue_len, tick_hz)

    def recover(self) -> BoardInfo:
        """Drop what is in flight and open a new session (after a refused command)."""
        self._pending.clear()
        self._in_flight_moves.clear()
        self._replies.clear()
        return self.identify()

    def status(self, timeout_s: float = 1.0) -> Status:
        """Ask for and return the board's state and step counters."""
        deadline = time.monotonic() + timeout_s
        while True:
            self._replies.clear()
            self.send(p.cmd_status())
            try:
                frame = self._reply(p.Rsp.STATUS, 0.3)
                break
            except NoAnswerError:
                if time.monotonic() > deadline:
                    raise
        return self._parse_status(frame)
