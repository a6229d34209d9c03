"""The sweep report from 10,000 stored runs (target: 60 s or less), and its HTML's size.

The runs are the default suite's, as ``make benchmark`` swept them into
``results/sweeps/default`` just before (every planner family, stored paths), copied under new
seeds until there are at least 10,000: the report's work grows with the rows, the scenes and
the planners, and these are the default suite's 56 scenes and 12 planners.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest

from harness.sweep.report import write_report
from harness.sweep.storage import MANIFEST, part_name, read_runs, write_part

ROOT = Path(__file__).resolve().parent.parent
#: Where ``make benchmark`` sweeps the default suite; PLANAR2R_SWEEP names another sweep.
SWEEP = Path(os.environ.get("PLANAR2R_SWEEP", ROOT / "results" / "sweeps" / "default"))
RUNS = 10_000
#: Seeds of a copy are offset by this much (more than any suite's seeds).
SEED_STRIDE = 1000


@pytest.fixture(scope="module")
def ten_thousand_runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A sweep folder of at least :data:`RUNS` rows: the default sweep's, copied."""
    if not (SWEEP / MANIFEST).is_file():
        pytest.skip(f"{SWEEP} holds no sweep: run `make benchmark` (it sweeps it first)")
    rows = read_runs(SWEEP).to_pylist()
    out = tmp_path_factory.mktemp("report") / "sweep"
    out.mkdir()
    shutil.copy(SWEEP / MANIFEST, out / MANIFEST)
    shutil.copytree(SWEEP / "scenarios", out / "scenarios")
    copies = -(-RUNS // len(rows))
    for k in range(copies):
        copied = []
        for r in rows:
            seed = int(r["seed"]) + k * SEED_STRIDE
            copied.append({**r, "seed": seed, "run_id": f"{r['scenario']}/{r['planner']}/{seed}"})
        write_part(out / "runs", part_name("bench", k), copied)
    return out


def test_report_from_10000_stored_runs(benchmark, ten_thousand_runs: Path, tmp_path) -> None:
    rows = read_runs(ten_thousand_runs).num_rows
    walls: list[float] = []

    def report() -> None:
        t0 = time.perf_counter()
        write_report(ten_thousand_runs, tmp_path / f"r{len(walls)}")
        walls.append(time.perf_counter() - t0)

    benchmark.pedantic(report, rounds=1, iterations=1)
    html_mb = (tmp_path / "r0" / "index.html").stat().st_size / 1e6
    default_html = ROOT / "results" / "sweep" / "index.html"
    default_mb = default_html.stat().st_size / 1e6 if default_html.is_file() else float("nan")
    benchmark.extra_info["figure"] = (
        f"{rows:,} stored runs ({len(list((ten_thousand_runs / 'scenarios').glob('*.toml')))} "
        f"scenes) reported in {walls[0]:.1f} s (target <= 60 s); their index.html "
        f"{html_mb:.1f} MB; the default suite's results/sweep/index.html {default_mb:.1f} MB "
        "(target <= 20 MB)"
    )
