"""OMPL benchmark logs of a real sweep, read back by OMPL's own converter: every run and
every value comes back out of the SQLite database Planner Arena reads."""

from __future__ import annotations

import math
import sqlite3
from pathlib import Path

import pytest

from harness.sweep.engine import run_sweep
from harness.sweep.ompl_log import (
    EXPERIMENT_PROPERTIES,
    FAILURE_REASONS,
    PROGRESS_PROPERTIES,
    RUN_PROPERTIES,
    export_ompl_logs,
    planner_arena_database,
)
from harness.sweep.storage import history_of, read_runs
from tests.harness.sweep.suites import LINE, write_suite

pytest.importorskip("ompl.tools")

#: The line and the reference (no history), and RRT* (an anytime history, 2 seeds).
RRT_STAR = """[planners.rrt]
kind = "ompl"
planner = "rrt_star"
budget_s = 30
budget_checks = 8_000
seeds = 2
"""
PLANNERS = LINE + 'samples = 51\nseeds = 2\n[planners.shortest]\nkind = "shortest"\n' + RRT_STAR


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("ompl")
    suite = write_suite(base / "suite.toml", "ompl", 3, {"open": 2, "cluttered": 1}, PLANNERS)
    run_sweep(suite, base / "sweep", workers=2, stream=None)
    return base / "sweep"


def _same(db_value: object, row_value: object, kind: str) -> bool:
    if isinstance(row_value, float) and not math.isfinite(row_value):
        return db_value is None
    if kind == "BOOLEAN":
        return db_value == int(bool(row_value))
    return db_value == row_value


def test_ompl_reads_back_every_run_and_value_of_a_real_sweep(sweep, tmp_path) -> None:
    logs = export_ompl_logs(sweep, tmp_path / "logs")
    rows = read_runs(sweep).to_pylist()
    assert len(logs) == len({r["scenario"] for r in rows}) == 3
    db = planner_arena_database(logs, tmp_path / "arena" / "planner_arena.db")
    assert [p.name for p in db.parent.iterdir()] == ["planner_arena.db"]  # no temporary left
    con = sqlite3.connect(db)
    try:
        assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == len(rows) == 3 * 5
        cols = [n.replace(" ", "_") for n, _, _ in RUN_PROPERTIES]
        for r in rows:
            found = con.execute(
                f"SELECT {', '.join('r.' + c for c in cols)} FROM runs r JOIN experiments e "
                "ON r.experimentid = e.id JOIN plannerConfigs p ON r.plannerid = p.id "
                "WHERE e.name = ? AND p.name = ? AND r.seed = ?",
                (r["scenario"], r["planner"], r["seed"]),
            ).fetchall()
            assert len(found) == 1, r["run_id"]
            got = dict(zip(cols, found[0], strict=True))
            for (name, kind, column), col in zip(RUN_PROPERTIES, cols, strict=True):
                if column:
                    assert _same(got[col], r[column], kind), (r["run_id"], name)
            reason = r["failure_reason"] or "none"
            assert FAILURE_REASONS[got["failure_reason"]] == reason
            assert got["solved"] == int(reason in ("none", "path_rejected", "trajectory_collides"))
            exp = con.execute(
                f"SELECT {', '.join(n for n, _, _ in EXPERIMENT_PROPERTIES)} FROM experiments "
                "WHERE name = ?",
                (r["scenario"],),
            ).fetchone()
            for (_, kind, column), value in zip(EXPERIMENT_PROPERTIES, exp, strict=True):
                if kind == "BOOLEAN":
                    assert int(value) == int(r[column])
                elif kind == "REAL":
                    assert _same(None if value is None else float(value), r[column], kind)
                elif kind == "INTEGER":
                    assert int(value) == r[column]
                else:
                    assert value == r[column]
        settings = dict(con.execute("SELECT name, settings FROM plannerConfigs").fetchall())
        assert set(settings) == {"line", "shortest", "rrt"} and "samples = 51" in settings["line"]
        enum = con.execute(
            "SELECT description FROM enums WHERE name = 'failure_reason' ORDER BY value"
        )
        assert tuple(v for (v,) in enum) == FAILURE_REASONS
    finally:
        con.close()


def test_each_runs_history_is_its_progress_in_planner_arenas_database(sweep, tmp_path) -> None:
    assert [n for n, _ in PROGRESS_PROPERTIES] == ["time", "best cost"]
    db = planner_arena_database(export_ompl_logs(sweep, tmp_path / "logs"), tmp_path / "a.db")
    rows = read_runs(sweep).to_pylist()
    con = sqlite3.connect(db)
    try:
        with_history = 0
        for r in rows:
            times, lengths = history_of(r)
            with_history += len(times) > 0
            got = con.execute(
                "SELECT g.time, g.best_cost FROM progress g JOIN runs r ON g.runid = r.id "
                "JOIN experiments e ON r.experimentid = e.id JOIN plannerConfigs p "
                "ON r.plannerid = p.id WHERE e.name = ? AND p.name = ? AND r.seed = ? "
                "ORDER BY g.time",
                (r["scenario"], r["planner"], r["seed"]),
            ).fetchall()
            assert [(float(t), float(v)) for t, v in got] == list(
                zip(times.tolist(), lengths.tolist(), strict=True)
            ), r["run_id"]
            assert r["planner"] == "rrt" or not got
        assert with_history >= 2  # RRT* found a path on the open scenes at least
    finally:
        con.close()


def test_the_command_writes_the_logs_and_planner_arenas_database(sweep, tmp_path, capsys) -> None:
    from harness.cli import main

    db = tmp_path / "arena.db"
    assert main(["ompl-log", str(sweep), "--out", str(tmp_path / "logs"), "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert f"wrote {db}" in out and "Planner Arena" in out
    con = sqlite3.connect(db)
    try:
        runs = con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    finally:
        con.close()
    assert runs == len(read_runs(sweep).to_pylist())
