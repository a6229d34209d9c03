"""Fixtures of the hardware tests: the firmware, simulator and native library, built once."""

from __future__ import annotations

import pytest

from hw.build import build_all


@pytest.fixture(scope="session", autouse=True)
def built() -> dict:
    return build_all(quiet=True)
