"""Runs for the sweep benchmarks (importable by Dask workers): one that returns at once, one
that keeps a core busy for a fixed amount of work."""

from __future__ import annotations

from typing import Any

from harness.core.scenario import Scenario

#: Iterations of the busy run: about 10 ms of pure Python on this machine.
BUSY_ITERATIONS = 200_000


def instant(scenario: Scenario, planner: str, seed: int) -> dict[str, Any]:
    """A planner that returns at once: what is left of a run's time is the engine's."""
    return {"success": True, "length_cm": 1.0, "planning_time_s": 0.0}


def busy_seed(seed: int) -> int:
    """A fixed amount of CPU work (no I/O, no sleeping)."""
    acc = seed
    for i in range(BUSY_ITERATIONS):
        acc = (acc * 1103515245 + i) % 2147483648
    return acc


def busy(scenario: Scenario, planner: str, seed: int) -> dict[str, Any]:
    """A run of :func:`busy_seed`'s work, so that throughput measures cores."""
    return {"success": True, "states": busy_seed(seed)}
