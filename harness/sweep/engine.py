"""Sweeps: every planner of a suite on every generated scenario and seed, on Dask, one row a run.

``python -m harness sweep SUITE --out DIR`` generates the suite's scenarios into
``DIR/scenarios/``, then runs planners x scenarios x seeds on a Dask cluster: a
``LocalCluster`` with one worker process per core, or an existing cluster (``--scheduler``).
This module is the driver: it plans the runs, submits them in batches (so the engine costs
well under 5 ms a run) and stores each finished batch at once; :func:`run_planner` is what
one run does. Around it:

- :mod:`harness.sweep.suite` reads the suite file, :mod:`harness.sweep.generator` draws its
  scenarios;
- :mod:`harness.sweep.runs`: one run's key, limits and row;
- :mod:`harness.sweep.isolation`: the Dask task, a batch run in a child process the worker
  forks, so that a run which hangs past its hard timeout is killed and one that exhausts its
  memory limit fails alone;
- :mod:`harness.sweep.storage`: the folder on disk, one Parquet part file per batch (a
  sweep killed at any point keeps every finished run, and ``--resume`` runs only the runs no
  part file holds), and :func:`~harness.sweep.storage.read_runs`, the table.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

from harness.bench.progress import Progress
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from harness.sweep.generator import generate_scenario
from harness.sweep.isolation import run_batch
from harness.sweep.runs import (
    Limits,
    RunFailed,
    RunFn,
    RunSpec,
    SweepError,
    base_row,
    git_commit,
    scenario_from_text,
)
from harness.sweep.storage import (
    check_folder,
    part_name,
    stored_history,
    stored_ids,
    stored_path,
    write_all_runs,
    write_manifest,
    write_part,
    write_text,
)
from harness.sweep.suite import Suite, load_suite

__all__ = ["SweepSummary", "generate_task", "run_planner", "run_sweep"]

#: How long a scheduler address may take to answer [s].
CONNECT_TIMEOUT_S = 5.0
#: Most runs in one Dask task.
MAX_BATCH = 64


def run_planner(scenario: Scenario, planner_name: str, seed: int) -> dict[str, Any]:
    """The default run: :func:`harness.bench.run.run_once` (plan, check every sample, time the
    path, certify the trajectory), as the outcome columns of its row: the record's own
    metrics under the sweep's names, and every other registered metric under its own, the
    stored path and the stored anytime history (:func:`~harness.sweep.storage.stored_history`).

    Returns:
        The outcome columns of a successful run.

    Raises:
        RunFailed: no path, a rejected path, a trajectory that collides or another planning
            error, with its reason word (one of :data:`harness.bench.run.FAILURES`).
        Exception: an error the planner raised, unchanged.
    """
    from harness.bench.run import run_once

    outcome = run_once(scenario, planner_name, seed=seed)
    r = outcome.record
    if not r.success:
        # A verdict on the run is stored under its own word; any other error goes on to
        # _outcome, which names it (a bad planner table, memory, a planner's bug).
        if r.failure != "error":
            raise RunFailed(r.failure, r.failure_detail, budget_ended=r.budget_ended)
        outcome.unwrap()
    history_time_s, history_length_cm = stored_history(r.history)
    return {
        "planner_kind": r.kind,
        "success": True,
        "length_cm": r.length_cm,
        "arc_length_cm": r.arc_length_cm,
        "min_clearance_cm": r.min_clearance_cm,
        "max_curvature_per_cm": r.max_curvature_per_cm,
        "smoothness_per_cm": r.curvature_sq_integral_per_cm,
        "motion_time_s": r.motion_time_s,
        **r.metrics,
        "planning_time_s": r.planner_time_s,
        "simplification_time_s": r.simplification_time_s,
        "iterations": r.iterations,
        "states": r.states,
        "collision_checks": r.collision_checks,
        "path_xy_cm": stored_path(outcome.unwrap().plan.path.xy),
        "history_time_s": history_time_s,
        "history_length_cm": history_length_cm,
    }


# -- the driver ------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did.

    Attributes:
        out: the sweep folder.
        total: runs in the sweep.
        ran: runs this invocation ran.
        failed: of those, the failed runs.
        skipped: runs already stored (resume).
        wall_s: wall time of this invocation [s].
        workers: Dask workers used.
    """

    out: Path
    total: int
    ran: int
    failed: int
    skipped: int
    wall_s: float
    workers: int


@dataclass
class _Cluster:
    """A Dask client, and the LocalCluster it owns (None on an existing scheduler)."""

    client: Any
    cluster: Any = None
    workers: int = 0

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


def _connect(scheduler: str | None, workers: int | None) -> _Cluster:
    """A Dask client on the given scheduler, or on a new LocalCluster of worker processes."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(  # type: ignore[no-untyped-call]
                scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False
            )
        except (OSError, TimeoutError, ValueError) as e:
            raise SweepError(
                f"--scheduler {scheduler}: no Dask scheduler answers there within "
                f"{CONNECT_TIMEOUT_S:g} s ({type(e).__name__}); nothing was written"
            ) from None
        n = len(client.scheduler_info().get("workers", {}))
        return _Cluster(client, None, n)
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address="127.0.0.1:0",  # loopback, a free port: never 8787 taken by another
        silence_logs=50,
        host="127.0.0.1",
    )
    client = Client(cluster, set_as_default=False)  # type: ignore[no-untyped-call]
    return _Cluster(client, cluster, n)


def _runs(suite: Suite, first: Scenario) -> list[RunSpec]:
    """Every run: scenarios in suite order, planners in file order, seeds 0..seeds-1."""
    from planners import build_planner

    seeds = {name: build_planner(first, name).seeds for name in suite.planners}
    names = [f"{fam}_{i:05d}" for fam, i in suite.members()]
    return [RunSpec(s, p, k) for s in names for p in suite.planners for k in range(seeds[p])]


def _batches(runs: Sequence[RunSpec], size: int) -> Iterator[list[RunSpec]]:
    for i in range(0, len(runs), size):
        yield list(runs[i : i + size])


def run_sweep(
    suite_path: str | Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    batch: int | None = None,
    limits: Limits | None = None,
    stream: TextIO | None = sys.stderr,
    run_fn: RunFn = run_planner,
    max_runs: int | None = None,
) -> SweepSummary:
    """Generate a suite's scenarios (where missing) and run every missing run on Dask.

    Args:
        suite_path: the suite TOML file.
        out: the sweep folder: ``sweep.json``, ``scenarios/``, ``runs/part-*.parquet``.
        scheduler: address of an existing Dask scheduler; None starts a LocalCluster.
        workers: LocalCluster worker processes (default: one per core).
        resume: finish the sweep in ``out`` (which must be of the same suite file); a new or
            empty ``out`` starts the sweep.
        batch: runs per Dask task (default: enough tasks to keep every worker busy, at most
            64 runs a task).
        limits: hard timeout and memory limit of a run.
        stream: where the progress bar goes (None: nowhere).
        run_fn: what one run does (tests swap in planners that hang or crash).
        max_runs: stop after this many runs (a partial sweep, for tests and trials).

    Raises:
        SuiteError: a bad suite file.
        SweepError: a bad option, an unreachable scheduler, or a folder of another suite.
    """
    t0 = time.monotonic()
    out = Path(out)
    suite = load_suite(suite_path)
    limits = limits or Limits()
    if workers is not None and workers < 1:
        raise SweepError(f"--workers must be at least 1 (got {workers})")
    if batch is not None and batch < 1:
        raise SweepError(f"--batch must be at least 1 (got {batch})")
    check_folder(out, suite, resume)
    conn = _connect(scheduler, workers)
    try:
        n_workers = max(conn.workers, 1)
        scen_dir = out / "scenarios"
        write_manifest(out, suite)
        texts = _generate(conn.client, suite, scen_dir)
        first = load_scenario(scen_dir / f"{next(iter(texts))}.toml")
        runs = _runs(suite, first)
        pending = _pending(runs, stored_ids(out))
        missing = pending if max_runs is None else pending[:max_runs]
        size = batch or max(1, min(MAX_BATCH, math.ceil(len(missing) / (4 * n_workers))))
        skipped = len(runs) - len(pending)
        progress = Progress(len(runs), stream, already=skipped)
        ran, failed = _execute(
            conn.client, suite, missing, texts, size, limits, run_fn, out, progress
        )
        progress.close()
        if not set(r.run_id for r in runs) - stored_ids(out):
            write_all_runs(out)
    finally:
        conn.close()
    return SweepSummary(out, len(runs), ran, failed, skipped, time.monotonic() - t0, n_workers)


def _pending(runs: Sequence[RunSpec], stored: set[str]) -> list[RunSpec]:
    return [r for r in runs if r.run_id not in stored]


def generate_task(suite: Suite, family: str, index: int) -> tuple[str, str]:
    """Dask task: one scenario of the suite, as (name, TOML text)."""
    g = generate_scenario(suite, family, index)
    return g.name, g.toml


def _generate(client: Any, suite: Suite, scen_dir: Path) -> dict[str, str]:
    """Every scenario's TOML text by name; the missing files are generated on the cluster."""
    from distributed import as_completed

    texts: dict[str, str] = {}
    todo = []
    for fam, i in suite.members():
        path = scen_dir / f"{fam}_{i:05d}.toml"
        if path.is_file():
            texts[path.stem] = path.read_text(encoding="utf-8")
        else:
            todo.append((fam, i))
    if todo:
        futures = [client.submit(generate_task, suite, fam, i, pure=False) for fam, i in todo]
        for fut in as_completed(futures, loop=client.loop):  # type: ignore[no-untyped-call]
            name, text = fut.result()
            write_text(scen_dir / f"{name}.toml", text)
            texts[name] = text
    return {f"{fam}_{i:05d}": texts[f"{fam}_{i:05d}"] for fam, i in suite.members()}


def _execute(
    client: Any,
    suite: Suite,
    runs: Sequence[RunSpec],
    texts: Mapping[str, str],
    size: int,
    limits: Limits,
    run_fn: RunFn,
    out: Path,
    progress: Progress,
) -> tuple[int, int]:
    """Submit the runs in batches and store each finished batch at once."""
    from distributed import as_completed

    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    commit = git_commit()
    stamp = f"{datetime.now(UTC):%Y%m%dT%H%M%S}-{os.getpid()}"
    futures = {}
    for k, specs in enumerate(_batches(runs, size)):
        batch_texts = {s.scenario: texts[s.scenario] for s in specs}
        fut = client.submit(
            run_batch, specs, batch_texts, limits, suite=suite.name, commit=commit,
            run_fn=run_fn, pure=False,
        )  # fmt: skip
        futures[fut] = (k, specs)
    ran = failed = 0
    try:
        for fut in as_completed(list(futures), loop=client.loop):  # type: ignore[no-untyped-call]
            k, specs = futures[fut]
            try:
                rows = fut.result()
            except Exception as e:  # the worker died under this batch again and again
                rows = [
                    {**base_row(s, scenario_from_text(texts[s.scenario]), suite.name, commit),
                     "failure_reason": "worker_lost",
                     "failure_detail": f"{type(e).__name__}: {e}"[:500]}
                    for s in specs
                ]  # fmt: skip
            write_part(runs_dir, part_name(stamp, k), rows)
            bad = sum(1 for r in rows if not r.get("success"))
            ran += len(rows)
            failed += bad
            progress.update(len(rows), bad)
    finally:
        for fut in futures:
            fut.release()
    return ran, failed
