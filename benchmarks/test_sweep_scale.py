"""Scale of the sweep engine, printed side by side in one run:

- throughput of a CPU-bound run with 2 workers against 1 (target >= 1.8x on 2 cores);
- engine overhead per run with a planner that returns at once (target <= 5 ms);
- worker memory over 10,000 real runs (``line``: plan, checks, time law, certificate),
  printed after every 2,000 with the peak.
"""

from __future__ import annotations

import multiprocessing
import os
import statistics
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from benchmarks import sweep_runs
from harness.bench.progress import Progress
from harness.sweep.engine import _execute, run_planner
from harness.sweep.generator import generate_scenario
from harness.sweep.runs import Limits, RunSpec
from harness.sweep.suite import load_suite

distributed = pytest.importorskip("distributed")

#: Rounds of the throughput benchmark, each 1 worker and 2 side by side.
THROUGHPUT_ROUNDS = 3
psutil = pytest.importorskip("psutil")

SUITE = """format = 1
name = "scale"
seed = 1
[families.open]
count = 8
[planners.line]
kind = "line"
samples = 101
"""


@pytest.fixture(scope="module")
def problem(tmp_path_factory: pytest.TempPathFactory):
    base = tmp_path_factory.mktemp("scale")
    (base / "suite.toml").write_text(SUITE, encoding="utf-8")
    suite = load_suite(base / "suite.toml")
    texts = {}
    for i in range(8):
        g = generate_scenario(suite, "open", i, reference=False)
        texts[g.name] = g.toml
    return suite, texts, base


def _cluster(n: int) -> distributed.LocalCluster:
    return distributed.LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
        host="127.0.0.1", silence_logs=50,
    )  # fmt: skip


@pytest.fixture(scope="module")
def clients() -> Iterator[dict[int, distributed.Client]]:
    one, two = _cluster(1), _cluster(2)
    c1, c2 = distributed.Client(one), distributed.Client(two)
    try:
        yield {1: c1, 2: c2}
    finally:
        for c in (c1, c2):
            c.close()
        for lc in (one, two):
            lc.close()


def _runs(texts: dict[str, str], n: int) -> list[RunSpec]:
    names = sorted(texts)
    return [RunSpec(names[i % len(names)], "line", i) for i in range(n)]


def _sweep(client, problem, runs, run_fn, out: Path, batch: int | None = None) -> float:
    suite, texts, _ = problem
    workers = len(client.scheduler_info()["workers"])
    size = batch or max(1, min(64, -(-len(runs) // (4 * workers))))
    t0 = time.perf_counter()
    ran, _ = _execute(
        client, suite, runs, texts, size, Limits(), run_fn, out, Progress(len(runs), None)
    )
    wall = time.perf_counter() - t0
    assert ran == len(runs)
    return wall


def test_sweep_throughput_two_workers_vs_one(benchmark, problem, clients, tmp_path) -> None:
    runs = _runs(problem[1], 80)
    _sweep(clients[1], problem, runs[:8], sweep_runs.busy, tmp_path / "warm1")
    _sweep(clients[2], problem, runs[:8], sweep_runs.busy, tmp_path / "warm2")
    walls: dict[int, list[float]] = {1: [], 2: []}
    pool_walls: dict[int, list[float]] = {1: [], 2: []}
    ctx = multiprocessing.get_context("spawn")
    pools = {n: ctx.Pool(n) for n in (1, 2)}
    for pool in pools.values():
        pool.map(sweep_runs.busy_seed, range(4))

    def both() -> None:
        # The same work on a plain process pool, beside the sweep: what the cores give.
        for n in (1, 2):
            t0 = time.perf_counter()
            pools[n].map(sweep_runs.busy_seed, [r.seed for r in runs], chunksize=4)
            pool_walls[n].append(time.perf_counter() - t0)
        for n in (1, 2):
            walls[n].append(
                _sweep(
                    clients[n], problem, runs, sweep_runs.busy, tmp_path / f"r{n}{len(walls[n])}"
                )
            )

    try:
        benchmark.pedantic(both, rounds=THROUGHPUT_ROUNDS, iterations=1)
    finally:
        for pool in pools.values():
            pool.terminate()
            pool.join()
    one, two = (statistics.median(walls[n]) for n in (1, 2))
    pool_ratio = statistics.median(pool_walls[1]) / statistics.median(pool_walls[2])
    ratio = one / two
    rounds = ", ".join(f"{a / b:.2f}" for a, b in zip(walls[1], walls[2], strict=True))
    benchmark.extra_info.update(
        one_worker_s=one, two_workers_s=two, ratio=ratio, pool_ratio=pool_ratio
    )
    benchmark.extra_info["figure"] = (
        f"throughput, {len(runs)} CPU-bound runs, median of {THROUGHPUT_ROUNDS} side by side: "
        f"1 worker "
        f"{len(runs) / one:.1f} runs/s, 2 workers {len(runs) / two:.1f} runs/s: {ratio:.2f}x "
        f"(target >= 1.8x; rounds {rounds}; load average {os.getloadavg()[0]:.1f} on "
        f"{os.cpu_count()} cores); a plain process pool, same work, same rounds: "
        f"{pool_ratio:.2f}x"
    )


def test_sweep_engine_overhead_per_run(benchmark, problem, clients, tmp_path) -> None:
    runs = _runs(problem[1], 2000)
    walls: list[float] = []

    def once() -> None:
        walls.append(
            _sweep(clients[1], problem, runs, sweep_runs.instant, tmp_path / f"o{len(walls)}")
        )

    benchmark.pedantic(once, rounds=3, iterations=1)
    per_run_ms = 1e3 * sorted(walls)[1] / len(runs)
    benchmark.extra_info["per_run_ms"] = per_run_ms
    benchmark.extra_info["figure"] = (
        f"engine overhead: {len(runs)} instant runs on 1 worker, median {per_run_ms:.3f} ms "
        "per run (target <= 5 ms; batches of 64 in a forked child, Parquet part per batch)"
    )


def test_sweep_worker_memory_over_10000_runs(benchmark, problem, clients, tmp_path) -> None:
    client = clients[2]
    rss: list[float] = []

    def worker_rss_mb() -> float:
        return max(
            v / 2**20 for v in client.run(lambda: psutil.Process().memory_info().rss).values()
        )

    def sweep() -> None:
        rss.append(worker_rss_mb())
        for chunk in range(5):
            runs = [
                RunSpec(r.scenario, r.planner, r.seed + 2000 * chunk)
                for r in _runs(problem[1], 2000)
            ]
            _sweep(
                client,
                problem,
                runs,
                run_planner,
                tmp_path / f"m{chunk}",
            )
            rss.append(worker_rss_mb())

    benchmark.pedantic(sweep, rounds=1, iterations=1)
    benchmark.extra_info.update(rss_mb=rss, peak_mb=max(rss))
    benchmark.extra_info["figure"] = (
        "worker memory (largest worker RSS, MB) at 0, 2k, 4k, 6k, 8k, 10k real `line` runs: "
        + ", ".join(f"{v:.0f}" for v in rss)
        + f"; peak {max(rss):.0f} MB, growth after the first 2,000: {rss[-1] - rss[1]:+.1f} MB"
    )
