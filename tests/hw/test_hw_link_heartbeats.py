"""The host's heartbeats: what keeps the board's watchdog from stopping a host that is alive."""

from __future__ import annotations

import threading
import time

import pytest

from hw import protocol as p
from hw.errors import HardwareError
from hw.session import start_session
from tests.hw.fakeboard import FakeBoard
from tests.hw.simboard import CONFIG

DEADLINE_S = 30.0  # for an event that comes within milliseconds on an idle machine


class RecordingBoard(FakeBoard):
    """A fake board that also keeps every write the host made, byte for byte."""

    def __init__(self) -> None:
        super().__init__()
        self.writes: list[bytes] = []

    def write(self, data: bytes) -> int:
        self.writes.append(bytes(data))
        return super().write(data)


def _pings(data: bytes) -> list[p.Frame]:
    return [f for f in p.FrameParser().feed(data) if f.payload == p.cmd_ping()]


def test_on_a_damaged_line_a_heartbeat_is_repeated_as_often_as_every_frame() -> None:
    board = RecordingBoard()
    link = start_session(board, CONFIG, identify_timeout_s=2.0).link
    link.copies = 3
    board.writes.clear()
    deadline = time.monotonic() + DEADLINE_S
    while not any(_pings(w) for w in board.writes) and time.monotonic() < deadline:
        link.poll(0.005)
    beat = next(w for w in board.writes if _pings(w))
    frames = _pings(beat)
    assert len(frames) == 3 and beat == p.encode_frame(frames[0].seq, p.cmd_ping()) * 3


def test_a_link_kept_alive_sends_heartbeats_while_its_thread_computes() -> None:
    board = RecordingBoard()
    link = start_session(board, CONFIG, identify_timeout_s=2.0).link
    board.writes.clear()
    deadline = time.monotonic() + DEADLINE_S
    with link.kept_alive():
        # This thread computes and never touches the link; the heartbeats come regardless.
        while sum(len(_pings(w)) for w in board.writes) < 3 and time.monotonic() < deadline:
            sum(range(10_000))
    assert sum(len(_pings(w)) for w in board.writes) >= 3


def test_a_board_lost_while_kept_alive_is_an_error_when_the_block_ends() -> None:
    board = RecordingBoard()
    link = start_session(board, CONFIG, identify_timeout_s=2.0).link
    tried = threading.Event()

    def gone(data: bytes) -> int:
        tried.set()
        raise HardwareError("the port went away")

    board.write = gone  # type: ignore[method-assign]
    with pytest.raises(HardwareError, match="the port went away"), link.kept_alive():
        assert tried.wait(DEADLINE_S)  # the heartbeat thread's write failed
