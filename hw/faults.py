"""A fixed schedule of line faults for the simulated board, the same for every run.

The simulator (``uno_sim --faults SEED:RATE``) applies it to the bytes of both directions:
each byte is corrupted (one bit flipped), dropped or duplicated with probability ``rate``,
decided by a hash of the seed, the direction and the byte's index in that direction alone.
So a seed names the faults exactly, whatever the host's timing or the way its writes are
chunked. :class:`FaultSchedule` computes the same decisions here, for the tests to check
what the simulator reports.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

__all__ = ["BOARD", "FAULT_KINDS", "HOST", "FaultCounts", "FaultSchedule", "parse_fault_report"]

HOST, BOARD = 0, 1  # directions: the bytes the host sends, the bytes the board sends
FAULT_KINDS = ("corrupt", "drop", "dup")
_M64 = (1 << 64) - 1


def _splitmix64(x: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser over uint64 values (wrapping arithmetic, as in C)."""
    with np.errstate(over="ignore"):
        x = x + np.uint64(0x9E3779B97F4A7C15)
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return x ^ (x >> np.uint64(31))


@dataclass(frozen=True)
class FaultCounts:
    """How many bytes one direction carried and how many of them were faulted."""

    sent: int
    corrupt: int
    drop: int
    dup: int


@dataclass(frozen=True)
class FaultSchedule:
    """The faults of a seed at a rate.

    Attributes:
        seed: names the schedule (a non-negative integer below 2**64).
        rate: probability that a byte is faulted, 0 to 1.
    """

    seed: int
    rate: float

    def __post_init__(self) -> None:
        if not 0 <= self.seed <= _M64:
            raise ValueError(f"fault seed must be 0 to 2**64 - 1, not {self.seed}")
        if not 0.0 <= self.rate <= 1.0:
            raise ValueError(f"fault rate must be 0 to 1, not {self.rate}")

    def kinds(self, direction: int, count: int) -> np.ndarray:
        """The fault of each of the first ``count`` bytes of ``direction``: shape (count,),
        -1 none, else an index into FAULT_KINDS."""
        index = np.arange(count, dtype=np.uint64)
        key = (np.uint64(direction) << np.uint64(62)) ^ index
        h = _splitmix64(np.uint64(self.seed) ^ _splitmix64(key))
        u = (h >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)
        kind = ((h >> np.uint64(3)) % np.uint64(3)).astype(np.int64)
        return np.where(u < self.rate, kind, -1)

    def counts(self, direction: int, sent: int) -> FaultCounts:
        """The faults among the first ``sent`` bytes of ``direction``."""
        k = self.kinds(direction, sent)
        return FaultCounts(sent, *(int(np.count_nonzero(k == i)) for i in range(3)))

    def option(self) -> list[str]:
        """The simulator's command-line option for this schedule."""
        return ["--faults", f"{self.seed}:{self.rate!r}"]


_REPORT = re.compile(r"^FAULTS (host|board) sent (\d+) corrupt (\d+) drop (\d+) dup (\d+)$", re.M)


def parse_fault_report(text: str) -> dict[int, FaultCounts]:
    """The simulator's FAULTS lines (written when it ends), by direction."""
    return {
        HOST if m[1] == "host" else BOARD: FaultCounts(*(int(g) for g in m.groups()[1:]))
        for m in _REPORT.finditer(text)
    }
