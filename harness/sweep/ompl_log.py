"""A sweep as OMPL benchmark log files, the text that ``ompl_benchmark_statistics.py`` reads.

OMPL's benchmark log holds one experiment (one problem) with every planner's runs, and its
converter (``ompl.tools.readBenchmarkLog``) turns logs into the SQLite database that Planner
Arena plots. A sweep becomes one log per scenario: the scenario's family parameters are
experiment properties, each planner of the sweep is a planner with its options as common
properties, and each seed is a run with OMPL's standard run properties (``time``,
``solved``, ``correct solution``, ``solution length``, ``solution clearance``, ``solution
smoothness``, ``simplification time``, ``graph states``, ...) plus planar2r's own (gap to the
reference, motion time, failure reason as an enum). A planner whose runs stored an anytime
history has OMPL's progress properties too (``time``, ``best cost``: the tip length of its
best path [cm]), which Planner Arena plots against time.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from harness.bench.run import FAILURES
from harness.core.atomic import output_path, write_atomic
from harness.sweep.runs import SWEEP_FAILURES
from harness.sweep.storage import history_of, read_runs, write_text

__all__ = [
    "EXPERIMENT_PROPERTIES",
    "FAILURE_REASONS",
    "PROGRESS_PROPERTIES",
    "RUN_PROPERTIES",
    "export_ompl_logs",
    "planner_arena_database",
]

#: Experiment properties: (OMPL name, SQLite type, sweep column).
EXPERIMENT_PROPERTIES: tuple[tuple[str, str, str], ...] = (
    ("family", "VARCHAR(64)", "family"),
    ("family_index", "INTEGER", "family_index"),
    ("obstacle_count", "INTEGER", "obstacle_count"),
    ("clutter", "REAL", "clutter"),
    ("shapes", "VARCHAR(64)", "shapes"),
    ("link_radius_cm", "REAL", "link_radius_cm"),
    ("elbow", "VARCHAR(16)", "elbow"),
    ("path_exists", "BOOLEAN", "path_exists"),
    ("reference_length_cm", "REAL", "reference_length_cm"),
)
#: Run properties: (OMPL name, SQLite type, sweep column); "solved" and "failure reason"
#: are derived (see :func:`_run_values`).
RUN_PROPERTIES: tuple[tuple[str, str, str], ...] = (
    ("time", "REAL", "planning_time_s"),
    ("solved", "BOOLEAN", ""),
    ("approximate solution", "BOOLEAN", ""),
    ("correct solution", "BOOLEAN", "success"),
    ("solution length", "REAL", "length_cm"),
    ("solution clearance", "REAL", "min_clearance_cm"),
    ("solution smoothness", "REAL", "smoothness_per_cm"),
    ("simplification time", "REAL", "simplification_time_s"),
    ("graph states", "INTEGER", "states"),
    ("collision checks", "INTEGER", "collision_checks"),
    ("iterations", "INTEGER", "iterations"),
    ("seed", "INTEGER", "seed"),
    ("gap to reference", "REAL", "gap_pct"),
    ("motion time", "REAL", "motion_time_s"),
    ("max curvature", "REAL", "max_curvature_per_cm"),
    ("run time", "REAL", "run_time_s"),
    ("failure reason", "ENUM", ""),
)
#: Progress properties, sampled where a run's best path changed (its stored history):
#: (OMPL name, SQLite type). ``time`` is the planner's own, since its budget started [s];
#: ``best cost`` the tip length of its best path from then on [cm].
PROGRESS_PROPERTIES: tuple[tuple[str, str], ...] = (("time", "REAL"), ("best cost", "REAL"))
#: The values of the ``failure reason`` enum, by index ("none" for a successful run): every
#: word a run can end with, the one run's (``FAILURES``) and the sweep's own, "error" last.
FAILURE_REASONS: tuple[str, ...] = (
    "none",
    *(w for w in FAILURES if w != "error"),
    *SWEEP_FAILURES,
    "error",
)
#: A path came out of the planner, whatever the checks after it said.
_SOLVED_REASONS = ("", "path_rejected", "trajectory_collides")


def _text(value: Any, kind: str) -> str:
    """One value as the log writes it; NaN and missing become "nan", which reads as NULL."""
    if value is None:
        return "nan"
    if kind == "BOOLEAN":
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else "nan"
    return str(value)


def _run_values(row: dict[str, Any]) -> list[str]:
    reason = row["failure_reason"]
    out = []
    for name, kind, column in RUN_PROPERTIES:
        if name == "solved":
            value: Any = reason in _SOLVED_REASONS
        elif name == "approximate solution":
            value = False
        elif name == "failure reason":
            word = reason or "none"
            value = FAILURE_REASONS.index(word if word in FAILURE_REASONS else "error")
        else:
            value = row[column]
        out.append(_text(value, kind))
    return out


def _progress(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The progress section of one planner's runs (in the order of their run lines): none
    when no run has a history; else one line per run, ``time,best cost,;`` per entry."""
    histories = [history_of(r) for r in rows]
    if not any(len(t) for t, _ in histories):
        return []
    lines = [f"{len(PROGRESS_PROPERTIES)} progress properties for each run"]
    lines += [f"{n} {k}" for n, k in PROGRESS_PROPERTIES]
    lines.append(f"{len(rows)} runs")
    lines += [
        "".join(
            f"{_text(float(t), 'REAL')},{_text(float(v), 'REAL')},;"
            for t, v in zip(times, lengths, strict=True)
        )
        for times, lengths in histories
    ]
    return lines


def _one_line(text: str) -> str:
    return " ".join(str(text).split()).replace("; ", ", ")


def experiment_log(scenario: str, rows: Sequence[dict[str, Any]]) -> str:
    """The OMPL benchmark log of one scenario's runs (every planner, every seed)."""
    first = rows[0]
    versions = json.loads(first["versions"] or "{}")
    planners: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        planners.setdefault(row["planner"], []).append(row)
    runs_per_planner = max(len(v) for v in planners.values())
    budget = max((r["budget_s"] for r in rows if math.isfinite(r["budget_s"])), default=0.0)
    total_s = float(sum(r["run_time_s"] for r in rows))
    version = versions.get("planar2r") or versions.get("planar2r_commit") or "0.0.0"
    lines = [
        f"planar2r version {version}",
        f"Experiment {scenario}",
        f"{len(EXPERIMENT_PROPERTIES)} experiment properties",
    ]
    lines += [f"{n} {k} = {_text(first[c], k)}" for n, k, c in EXPERIMENT_PROPERTIES]
    lines += [
        f"Running on {first['host'] or 'unknown'}",
        f"Starting at {min(r['finished_utc'] for r in rows)}",
        "<<<|",
        f"planar2r sweep of suite {first['suite']}, scenario {scenario} "
        f"(sha256 {first['scenario_sha256']})",
        f"versions {first['versions']}",
        "|>>>",
        "<<<|",
        _one_line(first["machine"]),
        "|>>>",
        "0 is the random seed",
        f"{_text(float(budget), 'REAL')} seconds per run",
        "0 MB per run",
        f"{runs_per_planner} runs per planner",
        f"{_text(total_s, 'REAL')} seconds spent to collect the data",
        "1 enum type",
        "failure_reason|" + "|".join(FAILURE_REASONS),
        f"{len(planners)} planners",
    ]
    for name, prow in planners.items():
        options = json.loads(prow[0]["planner_options"] or "{}")
        lines.append(name)
        lines.append(f"{len(options)} common properties")
        lines += [f"{k} = {_one_line(json.dumps(v))}" for k, v in sorted(options.items())]
        lines.append(f"{len(RUN_PROPERTIES)} properties for each run")
        lines += [f"{n} {k}" for n, k, _ in RUN_PROPERTIES]
        prow = sorted(prow, key=lambda r: r["seed"])
        lines.append(f"{len(prow)} runs")
        lines += ["".join(f"{v}; " for v in _run_values(r)) for r in prow]
        lines += _progress(prow)
        lines.append(".")
    return "\n".join(lines) + "\n"


def export_ompl_logs(sweep_dir: str | Path, out_dir: str | Path) -> list[Path]:
    """Write one OMPL benchmark log per scenario of a sweep, ``out_dir/SCENARIO.log``.

    Returns:
        The files written, in scenario order.

    Raises:
        SweepError: ``sweep_dir`` holds no sweep.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = read_runs(sweep_dir).to_pylist()
    by_scenario: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        by_scenario.setdefault(row["scenario"], []).append(row)
    written = []
    for scenario, srows in sorted(by_scenario.items()):
        text = experiment_log(scenario, srows)
        written.append(write_text(output_path(out, f"{scenario}.log"), text))
    return written


def planner_arena_database(logs: Sequence[Path], db: str | Path) -> Path:
    """The SQLite database Planner Arena opens, made from ``logs`` by OMPL's own converter
    (``ompl.tools.readBenchmarkLog``), whole or not at all: it appends to an existing file,
    so it writes a fresh one under a temporary name, then renames it to ``db``."""
    import contextlib
    import io

    from ompl import tools as ompl_tools  # type: ignore[import-untyped]

    def convert(tmp: str) -> None:
        with contextlib.redirect_stdout(io.StringIO()):  # it prints a line per log
            ompl_tools.readBenchmarkLog(tmp, [str(p) for p in logs], False)

    target = Path(db)
    target.parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(target, convert)
