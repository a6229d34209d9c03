"""The metrics registry: today's entries are the tables' own columns, and a metric registered
with one line reaches the run's record, the sweep's rows and schema, and planner_runs.csv."""

from __future__ import annotations

import itertools
import math

import pandas as pd
import pyarrow as pa
import pytest

from harness.bench import metrics
from harness.bench.metrics import METRICS, Metric, RunRecord, extra_metrics
from harness.bench.planner_table import (
    RUN_COLUMNS,
    run_columns,
    run_planner_table,
    write_planner_table,
)
from harness.bench.run import run_once
from harness.sweep.engine import run_planner
from harness.sweep.runs import RunSpec, base_row, run_outcome
from harness.sweep.storage import columns, read_runs, write_manifest, write_part
from harness.sweep.suite import Suite
from planners import NoPath, build_planner

#: Made-up metrics, a float and a count, registered by the tests below only.
TIP_DENSITY = Metric(
    "tip_samples_per_cm",
    "tip samples per cm of tip path [1/cm]",
    lambda run: len(run.plan.path.xy) / run.polyline_length_cm,
)
TRAJECTORY_SAMPLES = Metric(
    "trajectory_samples",
    "samples of the timed trajectory",
    lambda run: run.trajectory.q_rad.shape[0],
    int,
)
ADDED = ("tip_samples_per_cm", "trajectory_samples")


@pytest.fixture
def registered(monkeypatch: pytest.MonkeyPatch) -> None:
    """The two made-up metrics appended to the registry, as one line each would add them."""
    monkeypatch.setattr(metrics, "METRICS", (*metrics.METRICS, TIP_DENSITY, TRAJECTORY_SAMPLES))


def _expected(xy, q_rad) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """The made-up metrics computed here: the tip path walked point by point with math.dist."""
    walked = sum(math.dist(a, b) for a, b in itertools.pairwise(xy))
    return {"tip_samples_per_cm": len(xy) / walked, "trajectory_samples": len(q_rad)}


#: The registered metrics that are not fields of the record: the torque ones.
TORQUE = ("torque_margin", "torque_motion_time_s")


def test_the_registered_metrics_are_the_records_own_fields_then_the_torque_ones() -> None:
    names = [m.name for m in METRICS]
    own = [
        *("length_cm", "arc_length_cm", "joint_length_rad", "min_clearance_cm"),
        *("max_curvature_per_cm", "curvature_sq_integral_per_cm", "motion_time_s"),
    ]
    assert names == [*own, *TORQUE]
    record_fields = list(RunRecord.__dataclass_fields__)
    assert record_fields[record_fields.index("length_cm") :] == [*own, "metrics"]
    assert [m.name for m in extra_metrics()] == list(TORQUE)
    # planner_runs.csv keeps the columns it had before the registry (written out in
    # test_a_registered_metric_is_a_column_of_the_planner_tables_runs).
    assert run_columns() == (
        *("case", "planner", "kind", "seed", "success", "reason"),
        *("plan_time_ms", "plan_time_p25_ms", "plan_time_p75_ms", "tip_length_cm"),
        *("joint_length_rad", "min_clearance_cm", "max_curvature_per_cm"),
        *("curvature_sq_integral_per_cm", "motion_time_s", "iterations", "states"),
        "collision_checks",
        *TORQUE,
    )


def test_a_metric_needs_a_lower_case_name_and_a_numeric_type() -> None:
    with pytest.raises(ValueError, match="lower-case identifier"):
        Metric("Length cm", "", lambda run: 0.0)
    with pytest.raises(ValueError, match="dtype is float or int"):
        Metric("flag", "", lambda run: 0.0, bool)


@pytest.mark.usefixtures("registered")
def test_a_registered_metric_is_in_the_record_of_a_run_and_empty_for_a_failed_one(case2) -> None:
    outcome = run_once(case2, "bezier")
    run = outcome.unwrap()
    want = _expected(run.plan.path.xy, run.trajectory.q_rad)
    assert {k: outcome.record.metrics[k] for k in ADDED} == pytest.approx(want, rel=1e-12)
    assert isinstance(outcome.record.metrics["trajectory_samples"], int)
    # The record's own metrics are what they were without the extra ones.
    assert outcome.record.length_cm == run.polyline_length_cm
    assert extra_metrics()[-2:] == (TIP_DENSITY, TRAJECTORY_SAMPLES)

    planner = build_planner(case2, "bezier")

    def no_path(scenario, *, budget_s, seed):  # type: ignore[no-untyped-def]
        raise NoPath("bezier", "budget")

    planner.solve = no_path  # type: ignore[method-assign]
    failed = run_once(case2, "bezier", planner=planner).record
    assert not failed.success and failed.metrics["trajectory_samples"] == 0
    assert math.isnan(failed.metrics["tip_samples_per_cm"])


@pytest.mark.usefixtures("registered")
def test_a_registered_metric_is_a_column_of_the_sweep(case2, tmp_path) -> None:
    names = [name for name, _, _ in columns()]
    assert names[-5:] == ["finished_utc", *TORQUE, *ADDED]
    types = {name: typ for name, typ, _ in columns()}
    assert types["tip_samples_per_cm"] == pa.float64() and types["trajectory_samples"] == pa.int64()

    # A sweep's row as a worker makes it, without Dask: the run's base row and its outcome.
    spec = RunSpec("case2", "bezier", 0)
    row = {**base_row(spec, case2, "s", ""), **run_outcome(run_planner, case2, spec)}
    assert row["success"] and set(row) <= set(names)
    failed = {"run_id": "case2/bezier/1", "scenario": "case2"}
    out = tmp_path / "sweep"
    write_manifest(out, Suite("s", "", 1, (("open", 1),), {}, tmp_path / "s.toml", "ab" * 32))
    write_part(out / "runs", "part-a.parquet", [row, failed])
    table = read_runs(out)
    assert table.schema.names == names
    stored, empty = table.to_pylist()
    run = run_once(case2, "bezier").unwrap()
    want = _expected(run.plan.path.xy, run.trajectory.q_rad)
    assert {k: stored[k] for k in ADDED} == pytest.approx(want, rel=1e-12)
    assert math.isnan(empty["tip_samples_per_cm"]) and empty["trajectory_samples"] == 0


@pytest.mark.usefixtures("registered")
def test_a_registered_metric_is_a_column_of_the_planner_tables_runs(case2, tmp_path) -> None:
    def planners_for(sc):  # type: ignore[no-untyped-def]
        return {"bezier": build_planner(sc, "bezier"), "astar": build_planner(sc, "astar")}

    table = run_planner_table([case2], planners_for=planners_for, repeats=1)
    write_planner_table(table, tmp_path, trajectories_of=lambda case, name: False)
    runs = pd.read_csv(tmp_path / "planner_runs.csv")
    assert list(runs.columns) == [*RUN_COLUMNS, *TORQUE, *ADDED]
    for name, run in table.examples["case2"].items():
        want = _expected(run.plan.path.xy, run.trajectory.q_rad)
        got = runs.loc[runs["planner"] == name, list(ADDED)].iloc[0].to_dict()
        assert got == pytest.approx(want, rel=1e-5)  # the CSV keeps 6 significant digits
