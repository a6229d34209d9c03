"""Start-up of the command line: ``python -m harness --help`` and a Bezier plan, from the shell.

Each round is a fresh ``python -m harness`` process from the repository root, timed from its
start to its exit, as a user waits for it: imports, the plan, its check, time law and
certificate, and its trajectory file and two figures. The medians are printed at the end of
`make benchmark` (aims: ``--help`` within 0.3 s, the plan within 1.0 s on an idle machine).
No targets: a loaded machine takes longer, and that is not a fault of the code.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
ROUNDS = 7
#: What each command aims at on an idle machine [s].
AIMS_S = {"help": 0.3, "plan": 1.0}
LABEL = "plan scenarios/case1.toml --planner bezier"


def _command(name: str, out: Path) -> list[str]:
    if name == "help":
        return [sys.executable, "-m", "harness", "--help"]
    return [sys.executable, "-m", "harness", *LABEL.split(), "--out", str(out)]


@pytest.mark.parametrize("name", sorted(AIMS_S))
def test_startup(benchmark: Any, name: str, tmp_path: Path) -> None:
    command = _command(name, tmp_path)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    walls: list[float] = []

    def once() -> None:
        t0 = time.perf_counter()
        subprocess.run(command, cwd=ROOT, env=env, capture_output=True, check=True)
        walls.append(time.perf_counter() - t0)

    once()  # the first run fills the file cache and Python's bytecode cache
    walls.clear()
    benchmark.pedantic(once, rounds=ROUNDS, iterations=1)
    median = statistics.median(walls)
    benchmark.extra_info["median_s"] = round(median, 4)
    label = "--help" if name == "help" else LABEL
    benchmark.extra_info["figure"] = (
        f"python -m harness {label}: {median:.3f} s median of {len(walls)} processes "
        f"(aim: at most {AIMS_S[name]:g} s on an idle machine)"
    )
    if name == "plan":
        assert (tmp_path / "case1_bezier.npz").is_file()
