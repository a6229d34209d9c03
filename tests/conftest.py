"""Shared fixtures: the shipped scenarios and a way to write edited copies of them."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from harness.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="session")
def case1() -> Scenario:
    return load_scenario(SCENARIOS / "case1.toml")


@pytest.fixture(scope="session")
def case2() -> Scenario:
    return load_scenario(SCENARIOS / "case2.toml")


@pytest.fixture
def edited_case(tmp_path: Path) -> Callable[..., Path]:
    """Write case2.toml with text replacements to a temporary file and return its path."""

    def make(*replacements: tuple[str, str], name: str = "edited.toml") -> Path:
        text = (SCENARIOS / "case2.toml").read_text(encoding="utf-8")
        for old, new in replacements:
            assert old in text, f"fixture text not found: {old!r}"
            text = text.replace(old, new, 1)
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return make
