"""The planner table: every planner generically, randomised ones over seeds, files in tmp_path."""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd
import pytest

from harness.bench.planner_table import run_planner_table, write_planner_table
from planners import NoPath, Planner, PlanStats, SampledPath, Solution, build_planner


class _Zigzag(Planner):
    """A made-up randomised anytime planner: a detour whose height depends on the seed."""

    kind = "zigzag-test"
    deterministic = False

    @classmethod
    def from_fields(cls, name, fields):  # type: ignore[no-untyped-def]
        return cls(name)

    def inputs(self):  # type: ignore[no-untyped-def]
        return {}

    def solve(self, scenario, *, budget_s, seed):  # type: ignore[no-untyped-def]
        if seed == 3:
            raise NoPath(self.name, "budget", "seed 3 never finds one")
        t0 = time.perf_counter()
        xy = build_planner(scenario, "bezier").generate(scenario).xy
        lift = 0.05 * seed * np.sin(np.linspace(0.0, np.pi, len(xy)))[:, None]
        xy = xy + lift * np.array([[-0.7, 0.7]])
        length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
        history = ((0.001, length + 1.0), (0.002, length))
        stats = PlanStats(time.perf_counter() - t0, deterministic=False, history=history)
        return Solution(SampledPath(np.linspace(0, 1, len(xy)), xy), stats)


def test_the_table_runs_any_planner_and_writes_its_files(case2, tmp_path) -> None:
    def planners_for(sc):  # type: ignore[no-untyped-def]
        return {
            "bezier": build_planner(sc, "bezier"),
            "shortest": build_planner(sc, "shortest"),
            "zigzag": _Zigzag("zigzag"),
        }

    table = run_planner_table([case2], planners_for=planners_for, repeats=2, seeds=5)
    rows = {r.planner: r for r in table.rows}
    ref = table.reference_cm["case2"]
    assert rows["shortest"].gap_pct == 0.0 and rows["shortest"].runs == 1
    assert rows["bezier"].gap_pct == pytest.approx(100 * (rows["bezier"].tip_length_cm - ref) / ref)
    assert rows["bezier"].paper_length_cm == case2.paper_results["bezier"].length_cm
    zig = rows["zigzag"]
    assert (zig.runs, zig.successes) == (5, 4) and zig.failures == "budget x1"
    zigzags = [r.record for r in table.runs if r.record.planner == "zigzag"]
    lengths = sorted(r.length_cm for r in zigzags if r.success)
    assert zig.tip_length_cm == pytest.approx(float(np.median(lengths)))
    assert all(r.min_clearance_cm > 0 for r in table.rows)
    conv = table.convergence["case2"]
    assert conv.difference_cm <= 0.01

    written = write_planner_table(table, tmp_path, trajectories_of=lambda c, n: n != "bezier")
    names = {p.name for p in written}
    assert {"planners.md", "planners.csv", "planner_runs.csv", "case2_planners.png"} <= names
    assert "case2_convergence.png" in names  # the zigzag planner reports a history
    assert "case2_shortest.npz" in names and "case2_bezier.npz" not in names
    csv = pd.read_csv(tmp_path / "planners.csv")
    assert list(csv["planner"]) == ["bezier", "shortest", "zigzag"]
    assert len(pd.read_csv(tmp_path / "planner_runs.csv")) == 1 + 1 + 5
    md = (tmp_path / "planners.md").read_text(encoding="utf-8")
    assert "| case2 | zigzag | zigzag-test | 4/5 |" in md
    assert not math.isnan(csv.loc[csv["planner"] == "zigzag", "plan_time_p75_ms"].iloc[0])


def test_seeds_run_in_worker_processes_give_the_same_records(case2) -> None:
    from harness.bench.planner_table import _one_run, _seeds_in_workers, worker_pool

    with worker_pool(2) as pool:
        records = _seeds_in_workers(pool, case2, "astar", 3)
    assert [r.record.seed for r in records] == [0, 1, 2]
    here, _ = _one_run(case2, "astar", build_planner(case2, "astar"), 0, 0)
    for r in records:
        assert r.record.success
        assert r.record.length_cm == here.record.length_cm
        assert r.record.collision_checks == here.record.collision_checks


def test_planners_that_find_no_path_are_rows_with_their_reasons(edited_case, tmp_path) -> None:
    from harness.core.scenario_file import load_scenario

    wall = (
        '[[obstacles]]\nshape = "rectangle"\ncenter = [17.5, 30.31]\nsize = [40.0, 1.0]\n'
        "angle = 1.0471975511965976\n\n[planners.bezier]"
    )
    # Wall-clock budgets far beyond these searches: the reasons must not depend on the load.
    sc = load_scenario(
        edited_case(
            ("[planners.bezier]", wall),
            ("[planners.shortest]\n", "[planners.shortest]\nbudget_s = 30\n"),
            ("[planners.theta_star]\n", "[planners.theta_star]\nbudget_s = 30\n"),
        )
    )

    def planners_for(s):  # type: ignore[no-untyped-def]
        return {name: build_planner(s, name) for name in ("bezier", "shortest", "theta_star")}

    table = run_planner_table([sc], planners_for=planners_for, repeats=1)
    rows = {r.planner: r for r in table.rows}
    assert rows["shortest"].successes == 0 and rows["shortest"].failures == "disconnected x1"
    assert rows["theta_star"].failures == "disconnected x1"
    assert rows["bezier"].failures.startswith("path rejected at sample ")
    assert "the arm touches obstacle 5 x1" in rows["bezier"].failures
    assert math.isnan(table.reference_cm["case2"]) and math.isnan(rows["bezier"].gap_pct)
    written = write_planner_table(table, tmp_path, trajectories_of=lambda c, n: True)
    assert not [p for p in written if p.suffix == ".npz"]
    assert "| case2 | shortest | shortest | 0/1 |" in (tmp_path / "planners.md").read_text()


def test_the_command_writes_the_table_and_refuses_bad_counts(tmp_path, capsys) -> None:
    from harness.cli import main
    from tests.conftest import SCENARIOS

    # Case 2 with its curve and grid planners only: the sampling and optimised ones run
    # seeds and budgets that belong in make benchmark, not in a test.
    text = (SCENARIOS / "case2.toml").read_text(encoding="utf-8")
    cut = text[: text.index("[planners.ompl_")] + text[text.index("\n[paper]\n") :]
    # Wall-clock budgets far beyond these searches: a loaded machine must not exhaust them.
    for grid in ("shortest", "astar", "astar_joint", "theta_star"):
        cut = cut.replace(f"[planners.{grid}]\n", f"[planners.{grid}]\nbudget_s = 30\n")
    small = tmp_path / "case2.toml"
    small.write_text(cut, encoding="utf-8")
    assert main(["planners", str(small), "--jobs", "0"]) == 2
    assert "--jobs must be at least 1" in capsys.readouterr().err
    out = tmp_path / "out"
    assert main(["planners", str(small), "--quiet", "--out", str(out)]) == 0
    csv = pd.read_csv(out / "planners.csv")
    assert list(csv["planner"]) == list(load_planner_names(small))
    assert {"shortest", "astar", "astar_joint", "theta_star"} <= set(csv["planner"])
    assert (csv["successes"] == csv["runs"]).all()
    # Table 3 writes the paper planners' trajectories; this command the others'.
    assert (out / "case2_shortest.npz").exists() and not (out / "case2_bezier.npz").exists()


def load_planner_names(path):  # type: ignore[no-untyped-def]
    from harness.core.scenario_file import load_scenario

    return list(load_scenario(path).planners)
