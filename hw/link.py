"""A reliable link to the board over any byte stream (a serial port, a simulator's pty).

Frames carry sequence numbers. The board executes them in order, keeps frames that arrive
ahead of a lost one, and acknowledges each good frame with the next sequence number it
expects, the frame it just got, which later frames it holds, and its free queue space.
The host keeps at most a window of frames in flight and resends only what was lost
(selective repeat): a frame sent before one the board got, and not held, is lost on a serial
line, which keeps order; anything else is resent after an adaptive time-out (the smoothed
round trip plus four deviations, doubled after each time-out). A silent host is stopped by
the board's watchdog, so :meth:`Link.poll` sends a heartbeat when nothing went out lately.
"""

from __future__ import annotations

import random
import select
import struct
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Protocol

from hw import protocol as p
from hw.errors import BoardResetError, NoAnswerError, ProtocolError
from hw.plan import TICK_HZ

__all__ = ["BoardInfo", "Link", "Status", "Stream"]

RTO_INITIAL_S = 0.02
RTO_MIN_S = 0.004
RTO_MAX_S = 0.03  # a serial line does not congest: losses are noise, not a reason to wait
GIVE_UP_AFTER_S = 3.0
HEARTBEAT_S = 0.02
LINE_BYTES_S = 25_000.0  # 250000 baud, 10 bits a byte
MAX_BACKLOG_S = 0.008  # never queue more than this much of the line's time ahead


class Stream(Protocol):
    """What the link needs of a port: pyserial's Serial has it."""

    def write(self, data: bytes) -> int | None: ...

    def read(self, size: int = 1) -> bytes: ...

    @property
    def in_waiting(self) -> int: ...


@dataclass(frozen=True)
class BoardInfo:
    """The IDENTIFY reply.

    Attributes:
        protocol_version: the protocol the firmware speaks.
        firmware_version: its version number.
        queue_length: moves one axis' queue holds.
        window: frames the host may have in flight.
        tick_hz: the rate of the board's step timer [Hz].
        build_id: the hash of the sources the firmware was built from (the reply's last 4
            bytes, :func:`hw.build.firmware_build_id`); 0 when built without one (the
            Arduino IDE's build).
    """

    protocol_version: int
    firmware_version: int
    queue_length: int
    window: int
    tick_hz: int
    build_id: int = 0


@dataclass(frozen=True)
class Status:
    """The STATUS reply.

    Attributes:
        state: "idle", "running", "error" or "homing".
        errors: error flags (p.ERR_*).
        position_steps: (shoulder, elbow) [micro-steps].
        queue_depth: moves waiting on the board, both axes together.
        flags: p.STATUS_* bits (homed, set, drivers enabled, e-stop input, configured).
        endstops: the switches' inputs: bit a, axis a's switch reads triggered; bit 4 + a,
            axis a has a switch.
    """

    state: str
    errors: int
    position_steps: tuple[int, int]
    queue_depth: int
    flags: int = 0
    endstops: int = 0

    def endstop_triggered(self, axis: int) -> bool | None:
        """Whether ``axis``' switch reads triggered; None when it has none."""
        if not self.endstops & (0x10 << axis):
            return None
        return bool(self.endstops & (1 << axis))

    @property
    def underrun(self) -> bool:
        """The board ran out of moves before the run's last one."""
        return bool(self.errors & p.ERR_UNDERRUN)

    @property
    def stopped(self) -> bool:
        """The board was stopped by a STOP command."""
        return bool(self.errors & p.ERR_STOPPED)

    @property
    def position_known(self) -> bool:
        """Both axes are homed, or the host set the position."""
        homed = p.STATUS_HOMED0 | p.STATUS_HOMED1
        return bool(self.flags & p.STATUS_SET) or (self.flags & homed) == homed

    @property
    def drivers_enabled(self) -> bool:
        """The drivers' ENABLE output is on."""
        return bool(self.flags & p.STATUS_ENABLED)

    def describe(self) -> str:
        """The state, the errors and how the position is known, in words."""
        errors = [text for bit, text in p.ERROR_NAMES.items() if self.errors & bit]
        if self.flags & p.STATUS_SET:
            known = "position set by the host"
        elif self.position_known:
            known = "homed"
        else:
            homed = [n for n, b in (("shoulder", 1), ("elbow", 2)) if self.flags & b]
            known = "position unknown" + (f" ({', '.join(homed)} homed)" if homed else "")
        return f"{self.state}, {known}" + (f", errors: {'; '.join(errors)}" if errors else "")


@dataclass
class _Pending:
    seq: int
    payload: bytes
    first_sent: float
    sent_at: float
    sends: int = 1
    held: bool = False  # the board holds it, ahead of a lost frame


@dataclass
class Link:
    """The host's end of the protocol.

    Attributes:
        stream: the byte stream to the board.
        give_up_after_s: how long a frame may stay unacknowledged before the board is
            declared silent [s].
        heartbeat_s: a PING goes out when nothing was sent for this long [s].
    """

    stream: Stream
    give_up_after_s: float = GIVE_UP_AFTER_S
    heartbeat_s: float = HEARTBEAT_S
    copies: int = 1  # each frame written this often in a row
    session: int = 0
    next_seq: int = 0
    window: int = 8
    free: list[int] = field(default_factory=lambda: [0, 0])
    resends: int = 0
    rto_s: float = RTO_INITIAL_S
    _srtt: float | None = None
    _rttvar: float = 0.0
    _parser: p.FrameParser = field(default_factory=p.FrameParser)
    _pending: dict[int, _Pending] = field(default_factory=dict)  # in sending order
    _replies: list[p.Frame] = field(default_factory=list)
    _last_sent: float = 0.0
    _refused_seen: int = 0
    _probe_seq: int = -1  # the last heartbeat: its answer shows what was lost before it
    _probe_sent: float = 0.0
    _line_free_at: float = 0.0  # when the bytes written so far have left at the line's rate
    _identified: bool = False

    # -- sending --------------------------------------------------------------------------

    def _backlog_s(self, now: float) -> float:
        """The line's time still taken by what was written [s]: the larger of the line-rate
        estimate and what the port says it still holds (a slow reader, a busy adapter)."""
        queued = getattr(self.stream, "out_waiting", 0) or 0
        return max(self._line_free_at - now, queued / LINE_BYTES_S, 0.0)

    def _put(self, data: bytes, now: float) -> None:
        self._line_free_at = max(self._line_free_at, now) + len(data) / LINE_BYTES_S
        self._last_sent = now
        self.stream.write(data)

    def _write(self, item: _Pending, now: float) -> None:
        item.sent_at = now
        self._put(p.encode_frame(item.seq, item.payload) * self.copies, now)

    @property
    def frame_error_rate(self) -> float:
        """The share of frames from the board that arrived damaged, so far."""
        good, bad = self._parser.good, self._parser.corrupt
        return bad / (good + bad) if good + bad >= 20 else 0.0

    def suggested_copies(self) -> int:
        """How often each frame should be sent on this line: once on a clean one, up to three
        times when most frames arrive damaged (repeats cost bandwidth, which a serial line at
        250000 baud has to spare; they save round trips, which it has not)."""
        fer = self.frame_error_rate
        return 1 if fer < 0.15 else 2 if fer < 0.4 else 3

    def send(self, payload: bytes) -> int:
        """Send a command once the window and the line allow; returns its sequence number.

        Writing faster than the line carries only queues bytes (in a USB-serial adapter or
        a pty): the round trip grows, time-outs fire, resends queue more. So a new frame
        waits while more than MAX_BACKLOG_S of the line's time is queued.
        """
        while (
            len(self._pending) >= self.window or self._backlog_s(time.monotonic()) > MAX_BACKLOG_S
        ):
            self.poll(0.001)
        seq = self.next_seq
        self.next_seq = (self.next_seq + 1) & 0xFF
        now = time.monotonic()
        item = _Pending(seq, payload, now, now)
        self._pending[seq] = item
        self._write(item, now)
        return seq

    def send_stop_bytes(self) -> None:
        """The out-of-band emergency stop: the board halts in its receive interrupt.

        Written at once, whatever the backlog: on a real line they wait behind what is
        queued in the adapter, at most MAX_BACKLOG_S."""
        self._put(p.stop_bytes(), time.monotonic())

    def flush(self, timeout_s: float | None = None) -> None:
        """Wait until every sent command is acknowledged."""
        deadline = time.monotonic() + (timeout_s if timeout_s is not None else 1e9)
        while self._pending:
            if time.monotonic() > deadline:
                raise NoAnswerError("the board did not acknowledge in time")
            self.poll(0.002)

    @contextmanager
    def kept_alive(self) -> Iterator[None]:
        """Feed the board's host watchdog from a thread while this one computes.

        With the drivers on, the board stops both axes (and forgets the position) when no
        frame comes for its watchdog time, 250 ms. Planning between two motions (the
        approach after the homing) can take that long on a loaded machine; inside this block
        a thread polls the link, which sends the heartbeats. The block must not use the link
        itself. An error the thread met (the board gone) is raised when the block ends.
        """
        done = threading.Event()
        failed: list[BaseException] = []

        def beat() -> None:
            try:
                while not done.wait(self.heartbeat_s / 2):
                    self.poll()
            except Exception as e:  # raised in the caller's thread below
                failed.append(e)

        thread = threading.Thread(target=beat, name="planar2r-heartbeat", daemon=True)
        thread.start()
        try:
            yield
        finally:
            done.set()
            thread.join()
        if failed:
            raise failed[0]

    @property
    def busy(self) -> bool:
        """Some sent command is not acknowledged yet."""
        return bool(self._pending)

    def free_slots(self, axis: int) -> int:
        """Queue slots of `axis` known free on the board, less the moves still in flight."""
        in_flight = sum(
            1
            for item in self._pending.values()
            if item.payload[0] == p.Cmd.QUEUE_MOVE and item.payload[1] == axis
        )
        return self.free[axis] - in_flight

    def request_status(self) -> int:
        """Ask for a STATUS without waiting; :meth:`take_status` returns it when it arrives."""
        return self.send(p.cmd_status())

    def take_status(self) -> Status | None:
        """The newest STATUS reply received since the last call, if any."""
        statuses = [f for f in self._replies if f.payload[0] == p.Rsp.STATUS]
        self._replies = [f for f in self._replies if f.payload[0] != p.Rsp.STATUS]
        return self._parse_status(statuses[-1]) if statuses else None

    def _parse_status(self, frame: p.Frame) -> Status:
        payload = frame.payload
        self._check_session(payload[1])
        state, errors = payload[3], payload[4]
        pos0, pos1 = struct.unpack_from("<ii", payload, 5)
        name = p.STATE_NAMES.get(state, f"?{state}")
        endstops = payload[15] if len(payload) > 15 else 0
        return Status(name, errors, (pos0, pos1), payload[13], payload[14], endstops)

    # -- receiving ------------------------------------------------------------------------

    def poll(self, wait_s: float = 0.0) -> None:
        """Read what the board sent, handle acknowledgements, resend what is lost."""
        deadline = time.monotonic() + wait_s
        while True:
            n = self.stream.in_waiting
            if n:
                for frame in self._parser.feed(self.stream.read(n)):
                    self._handle(frame)
            now = time.monotonic()
            self._resend_timed_out(now)
            # A heartbeat when the line was quiet; while frames wait, also a probe every
            # half round trip, whose answer shows the ones lost.
            quiet = self.heartbeat_s if not self._pending else min(self.heartbeat_s, self.rto_s / 2)
            if (
                self._identified
                and now - self._last_sent > quiet
                and self._backlog_s(now) <= MAX_BACKLOG_S
            ):
                self._heartbeat(now)
            if now >= deadline:
                return
            if not n:
                self._wait_readable(min(deadline - now, 0.001))

    def _wait_readable(self, timeout_s: float) -> None:
        """Sleep until the port has bytes or `timeout_s` passed (no busy polling: on a loaded
        machine the CPU it would burn is the simulator's and the host's own)."""
        fileno = getattr(self.stream, "fileno", None)
        if fileno is None:
            time.sleep(min(timeout_s, 0.0003))
            return
        try:
            select.select([fileno()], [], [], max(timeout_s, 0.0))
        except (OSError, ValueError):
            time.sleep(min(timeout_s, 0.0003))

    def _heartbeat(self, now: float) -> None:
        """A PING numbered as the frame before the oldest unacknowledged one: the board takes
        it for a resend of something done, so it keeps no window slot, is never executed,
        and is answered with a fresh acknowledgement (the current queue space)."""
        oldest = next(iter(self._pending), self.next_seq)
        self._probe_seq, self._probe_sent = (oldest - 1) & 0xFF, now
        # Repeated as every frame is: on a damaged line the board's watchdog lives on these.
        self._put(p.encode_frame(self._probe_seq, p.cmd_ping()) * self.copies, now)

    def _resend_timed_out(self, now: float) -> None:
        for item in self._pending.values():
            if now - item.first_sent > self.give_up_after_s:
                raise NoAnswerError(
                    f"the board has not acknowledged frame {item.seq} for "
                    f"{self.give_up_after_s:g} s"
                )
        timed_out = [
            i for i in self._pending.values() if not i.held and now - i.sent_at > self.rto_s
        ]
        if timed_out and self._backlog_s(now) <= MAX_BACKLOG_S:
            # Karn: back off until a clean sample, but only so far; losses here are noise.
            self.rto_s = min(self.rto_s * 2.0, 2.0 * self._base_rto(), RTO_MAX_S)
            for item in timed_out:
                self._resend(item, now)

    def _resend(self, item: _Pending, now: float) -> None:
        if self._backlog_s(now) > MAX_BACKLOG_S:
            return  # the line is busy: its time-out brings it back
        item.sends += 1
        self.resends += 1
        self._write(item, now)

    def _base_rto(self) -> float:
        if self._srtt is None:
            return RTO_INITIAL_S
        return max(self._srtt + 4.0 * self._rttvar, RTO_MIN_S)

    def _rtt_sample(self, rtt: float) -> None:
        if self._srtt is None:
            self._srtt, self._rttvar = rtt, rtt / 2.0
        else:
            self._rttvar = 0.75 * self._rttvar + 0.25 * abs(self._srtt - rtt)
            self._srtt = 0.875 * self._srtt + 0.125 * rtt
        self.rto_s = min(self._base_rto(), RTO_MAX_S)

    def _on_ack(self, expected: int, got: int, early: int, free: tuple[int, int]) -> None:
        now = time.monotonic()
        item = self._pending.get(got)
        if item is not None and item.sends == 1:
            self._rtt_sample(now - item.sent_at)
        got_sent = item.first_sent if item is not None else None
        if item is None and got == self._probe_seq:
            got_sent, self._probe_seq = self._probe_sent, -1
        # Everything before `expected` (within the window) is done on the board.
        for seq in list(self._pending):
            if 1 <= ((expected - seq) & 0xFF) <= self.window:
                del self._pending[seq]
        for i in range(self.window - 1):
            held = self._pending.get((expected + 1 + i) & 0xFF)
            if held is not None and early >> i & 1:
                held.held = True
        self.free = list(free)
        if got_sent is None:
            return  # an answer to a resend of something already done
        # The line keeps order: what was sent before the frame the board just got, and is
        # neither done nor held, was lost. Resend it now rather than after a time-out.
        for pending in self._pending.values():
            if not pending.held and pending.seq != got and pending.sent_at < got_sent:
                self._resend(pending, now)

    def _check_session(self, session: int) -> None:
        if session != self.session:
            raise BoardResetError(
                "the board was reset during the run (its session is gone); the arm stopped "
                "where it was and its position is unknown: home it before running again"
            )

    def _handle(self, frame: p.Frame) -> None:
        payload = frame.payload
        code = payload[0]
        if code == p.Rsp.BOOT:
            if self._identified:
                raise BoardResetError(
                    "the board was reset during the run (it sent a boot message); the arm "
                    "stopped where it was and its position is unknown: home it before "
                    "running again"
                )
            return
        if len(payload) < 2:
            return
        if not self._identified:
            if code == p.Rsp.IDENTIFY:  # anything else belongs to an earlier session
                self._replies.append(frame)
            return
        if code in (p.Rsp.ACK, p.Rsp.REFUSED):
            self._check_session(payload[1])
        if code == p.Rsp.ACK and len(payload) == 9:
            _, _, expected, got, early0, early1, free0, free1, refused = payload
            self._on_ack(expected, got, early0 | early1 << 8, (free0, free1))
            if refused != self._refused_seen:
                self._refused_seen = refused
                raise ProtocolError("the board refused a command (its reason was lost)")
        elif code == p.Rsp.REFUSED and len(payload) == 5:
            _, _, seq, command, reason = payload
            self._refused_seen = (self._refused_seen + 1) & 0xFF
            self._pending.pop(seq, None)
            raise ProtocolError(
                f"the board refused command 0x{command:02x}: "
                f"{p.REFUSAL_REASONS.get(reason, f'reason {reason}')}"
            )
        else:
            self._replies.append(frame)

    def _reply(self, code: int, timeout_s: float, seq: int | None = None) -> p.Frame | None:
        deadline = time.monotonic() + timeout_s
        while True:
            for k, frame in enumerate(self._replies):
                if frame.payload[0] == code and (seq is None or frame.payload[2] == seq):
                    del self._replies[k]
                    return frame
            if time.monotonic() > deadline:
                return None
            self.poll(0.001)

    # -- commands -------------------------------------------------------------------------

    def identify(self, timeout_s: float = 2.0) -> BoardInfo:
        """Open a session and read the board's versions.

        Raises:
            NoAnswerError: nothing, or nothing of our protocol, came back.
            ProtocolError: the board speaks another protocol version, or its step timer
                runs at another rate than the plans are made for (hw.plan.TICK_HZ).
        """
        old = self.session
        self.session = random.choice([s for s in range(1, 256) if s != old])
        self._identified = False
        self._pending.clear()
        self._replies.clear()
        self._refused_seen = 0
        seq = self.next_seq
        deadline = time.monotonic() + timeout_s
        frame = None
        while frame is None:
            self._put(p.encode_frame(seq, p.cmd_identify(self.session)), time.monotonic())
            frame = self._reply(p.Rsp.IDENTIFY, 0.03)
            if frame is not None and frame.payload[1] != self.session:
                frame = None  # an answer to an earlier session's IDENTIFY
            if frame is None and time.monotonic() > deadline:
                raise NoAnswerError(
                    f"no answer in the planar2r protocol within {timeout_s:g} s "
                    f"(garbled bytes seen: {self._parser.corrupt})"
                )
        self.next_seq = (seq + 1) & 0xFF
        payload = frame.payload
        version, firmware, queue_len = payload[2:5]
        if version != p.PROTOCOL_VERSION:
            raise ProtocolError(
                f"the board speaks protocol version {version}, this host speaks "
                f"{p.PROTOCOL_VERSION}: flash the firmware of this checkout with `make flash`"
            )
        if len(payload) < 10:
            raise ProtocolError(
                f"the board's IDENTIFY reply has {len(payload)} bytes, protocol "
                f"{p.PROTOCOL_VERSION}'s has at least 10: flash the firmware of this checkout "
                "with `make flash`"
            )
        window = payload[5]
        (tick_hz,) = struct.unpack_from("<I", payload, 6)
        if tick_hz != TICK_HZ:
            raise ProtocolError(
                f"the board's step timer runs at {tick_hz} Hz, this host plans for {TICK_HZ} "
                "Hz: every step interval would be wrong; flash the firmware of this checkout "
                "with `make flash`"
            )
        self.window = min(window, 16)
        self.free = [queue_len, queue_len]
        self._identified = True
        return BoardInfo(
            version, firmware, queue_len, window, tick_hz, p.identify_build_id(payload)
        )

    def recover(self) -> BoardInfo:
        """Drop what is in flight and open a new session (after a refused command)."""
        return self.identify()

    def status(self, timeout_s: float = 3.0) -> Status:
        """Ask for and return the board's state and step counters, retrying lost replies."""
        deadline = time.monotonic() + timeout_s
        while True:
            seq = self.send(p.cmd_status())
            frame = self._reply(p.Rsp.STATUS, max(3.0 * self.rto_s, 0.02), seq)
            if frame is not None:
                return self._parse_status(frame)
            if time.monotonic() > deadline:
                raise NoAnswerError(f"no STATUS reply from the board in {timeout_s:g} s")

    def call(self, payload: bytes, timeout_s: float = 3.0) -> None:
        """Send one command and wait until it is acknowledged."""
        self.send(payload)
        self.flush(timeout_s)
