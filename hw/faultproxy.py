"""A pty between the host and a board that corrupts, drops and duplicates bytes, both ways.

For the link tests: the simulated UART never loses a byte, so loss has to be injected.
"""

from __future__ import annotations

import contextlib
import os
import random
import select
import threading
import tty
from dataclasses import dataclass, field

__all__ = ["FaultyProxy"]


@dataclass
class FaultyProxy:
    """Open a pty for the host and forward it to ``board_port`` with faults.

    A fraction ``rate`` of the bytes, in either direction, is corrupted (one bit flipped),
    dropped or duplicated, the three equally often; ``counts`` records how many of each.

    Attributes:
        board_port: the board's serial device (a simulator's pty).
        rate: probability that a byte is faulted.
        seed: seed of the fault generator.
    """

    board_port: str
    rate: float = 0.01
    seed: int = 0
    counts: dict[str, int] = field(default_factory=lambda: {"corrupt": 0, "drop": 0, "dup": 0})

    def __post_init__(self) -> None:
        self._rng = random.Random(self.seed)
        self._master, slave = os.openpty()
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        self._slave = slave
        self._board = os.open(self.board_port, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self._board)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._pump, name="fault proxy", daemon=True)
        self._thread.start()

    def _mangle(self, data: bytes) -> bytes:
        out = bytearray()
        for b in data:
            r = self._rng.random() * 3.0
            if r < self.rate:
                self.counts["drop"] += 1
                continue
            if r < 2 * self.rate:
                self.counts["corrupt"] += 1
                b ^= 1 << self._rng.randrange(8)
            elif r < 3 * self.rate:
                self.counts["dup"] += 1
                out.append(b)
            out.append(b)
        return bytes(out)

    def _pump(self) -> None:
        routes = {self._master: self._board, self._board: self._master}
        while not self._stop.is_set():
            ready, _, _ = select.select(list(routes), [], [], 0.05)
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    return
                if data:
                    os.write(routes[fd], self._mangle(data))

    def close(self) -> None:
        """Stop forwarding and close the ptys."""
        self._stop.set()
        self._thread.join(1.0)
        for fd in (self._master, self._slave, self._board):
            with contextlib.suppress(OSError):
                os.close(fd)
