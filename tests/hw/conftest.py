"""Fixtures of the hardware tests: the firmware, simulator and native library, built once;
and the simulated boards' tests kept on one pytest-xdist worker, one at a time."""

from __future__ import annotations

import fcntl
from pathlib import Path

import pytest

from hw.build import BUILD, build_all
from tests.conftest import SERIAL_GROUP

HERE = Path(__file__).resolve().parent

#: The modules here that start no simulated board. Every other test module of this folder
#: starts one (SimulatedUno, BootloaderUno, ``hw.replay --sim`` in a subprocess, hw.stress,
#: the twin): simavr runs paced to the wall clock, and a board starved of CPU by a second
#: simulator misses its deadlines, so under pytest-xdist (``--dist loadgroup``) all their
#: tests are in :data:`tests.conftest.SERIAL_GROUP`, run in turn on one worker while the
#: other workers run the rest. A new module is in the group unless it is named here.
WITHOUT_SIMULATOR = frozenset(
    {
        "test_hw_config.py",
        "test_hw_find_board.py",
        "test_hw_link_heartbeats.py",
        "test_hw_parser_fuzz.py",
        "test_hw_plan.py",
        "test_hw_torque_check.py",
        "test_stepper_physics.py",
        "test_protocol_codes.py",
        "test_replay_input_fuzz.py",
    }
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Put every test of a module of this folder that starts a board in the serial group."""
    for item in items:
        if item.path.parent == HERE and item.path.name not in WITHOUT_SIMULATOR:
            item.add_marker(pytest.mark.xdist_group(SERIAL_GROUP))


@pytest.fixture(scope="session", autouse=True)
def built() -> dict:
    """build_all once per process; pytest-xdist's workers take turns (a lock file in build/,
    released when it is closed), so that none reads a file another is still writing."""
    BUILD.mkdir(parents=True, exist_ok=True)
    with (BUILD / ".build.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        return build_all(quiet=True)
