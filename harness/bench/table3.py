"""``make benchmark``: every scenario with every planner, Table 3 beside the paper, figures."""

from __future__ import annotations

import math
import os
import platform
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from harness.bench.run import RunOutcome, RunResult, StageTime, run_once, time_stage
from harness.core.atomic import output_path, write_text_atomic
from harness.core.kinematics import inverse_kinematics
from harness.core.polyline import polyline_length
from harness.core.scenario import Scenario
from harness.core.workspace import WorkspaceMap, analyse_workspace
from harness.sim.model import ArmModel, build_model
from harness.sim.replay import DynamicReport, KinematicReport, dynamic_replay, kinematic_replay
from planners import build_planners
from planners.curves import StraightLinePlanner

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["BenchmarkResult", "run_benchmark", "table3_planners", "write_results"]

REPRODUCE_TOLERANCE_CM = 0.01
FINE_RESOLUTION_CM = 0.1


@dataclass
class BenchmarkResult:
    """All that one benchmark run computed, before anything is written.

    Attributes:
        runs: one per scenario and planner.
        maps: the workspace map of each scenario, by name.
        fine_analysis: the 1 mm analysis time of each scenario, by name.
        kinematic: MuJoCo's cross-check of each run, in the order of ``runs``.
        dynamic: the physics replay of each run, in the order of ``runs``.
        colliding: the cross-check of a straight start-goal line per scenario, by name: a
            path that collides on purpose.
        table: Table 3, one row per run.
    """

    runs: list[RunResult] = field(default_factory=list)
    maps: dict[str, WorkspaceMap] = field(default_factory=dict)
    fine_analysis: dict[str, StageTime] = field(default_factory=dict)
    kinematic: list[KinematicReport] = field(default_factory=list)
    dynamic: list[DynamicReport] = field(default_factory=list)
    colliding: dict[str, KinematicReport] = field(default_factory=dict)
    table: pd.DataFrame = field(default_factory=pd.DataFrame)


def _row(
    run: RunResult, ws_time: StageTime, kin: KinematicReport, dyn: DynamicReport
) -> dict[str, object]:
    sc, plan = run.scenario, run.plan
    planner = run.planner
    assert planner is not None
    paper = sc.paper_results.get(plan.planner)
    inputs = planner.inputs()
    stages = {"workspace": ws_time, **run.times}
    row: dict[str, object] = {
        "case": sc.name,
        "paper_case": sc.paper_case,
        "planner": plan.planner,
        "kind": plan.kind,
        "knot_vector": " ".join(f"{k:g}" for k in inputs.get("knot_vector", [])),
        "samples": len(plan.path.xy),
        "arc_length_cm": run.arc_length_cm,
        "polyline_length_cm": run.polyline_length_cm,
        "paper_length_cm": paper.length_cm if paper else math.nan,
        "arc_minus_paper_cm": run.arc_length_cm - paper.length_cm if paper else math.nan,
        "min_clearance_cm": run.min_clearance_cm,
        "collision_free": bool(run.motion.ok),
        "motion_time_s": run.trajectory.duration_s,
        "trajectory_samples": len(run.trajectory.time_s),
    }
    for name, st in stages.items():
        row[f"{name}_ms_median"] = st.median_ms
        row[f"{name}_ms_p25"] = st.p25_ms
        row[f"{name}_ms_p75"] = st.p75_ms
    row["compute_ms_median"] = sum(st.median_ms for st in stages.values())
    row["paper_time_s"] = paper.time_s if paper else math.nan
    row["repeats"] = ws_time.repeats
    row["mujoco_contact_samples"] = int(kin.mujoco_contact_samples.size)
    row["geometric_contact_samples"] = int(kin.geometric_contact_samples.size)
    row["contact_disagreements"] = int(kin.disagreements.size)
    row["max_clearance_difference_cm"] = kin.max_clearance_difference_cm
    err, peak = dyn.max_tracking_error_mrad, dyn.peak_torque_nm
    row["tracking_error_shoulder_mrad"], row["tracking_error_elbow_mrad"] = err
    row["peak_torque_shoulder_nm"], row["peak_torque_elbow_nm"] = peak
    row["followable"] = dyn.followable
    return row


def _replay(
    arm_model: ArmModel, scenario: Scenario, result: BenchmarkResult, outcome: RunOutcome
) -> None:
    """Table 3's post-run hook: replay a run's trajectory in MuJoCo, kinematically (contacts
    and clearances against the geometric analysis) and under physics."""
    if outcome.result is None:
        return
    trajectory = outcome.result.trajectory
    result.kinematic.append(kinematic_replay(arm_model, scenario, trajectory.q_rad))
    result.dynamic.append(dynamic_replay(arm_model, trajectory))


def run_benchmark(
    scenarios: Sequence[Scenario],
    *,
    repeats: int = 30,
    progress: Callable[[str], None] | None = None,
) -> BenchmarkResult:
    """Run every planner of every scenario, timing each stage ``repeats`` times.

    Nothing is written here; see :func:`write_results`.

    Raises:
        PlanningError: a planner of a scenario cannot produce an acceptable path.
    """
    result = BenchmarkResult()
    rows = []
    for sc in scenarios:
        if progress:
            progress(f"{sc.name}: workspace analysis")
        wsmap, ws_time = time_stage(partial(analyse_workspace, sc), repeats)
        result.maps[sc.name] = wsmap
        _, result.fine_analysis[sc.name] = time_stage(
            partial(analyse_workspace, sc, resolution=FINE_RESOLUTION_CM), max(repeats // 6, 3)
        )
        arm_model = build_model(sc)
        line = StraightLinePlanner("line").generate(sc)
        result.colliding[sc.name] = kinematic_replay(
            arm_model, sc, inverse_kinematics(sc.arm, line.xy, check=False)
        )
        for name, planner in build_planners(sc).items():
            if name not in table3_planners(sc):
                continue
            if progress:
                progress(f"{sc.name}: {name}")
            replay = partial(_replay, arm_model, sc, result)
            outcome = run_once(sc, name, planner=planner, repeats=repeats, post_run=(replay,))
            run = outcome.unwrap()
            result.runs.append(run)
            row = _row(run, ws_time, result.kinematic[-1], result.dynamic[-1])
            rows.append({**row, **outcome.record.metrics})
    result.table = _label_inputs(pd.DataFrame(rows))
    return result


def table3_planners(scenario: Scenario) -> list[str]:
    """The planners Table 3 runs: those with a ``[paper.results]`` row, else every one."""
    named = [n for n in scenario.planners if n in scenario.paper_results]
    return named or list(scenario.planners)


def _label_inputs(table: pd.DataFrame) -> pd.DataFrame:
    """Say per row whether the paper's published inputs (Table 2) are this case's own: they
    are when they reproduce the case's published Bezier length."""
    bez = table[(table["kind"] == "bezier") & table["paper_length_cm"].notna()]
    own = {
        r["case"]: abs(r["arc_minus_paper_cm"]) <= REPRODUCE_TOLERANCE_CM for _, r in bez.iterrows()
    }

    def label(case: str) -> str:
        if case not in own:
            return "-"
        return "published (Table 2)" if own[case] else "not published; Table 2 used"

    return table.assign(paper_inputs=table["case"].map(label))


def _fmt(value: object, digits: int = 4) -> str:
    if isinstance(value, float):
        return "n/a" if math.isnan(value) else f"{value:.{digits}f}"
    return str(value)


def _limits(result: BenchmarkResult) -> str:
    if not result.dynamic:
        return "n/a"
    lim = result.dynamic[0].torque_limit_nm
    return f"{lim[0]:g} / {lim[1]:g}"


def _reproduction_notes(table: pd.DataFrame, runs: Sequence[RunResult]) -> list[str]:
    lines = []
    bez = table[(table["kind"] == "bezier") & table["paper_length_cm"].notna()]
    hits = bez[bez["arc_minus_paper_cm"].abs() <= REPRODUCE_TOLERANCE_CM]
    misses = bez[bez["arc_minus_paper_cm"].abs() > REPRODUCE_TOLERANCE_CM]
    for _, r in hits.iterrows():
        lines.append(
            f"- **Table 2 reproduces {r['paper_case']}.** Its rational Bezier has a true arc "
            f"length of {r['arc_length_cm']:.4f} cm against the paper's "
            f"{r['paper_length_cm']:.4f} cm (difference {r['arc_minus_paper_cm']:+.4f} cm, "
            f"within {REPRODUCE_TOLERANCE_CM} cm)."
        )
        run = next(
            x for x in runs if x.scenario.name == r["case"] and x.plan.planner == r["planner"]
        )
        curve = run.planner.curve  # type: ignore[union-attr]
        xy = curve.evaluate(np.linspace(0.0, 1.0, 101))
        coarse = polyline_length(xy)
        lines.append(
            f"  A polyline through 101 samples (t step 0.01) measures {coarse:.4f} cm, which "
            "suggests the paper reported the length of such a sampled polyline."
        )
    for _, r in misses.iterrows():
        lines.append(
            f"- **{r['paper_case']} is not reproduced by Table 2**: our "
            f"{r['arc_length_cm']:.4f} cm against the paper's {r['paper_length_cm']:.4f} cm "
            f"({r['arc_minus_paper_cm']:+.4f} cm). "
            "The paper does not publish that case's own control points or weights, and none "
            "are fitted here; the row uses Table 2 as the paper states."
        )
    nurbs = table[(table["kind"] == "nurbs") & table["paper_length_cm"].notna()]
    for case, grp in nurbs.groupby("paper_case", sort=True):
        parts = ", ".join(
            f"T = [{r['knot_vector']}] gives {r['arc_length_cm']:.4f} cm "
            f"({r['arc_minus_paper_cm']:+.4f})"
            for _, r in grp.iterrows()
        )
        paper = grp["paper_length_cm"].iloc[0]
        lines.append(f"- NURBS, {case} (paper {paper:.4f} cm): {parts}.")
    return lines


def render_markdown(result: BenchmarkResult) -> str:
    """Table 3 and its notes as Markdown."""
    t = result.table
    out = [
        "# Table 3, reproduced",
        "",
        "Written by `make benchmark` (`python -m harness benchmark`). Lengths in cm, compute "
        "times in ms on this machine (median of repeated runs, 25th-75th percentile in "
        "brackets), the paper's times in s of MATLAB on unknown hardware: **the two times were "
        "not measured on the same machine, nor of the same work**, so only their order is "
        "comparable.",
        "",
        "| case | planner | knot vector | inputs | arc length | polyline length (samples) | "
        "paper length | arc - paper | compute [ms] | paper time [s] | min clearance | "
        "collision-free | motion time [s] | torque margin | motion time, torque law [s] |",
        "| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | "
        "---: | ---: |",
    ]
    for _, r in t.iterrows():
        out.append(
            f"| {r['case']} | {r['planner']} | {r['knot_vector'] or '-'} | {r['paper_inputs']} | "
            f"{_fmt(r['arc_length_cm'])} | {_fmt(r['polyline_length_cm'])} ({r['samples']}) | "
            f"{_fmt(r['paper_length_cm'])} | {_fmt(r['arc_minus_paper_cm'])} | "
            f"{_fmt(r['compute_ms_median'], 3)} | {_fmt(r['paper_time_s'])} | "
            f"{_fmt(r['min_clearance_cm'], 3)} | {'yes' if r['collision_free'] else 'NO'} | "
            f"{_fmt(r['motion_time_s'], 3)} | {_fmt(r['torque_margin'], 2)} | "
            f"{_fmt(r['torque_motion_time_s'], 3)} |"
        )
    out += [
        "",
        "## Compute time per stage [ms]",
        "",
        "| case | planner | workspace analysis (0.5 cm grid) | planning | validation | time law |",
        "| --- | --- | ---: | ---: | ---: | ---: |",
    ]
    for _, r in t.iterrows():
        cells = [
            f"{r[f'{s}_ms_median']:.3f} [{r[f'{s}_ms_p25']:.3f}-{r[f'{s}_ms_p75']:.3f}]"
            for s in ("workspace", "planning", "validation", "trajectory")
        ]
        out.append(f"| {r['case']} | {r['planner']} | " + " | ".join(cells) + " |")
    out += ["", f"Repeats per stage: {int(t['repeats'].iloc[0])}. Workspace analysis at 1 mm:"]
    for name, st in result.fine_analysis.items():
        wsmap = result.maps[name]
        points = round((wsmap.x[-1] - wsmap.x[0]) / FINE_RESOLUTION_CM + 1) * round(
            (wsmap.y[-1] - wsmap.y[0]) / FINE_RESOLUTION_CM + 1
        )
        out.append(
            f"{name} {st.median_ms:.1f} ms median [{st.p25_ms:.1f}-{st.p75_ms:.1f}] for "
            f"{points:,} points ({st.repeats} runs)."
        )
    out += [
        "",
        "## MuJoCo replay",
        "",
        "Kinematic replay: the model posed at every trajectory sample; MuJoCo's own contacts "
        "and signed distances (`mj_collision`, distance sensors) against the geometric "
        "analysis. Dynamic replay: the trajectory tracked under physics by the joint "
        "actuators (position servos whose gains, force limits, rotor inertias and friction come "
        "from the hardware record; which numbers are assumed: `models/README.md`).",
        "",
        "| case | planner | samples | contacts MuJoCo / geometric | disagreements | largest "
        "clearance difference [cm] | tracking error [mrad] | peak torque [N m] | followable |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for _, r in t.iterrows():
        out.append(
            f"| {r['case']} | {r['planner']} | {r['trajectory_samples']} | "
            f"{r['mujoco_contact_samples']} / {r['geometric_contact_samples']} | "
            f"{r['contact_disagreements']} | {r['max_clearance_difference_cm']:.1e} | "
            f"{r['tracking_error_shoulder_mrad']:.2f} / {r['tracking_error_elbow_mrad']:.2f} | "
            f"{r['peak_torque_shoulder_nm']:.3f} / {r['peak_torque_elbow_nm']:.3f} | "
            f"{'yes' if r['followable'] else 'NO'} |"
        )
    out += [
        "",
        "Tracking error and peak torque are shoulder / elbow; the motors' limits are "
        f"{_limits(result)} N m, and a trajectory is followable when neither motor reaches its "
        "limit nor lags by a full step (31.4 mrad).",
        "",
        "A path that collides on purpose, the straight line from start to goal, replayed "
        "unchecked:",
        "",
    ]
    for name, rep in result.colliding.items():
        same = np.array_equal(rep.mujoco_contact_samples, rep.geometric_contact_samples)
        out.append(
            f"- {name}: contacts at {rep.mujoco_contact_samples.size} of "
            f"{rep.mujoco_distance_cm.shape[0]} samples by MuJoCo and "
            f"{rep.geometric_contact_samples.size} by the geometric analysis, "
            f"{'at the same samples' if same else 'AT DIFFERENT SAMPLES'}; "
            f"{rep.disagreements.size} disagreements, largest clearance difference "
            f"{rep.max_clearance_difference_cm:.1e} cm."
        )
    out += ["", "## What reproduces and what does not", ""]
    out += _reproduction_notes(t, result.runs)
    notes = {
        r.scenario.paper_case: r.scenario.paper_note for r in result.runs if r.scenario.paper_note
    }
    out += ["", "## The cases as the scenario files state them", ""]
    out += [f"- {case}: {note}" for case, note in sorted(notes.items())]
    out += [
        "",
        "## Definitions",
        "",
        "- *arc length*: the integral of |C'(u)| over the curve's domain (adaptive quadrature "
        "per knot span); *polyline length*: the sum of distances between the path's samples.",
        "- *min clearance*: the smallest signed distance of either link (a capsule of the "
        "scenario's link radius; 0 = the paper's line links) to any obstacle, over the samples.",
        "- *motion time*: the time-optimal, rest-to-rest time law under the scenario's "
        "per-joint speed and acceleration limits (assumed values, not the paper's).",
        "- *torque margin*: over the written trajectory and both joints, the smallest ratio of "
        "the pull-out torque at that moment's step rate to the torque the motion needs "
        "(rigid-body dynamics, rotor inertia, friction; `hw/steppers.toml`); `hw.replay` "
        "refuses a trajectory below the record's safety factor.",
        "- *motion time, torque law*: the same path timed by the torque-limited time law "
        '(`time_law = "torque"`): time-optimal under each motor\'s pull-out curve over the '
        "safety factor, fitted from below by a line in speed squared, and the speed limits.",
        "- *compute*: workspace analysis + planning + validation + time law, medians added.",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, numpy {np.__version__}, on {platform.system()}.",
        "",
    ]
    return "\n".join(out)


def write_results(
    result: BenchmarkResult,
    out_dir: Path,
    *,
    videos: bool = True,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Write Table 3, the trajectories, the workspace maps, the figures and the videos.

    A video that cannot be rendered (no GL backend starts) is skipped with a message on
    stderr; everything else is still written.

    Every file goes through a temporary name and a rename.

    Returns:
        The paths written.
    """
    from harness.bench import figures
    from harness.sim.draw import save_figure
    from harness.sim.video import render_videos

    out_dir.mkdir(parents=True, exist_ok=True)
    written = [
        write_text_atomic(
            output_path(out_dir, "table3.csv"),
            result.table.to_csv(index=False, float_format="%.6g"),
        ),
        write_text_atomic(output_path(out_dir, "table3.md"), render_markdown(result)),
    ]
    for name, wsmap in result.maps.items():
        written.append(wsmap.save(output_path(out_dir, f"{name}_workspace.npz")))
    trajectories = []
    for run in result.runs:
        stem = f"{run.scenario.name}_{run.plan.planner}"
        trajectories.append(run.trajectory.save(output_path(out_dir, f"{stem}.npz")))
    written += trajectories
    jobs: list[tuple[str, Callable[[], Figure]]] = [
        ("fig3_bezier_weights.png", figures.bezier_weight_figure),
        ("fig4_basis_functions.png", figures.basis_functions_figure),
        ("fig5_nurbs_weights.png", figures.nurbs_weight_figure),
    ]
    scen = {r.scenario.name: r.scenario for r in result.runs}
    for name, wsmap in result.maps.items():
        jobs.append((f"{name}_workspace.png", partial(figures.workspace_figure, scen[name], wsmap)))
    for run in result.runs:
        stem = f"{run.scenario.name}_{run.plan.planner}"
        wsmap = result.maps[run.scenario.name]
        jobs.append((f"{stem}_path.png", partial(figures.path_figure, run, wsmap)))
        jobs.append((f"{stem}_joints.png", partial(figures.joints_figure, run)))
    for filename, make in jobs:
        if progress:
            progress(f"figure {filename}")
        written.append(save_figure(make(), output_path(out_dir, filename)))
    if videos:
        if progress:
            progress("videos")
        outcome = render_videos(trajectories, out_dir)
        for line in outcome.messages:
            print(line, file=sys.stderr)
        written += outcome.written
    return written


def default_scenarios(root: Path) -> list[Path]:
    """The paper's cases shipped in ``scenarios/``."""
    return sorted((root / "scenarios").glob("case*.toml"))
