"""`make benchmark` ends by naming each missed speed target, or by saying that all were met.

A small pytest-benchmark session runs in a child process with benchmarks/conftest.py as a
plugin: benchmarks named like the real ones, one made slower than its target on purpose.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path

from benchmarks.conftest import TARGETS_MS
from tests.conftest import ROOT

# Every benchmark that has a target, as benchmarks/conftest.py lists them.
TARGETS = tuple(TARGETS_MS)
# One benchmark per target, as the real ones are named; the one named TOO_SLOW sleeps
# 3 ms a round (never less, on any machine), the others call a no-op (well under the 2 us
# of the smallest target, averaged over 1,000 calls a round).
SESSION = """
import time

import pytest

TOO_SLOW = {slow!r}
CASES = pytest.mark.parametrize("case", ["case1"])


def _measure(benchmark, seconds):
    if seconds:
        benchmark.pedantic(time.sleep, args=(seconds,), rounds=3, iterations=1)
    else:
        benchmark.pedantic(int, rounds=3, iterations=1000)
"""
BENCHMARK = """

@CASES
def {name}(benchmark, case):
    _measure(benchmark, 0.003 if {name!r} == TOO_SLOW else 0.0)
"""


def _outside_xdist(env: Mapping[str, str]) -> dict[str, str]:
    """``env`` without pytest-xdist's worker variables: a child session that inherits
    PYTEST_XDIST_WORKER takes itself for a worker, and pytest-benchmark then refuses
    --benchmark-only."""
    return {k: v for k, v in env.items() if not k.startswith("PYTEST_XDIST_")}


def _run(tmp_path: Path, slow: str, targets=TARGETS) -> tuple[list[str], Path]:
    (tmp_path / "pytest.ini").write_text("[pytest]\n", encoding="utf-8")
    text = SESSION.format(slow=slow) + "".join(BENCHMARK.format(name=n) for n in targets)
    (tmp_path / "test_fake_speed.py").write_text(text, encoding="utf-8")
    speed_md = tmp_path / "out" / "speed.md"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-c",
            str(tmp_path / "pytest.ini"),
            "-p",
            "benchmarks.conftest",
            "-p",
            "no:cacheprovider",
            "--benchmark-enable",
            "--benchmark-only",
            f"--benchmark-json={tmp_path / 'speed.json'}",
            f"--speed-md={speed_md}",
            "-q",
            str(tmp_path / "test_fake_speed.py"),
        ],
        cwd=tmp_path,
        env={**_outside_xdist(os.environ), "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout.splitlines(), speed_md


def test_a_missed_target_is_named_in_the_last_lines(tmp_path: Path) -> None:
    lines, speed_md = _run(tmp_path, slow="test_plan_and_validate")
    tail = "\n".join(lines[-4:])
    assert "speed target MISSED: test_plan_and_validate[case1]: median" in tail
    assert "target < 2 ms" in tail
    assert f"1 of {len(TARGETS)} speed targets MISSED" in tail
    assert "all speed targets met" not in "\n".join(lines)
    table = speed_md.read_text(encoding="utf-8")
    assert "| test_plan_and_validate[case1] |" in table and "| MISSED |" in table
    assert table.count("| met |") == len(TARGETS) - 1


def test_all_targets_met_is_said_in_the_last_lines(tmp_path: Path) -> None:
    lines, speed_md = _run(tmp_path, slow="")
    met = f"all speed targets met ({len(TARGETS)} benchmarks with a target"
    assert met in "\n".join(lines[-3:])
    assert "MISSED" not in "\n".join(lines)
    assert speed_md.read_text(encoding="utf-8").count("| met |") == len(TARGETS)


def test_a_target_that_was_not_measured_is_named(tmp_path: Path) -> None:
    lines, _ = _run(tmp_path, slow="", targets=TARGETS[:-1])
    tail = "\n".join(lines[-4:])
    assert f"speed target not measured (skipped?): {TARGETS[-1]}" in tail
    assert "all speed targets met" not in tail
