"""A batch in its own process: a run past its timeout is killed, one that crashes fails alone,
one out of memory fails without its child, and the rest of the batch goes on."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from harness.core.scenario import Scenario
from harness.sweep.generator import generate_scenario
from harness.sweep.isolation import Job, run_batch, supervise
from harness.sweep.runs import Limits, RunSpec, scenario_from_text
from harness.sweep.suite import load_suite
from tests.harness.sweep import sweep_faults
from tests.harness.sweep.suites import LINE, write_suite


def _open_scenario(tmp_path: Path) -> tuple[str, str]:
    """Scenario open_00000 of the tiny suite, as (name, TOML text), without its reference."""
    suite = load_suite(write_suite(tmp_path / "tiny.toml", "tiny", 11, {"open": 1}, LINE))
    g = generate_scenario(suite, "open", 0, reference=False)
    return g.name, g.toml


def _by_seed(scenario: Scenario, planner: str, seed: int) -> dict[str, Any]:
    """Seed 1 hangs, seed 2 exhausts its memory; every run reports its process id."""
    if seed == 1:
        time.sleep(3600)
    if seed == 2:
        hog = np.ones(1 << 40, dtype=np.uint8)  # 1 TiB: beyond any memory limit
        return {"states": int(hog[0])}
    return {"success": True, "states": os.getpid()}


def test_run_batch_records_a_crash_and_an_exception_and_goes_on(tmp_path) -> None:
    name, text = _open_scenario(tmp_path)
    specs = [RunSpec(name, "line", s) for s in (3, 4, 0, 3)]
    rows = run_batch(specs, {name: text}, Limits(timeout_s=30.0), run_fn=sweep_faults.faulty)
    reasons = [r["failure_reason"] for r in rows]
    assert reasons[0] == "crashed" and "SIGSEGV" in rows[0]["failure_detail"]
    assert reasons[1] == "error" and "a planner bug" in rows[1]["failure_detail"]
    assert reasons[2] in ("", "path_rejected")
    assert reasons[3] == "crashed"
    assert [r["run_id"] for r in rows] == [s.run_id for s in specs]


def test_run_batch_fails_a_run_whose_scenario_is_missing_or_unreadable(tmp_path) -> None:
    name, text = _open_scenario(tmp_path)
    specs = [RunSpec("absent", "line", 0), RunSpec("broken", "line", 0), RunSpec(name, "line", 0)]
    texts = {"broken": text.replace("[arm]", "[arms]"), name: text}
    rows = run_batch(specs, texts, Limits(timeout_s=30.0), run_fn=_by_seed)
    assert [r["failure_reason"] for r in rows] == ["bad_scenario", "bad_scenario", ""]
    assert rows[0]["scenario_sha256"] == "" and rows[0]["obstacle_count"] == -1
    assert rows[2]["success"] and rows[2]["states"] != os.getpid()
    assert all(r["finished_utc"] for r in rows)


def test_a_run_past_its_timeout_is_killed_and_the_next_runs_in_a_fresh_child(tmp_path) -> None:
    name, text = _open_scenario(tmp_path)
    scenario = scenario_from_text(text)
    jobs = [
        Job(pos, RunSpec(name, "line", seed), scenario, 0.5) for pos, seed in enumerate((0, 1, 0))
    ]
    ends = supervise(_by_seed, jobs, memory_mb=1024)
    assert [e.position for e in ends] == [0, 1, 2]
    first, hung, last = ends
    assert hung.outcome is None and hung.timed_out and hung.exit == "killed by SIGKILL"
    assert first.outcome is not None and last.outcome is not None
    assert first.outcome["success"] and last.outcome["success"]
    pids = {first.outcome["states"], last.outcome["states"]}
    assert len(pids) == 2 and os.getpid() not in pids


def test_a_run_out_of_memory_fails_alone_and_its_child_goes_on(tmp_path) -> None:
    name, text = _open_scenario(tmp_path)
    scenario = scenario_from_text(text)
    seeds = (0, 2, 0)
    jobs = [Job(pos, RunSpec(name, "line", seed), scenario, 60.0) for pos, seed in enumerate(seeds)]
    before, hog, after = supervise(_by_seed, jobs, memory_mb=256)
    assert before.outcome is not None and hog.outcome is not None and after.outcome is not None
    assert hog.outcome["failure_reason"] == "memory" and not hog.outcome["success"]
    assert not hog.timed_out and after.outcome["success"]
    assert before.outcome["states"] == after.outcome["states"] != os.getpid()


def test_a_crashed_child_is_an_ending_with_its_signal(tmp_path) -> None:
    name, text = _open_scenario(tmp_path)
    scenario = scenario_from_text(text)
    jobs = [Job(0, RunSpec(name, "line", 3), scenario, 60.0)]
    (end,) = supervise(sweep_faults.faulty, jobs, memory_mb=1024)
    assert end.outcome is None and not end.timed_out and end.exit == "killed by SIGSEGV"
