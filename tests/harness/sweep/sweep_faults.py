"""Runs that misbehave on purpose, for the sweep tests: they run on Dask workers (importable)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np

from harness.core.scenario import Scenario
from harness.sweep.engine import run_planner


def faulty(scenario: Scenario, planner: str, seed: int) -> dict[str, Any]:
    """Seed 1 hangs (on ``open_00000``), 2 exhausts memory, 3 crashes, 4 raises; others run."""
    if seed == 1 and scenario.name == "open_00000":
        time.sleep(3600)
    if seed == 2:
        hog = np.ones(1 << 40, dtype=np.uint8)  # 1 TiB: beyond any memory limit
        return {"states": int(hog[0])}
    if seed == 3:
        os.kill(os.getpid(), signal.SIGSEGV)
    if seed == 4:
        raise ValueError("a planner bug")
    return run_planner(scenario, planner, seed)


def kill_worker_once(
    marker: Path, target: str, scenario: Scenario, planner: str, seed: int
) -> dict[str, Any]:
    """Kill the Dask worker process the first time run ``target`` runs (``marker`` notes it)."""
    if f"{scenario.name}/{planner}/{seed}" == target:
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass
        else:
            os.close(fd)
            # The run executes in a child the worker forked: its parent is the worker.
            os.kill(os.getppid(), signal.SIGKILL)
            os.kill(os.getpid(), signal.SIGKILL)
    return run_planner(scenario, planner, seed)


def gated(
    gate: Path, free: tuple[str, ...], scenario: Scenario, planner: str, seed: int
) -> dict[str, Any]:
    """Runs of scenarios not in ``free`` wait until the file ``gate`` exists (at most 60 s)."""
    if scenario.name not in free:
        end = time.monotonic() + 60.0
        while not gate.exists() and time.monotonic() < end:
            time.sleep(0.02)
    return run_planner(scenario, planner, seed)
