"""Sweeps on real Dask clusters: a LocalCluster of processes, and a scheduler and two workers
started with Dask's own command line on the loopback address; kills, resumes, limits."""

from __future__ import annotations

import functools
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.core.polyline import polyline_length
from harness.core.scenario_file import load_scenario
from harness.sweep.engine import run_sweep
from harness.sweep.runs import Limits
from harness.sweep.storage import VOLATILE, path_of, read_runs
from tests.conftest import ROOT
from tests.harness.sweep import sweep_faults
from tests.harness.sweep.suites import LINE, write_suite

distributed = pytest.importorskip("distributed")

#: The tiny suite's families and planner: 4 scenarios x 3 seeds.
FAMILIES = {"open": 2, "sparse": 2}
PLANNERS = LINE + "samples = 51\nseeds = 3\n"
RUNS = 4 * 3


def _suite(path: Path, name: str = "tiny", seed: int = 11) -> Path:
    return write_suite(path, name, seed, FAMILIES, PLANNERS)


def _stable(sweep_dir: Path) -> list[dict]:
    """The rows without the columns that depend on when and where a run ran."""
    rows = read_runs(sweep_dir).to_pylist()
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


def _same(a: list[dict], b: list[dict]) -> bool:
    def norm(v: object) -> object:
        return "nan" if isinstance(v, float) and math.isnan(v) else v

    return [{k: norm(v) for k, v in r.items()} for r in a] == [
        {k: norm(v) for k, v in r.items()} for r in b
    ]


def _ids_without(out: Path, part: Path) -> set[str]:
    """Run ids stored in every part of ``out`` but ``part``."""
    import pyarrow.parquet as pq

    ids: set[str] = set()
    for p in (out / "runs").glob("part-*.parquet"):
        if p != part:
            ids.update(pq.read_table(p, columns=["run_id"]).column(0).to_pylist())
    return ids


def _scenarios_of(reference: Path, out: Path) -> Path:
    """A sweep folder holding the reference's manifest and scenarios but no runs yet."""
    shutil.copytree(reference / "scenarios", out / "scenarios")
    shutil.copy(reference / "sweep.json", out / "sweep.json")
    return out


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """A LocalCluster of two worker processes on 127.0.0.1; yields the scheduler address."""
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
        host="127.0.0.1", silence_logs=50,
    ) as lc:  # fmt: skip
        yield lc.scheduler_address


@pytest.fixture(scope="module")
def reference(cluster: str, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted sweep from the command line, on the module's cluster (the sweeps of
    the report, storage and load tests start their own LocalClusters)."""
    base = tmp_path_factory.mktemp("reference")
    suite = _suite(base / "tiny.toml")
    out = base / "sweep"
    code = main(["sweep", str(suite), "--out", str(out), "--scheduler", cluster, "--quiet"])
    assert code == 0
    return out


def test_an_uninterrupted_sweep_stores_one_row_per_run_with_the_reference(reference) -> None:
    rows = read_runs(reference).to_pylist()
    assert len(rows) == RUNS == len({r["run_id"] for r in rows})
    assert {r["seed"] for r in rows} == {0, 1, 2}
    assert (reference / "runs.parquet").is_file()
    assert len({r["worker"] for r in rows}) >= 1
    for r in rows:
        scen = (reference / "scenarios" / f"{r['scenario']}.toml").read_text()
        assert f"family = {json.dumps(r['family'])}" in scen
        if r["success"]:
            # The straight line is the shortest path wherever it is clear: a gap of zero,
            # against a reference the generator computed with another planner.
            assert abs(r["gap_pct"]) < 1e-4
            assert r["min_clearance_cm"] > 0
            assert r["motion_time_s"] > 0
            # The stored path is the run's: from the scene's start to its goal, as long.
            scenario = load_scenario(reference / "scenarios" / f"{r['scenario']}.toml")
            path = path_of(r)
            np.testing.assert_allclose(path[[0, -1]], [scenario.start, scenario.goal], atol=1e-5)
            assert polyline_length(path) == pytest.approx(r["length_cm"], abs=1e-4)
        else:
            assert r["failure_reason"] == "path_rejected"
            assert "leaves the acceptable area" in r["failure_detail"]
            assert path_of(r).shape == (0, 2)


def test_a_worker_killed_mid_sweep_loses_no_run(reference, cluster, tmp_path) -> None:
    suite = _suite(tmp_path / "tiny.toml")
    target = "open_00001/line/1"
    marker = tmp_path / "killed"
    run_fn = functools.partial(sweep_faults.kill_worker_once, marker, target)
    out = tmp_path / "sweep"
    summary = run_sweep(suite, out, scheduler=cluster, batch=2, stream=None, run_fn=run_fn)
    assert marker.exists(), "the worker was not killed"
    assert summary.ran == RUNS
    assert _same(_stable(out), _stable(reference))


def test_a_sweep_killed_at_any_point_resumes_without_running_a_run_twice(
    reference, cluster, tmp_path
) -> None:
    suite = _suite(tmp_path / "tiny.toml")
    out, gate = tmp_path / "sweep", tmp_path / "gate"
    free = ("open_00000", "open_00001")
    script = (
        "import functools, pathlib, sys\n"
        "from harness.sweep.engine import run_sweep\n"
        "from harness.sweep.runs import Limits\n"
        "from tests.harness.sweep import sweep_faults\n"
        f"fn = functools.partial(sweep_faults.gated, pathlib.Path({str(gate)!r}), {free!r})\n"
        f"run_sweep({str(suite)!r}, {str(out)!r}, scheduler={cluster!r}, batch=1, "
        "limits=Limits(timeout_s=120.0), stream=None, run_fn=fn)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, env=env)
    try:
        # The runs of two scenarios are free, the others wait at the gate: kill the driver
        # once some runs are stored.
        end = time.monotonic() + 100
        while len(list((out / "runs").glob("part-*.parquet"))) < 3 and time.monotonic() < end:
            assert proc.poll() is None, "the sweep ended before it was killed"
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        gate.touch()  # lets the orphaned runs on the cluster finish
    before = {r["run_id"] for r in read_runs(out).to_pylist()}
    assert 3 <= len(before) < RUNS
    assert all(i.split("/")[0] in free for i in before)
    # A part cut short by a lost machine: its runs are missing, not an error.
    part = sorted((out / "runs").glob("part-*.parquet"))[-1]
    lost = set(read_runs(out).column("run_id").to_pylist()) - _ids_without(out, part)
    part.write_bytes(part.read_bytes()[:20])
    before -= lost
    summary = run_sweep(suite, out, scheduler=cluster, resume=True, stream=None)
    assert (out / "runs" / f"corrupt-{part.name}").is_file()
    assert summary.skipped == len(before) and summary.ran == RUNS - len(before)
    after = read_runs(out).to_pylist()
    assert len(after) == len({r["run_id"] for r in after}) == RUNS
    assert _same(_stable(out), _stable(reference))


def test_runs_that_hang_exhaust_memory_crash_or_raise_are_failed_rows(
    reference, cluster, tmp_path
) -> None:
    suite = _suite(tmp_path / "tiny.toml")
    out = _scenarios_of(reference, tmp_path / "sweep")
    summary = run_sweep(
        suite, out, scheduler=cluster, resume=True, batch=RUNS,
        limits=Limits(timeout_s=2.0, memory_mb=1024), stream=None, run_fn=sweep_faults.faulty,
    )  # fmt: skip
    assert summary.ran == RUNS
    rows = read_runs(out).to_pylist()
    reason = {r["run_id"]: r["failure_reason"] for r in rows}
    assert reason.pop("open_00000/line/1") == "timeout"
    for run_id, why in reason.items():
        # The runs after the killed one ran on in a fresh child.
        expected = ("memory",) if run_id.endswith("/2") else ("", "path_rejected")
        assert why in expected, (run_id, why)


def test_dask_cli_scheduler_and_two_workers_on_loopback(reference, tmp_path) -> None:
    """.venv's own `dask scheduler` and `dask worker`, as separate processes started outside
    the checkout and without PYTHONPATH, import planar2r from its editable install."""
    dask = Path(sys.executable).parent / "dask"
    sched_file = tmp_path / "scheduler.json"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    common = {"cwd": outside, "env": env, **quiet}
    procs = [
        subprocess.Popen(
            [str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--no-dashboard", "--scheduler-file", str(sched_file)],
            **common,
        )
    ]  # fmt: skip
    try:
        end = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < end:
            time.sleep(0.05)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [str(dask), "worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                     "--no-dashboard"],
                    **common,
                )
            )  # fmt: skip
        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        suite = _suite(tmp_path / "tiny.toml")
        # The scenarios are the reference's (a fresh sweep would generate the same files).
        out = _scenarios_of(reference, tmp_path / "sweep")
        code = main(
            ["sweep", str(suite), "--out", str(out), "--scheduler", address, "--resume", "--quiet"]
        )
        assert code == 0
        assert _same(_stable(out), _stable(reference))
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _refused(capsys, code: int) -> str:
    err = capsys.readouterr().err
    assert code != 0
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    return lines[0]


def test_a_scheduler_that_does_not_answer_is_a_clear_error_and_nothing_is_written(
    tmp_path, capsys
) -> None:
    import socket

    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    suite = _suite(tmp_path / "tiny.toml")
    out = tmp_path / "sweep"
    code = main(["sweep", str(suite), "--out", str(out), "--scheduler", f"tcp://127.0.0.1:{port}"])
    line = _refused(capsys, code)
    assert f"127.0.0.1:{port}" in line and "no Dask scheduler answers" in line
    assert not out.exists()


def test_resume_refuses_a_folder_of_another_suite_naming_both(reference, tmp_path, capsys) -> None:
    other = _suite(tmp_path / "other.toml", name="other", seed=12)
    code = main(["sweep", str(other), "--out", str(reference), "--resume", "--quiet"])
    line = _refused(capsys, code)
    assert "'tiny'" in line and "'other'" in line and str(other) in line
    code = main(["sweep", str(_suite(tmp_path / "tiny.toml")), "--out", str(reference)])
    assert "already holds a sweep" in _refused(capsys, code)


@pytest.mark.parametrize(
    ("option", "shown"),
    [
        (["--workers", "0"], "--workers must be at least 1 (got 0)"),
        (["--batch", "0"], "--batch must be at least 1 (got 0)"),
        (["--timeout", "-2"], "--timeout must be a positive number of seconds (got -2.0)"),
        (["--memory-mb", "1"], "--memory-mb must be at least 16 (got 1)"),
    ],
)
def test_bad_options_are_refused_before_anything_starts(option, shown, tmp_path, capsys) -> None:
    out = tmp_path / "sweep"
    code = main(["sweep", str(_suite(tmp_path / "tiny.toml")), "--out", str(out), *option])
    assert shown in _refused(capsys, code)
    assert not out.exists()


def test_a_row_stores_the_history_its_planner_reported(case2, monkeypatch, tmp_path) -> None:
    import harness.bench.run
    from harness.sweep.engine import run_planner
    from harness.sweep.runs import RunSpec, base_row, run_outcome
    from harness.sweep.storage import history_of, write_manifest, write_part
    from harness.sweep.suite import Suite
    from planners import PlanStats, Solution, build_planner

    planner = build_planner(case2, "bezier")
    plain = planner.solve
    history = ((0.001, 90.0), (0.0015, 90.0), (0.002, 80.5), (0.004, 70.25))

    def anytime(scenario, *, budget_s, seed):  # type: ignore[no-untyped-def]
        path = plain(scenario, budget_s=budget_s, seed=seed).path
        return Solution(path, PlanStats(0.005, deterministic=False, history=history))

    planner.solve = anytime  # type: ignore[method-assign]
    monkeypatch.setattr(
        harness.bench.run,
        "build_planner",
        lambda scenario, name: planner if name == "bezier" else build_planner(scenario, name),
    )
    # The fake anytime planner, a curve (no history) and a failed run.
    runs = [RunSpec("case2", "bezier", 0), RunSpec("case2", "nurbs", 0)]
    rows = [{**base_row(s, case2, "s", ""), **run_outcome(run_planner, case2, s)} for s in runs]
    assert rows[0]["success"] and rows[0]["planning_time_s"] == 0.005 and rows[1]["success"]
    out = tmp_path / "sweep"
    write_manifest(out, Suite("s", "", 1, (("open", 1),), {}, tmp_path / "s.toml", "ab" * 32))
    write_part(out / "runs", "part-a.parquet", [*rows, {"run_id": "case2/astar/0"}])
    stored = {r["run_id"]: history_of(r) for r in read_runs(out).to_pylist()}
    # The repeated 90.0 is no change of the best path; the rest is stored as reported.
    np.testing.assert_array_equal(stored["case2/bezier/0"][0], [0.001, 0.002, 0.004])
    np.testing.assert_array_equal(stored["case2/bezier/0"][1], [90.0, 80.5, 70.25])
    for empty in ("case2/nurbs/0", "case2/astar/0"):
        assert stored[empty][0].size == stored[empty][1].size == 0


def test_an_ompl_rrt_star_rows_history_is_on_the_clock_of_its_planning_time(case1) -> None:
    from harness.sweep.engine import run_planner
    from harness.sweep.runs import RunSpec, base_row, run_outcome

    spec = RunSpec("case1", "ompl_rrt_star_tip", 2)
    row = {**base_row(spec, case1, "s", ""), **run_outcome(run_planner, case1, spec)}
    assert row["success"] and row["budget_checks"] > 0  # slices that end on counts
    times, lengths = np.array(row["history_time_s"]), np.array(row["history_length_cm"])
    assert len(times) == len(lengths) > 3
    assert times[0] > 0.0 and np.all(np.diff(times) > 0.0)
    # Since the budget started, on the planner's clock: never past its planning time.
    assert times[-1] <= row["planning_time_s"] + 1e-9
    assert np.all(np.diff(lengths) < 0.0)  # tip space: only improvements are changes
    # The history ends with the path the run returned (simplified, in tip space: no longer).
    assert lengths[-1] == pytest.approx(row["length_cm"], abs=1e-6)
    assert lengths[0] >= row["length_cm"]
