"""``results/planners.md``: every planner of every scenario on one table, against the reference.

Each planner a scenario names runs through the same run as the paper's curves
(:func:`harness.bench.run.run_once`: check, time law, continuous certificate of the written
trajectory), over ``seeds`` seeds (one for a deterministic planner, whose planning time is
then the median of repeated runs). Each run is one flat record (:class:`PlannerRun`: the
run's :class:`~harness.bench.run.RunRecord` and the table's words for a failure); the table
row of a planner (:class:`PlannerRow`) sums its runs up: success, tip length and its gap to
the reference (the ``shortest`` planner), certified clearance, smoothness, motion time,
planning time median and quartiles.
"""

from __future__ import annotations

import math
import os
import platform
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Executor
from contextlib import ExitStack, contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from harness.bench.metrics import extra_metrics
from harness.bench.run import RunOutcome, RunRecord, RunResult, TrajectoryCollides, run_once
from harness.core.atomic import output_path, write_text_atomic
from harness.core.errors import HarnessError
from harness.core.scenario import Scenario
from harness.core.workspace import WorkspaceMap, analyse_workspace
from planners import NoPath, PathRejected, Planner, build_planners
from planners.grid import ShortestPlanner, shortest_path

__all__ = [
    "PlannerRow",
    "PlannerRun",
    "PlannerTable",
    "run_columns",
    "run_planner_table",
    "write_planner_table",
]

DETERMINISTIC_REPEATS = 5
REFERENCE_KIND = ShortestPlanner.kind


@dataclass(frozen=True)
class PlannerRun:
    """One planner run on one scenario with one seed, as the table keeps it.

    Attributes:
        record: the run's metrics (NaN, or 0 for a count, where it failed).
        reason: why it failed ("" on success): a ``NoPath`` reason, where the path was
            rejected, or the first words of the error.
    """

    record: RunRecord
    reason: str = ""


#: The columns of ``planner_runs.csv`` before the registered metrics that are not fields of
#: the record: record fields, two of them renamed.
RUN_COLUMNS = (
    *("case", "planner", "kind", "seed", "success", "reason"),
    *("plan_time_ms", "plan_time_p25_ms", "plan_time_p75_ms", "tip_length_cm"),
    *("joint_length_rad", "min_clearance_cm", "max_curvature_per_cm"),
    *("curvature_sq_integral_per_cm", "motion_time_s", "iterations", "states"),
    "collision_checks",
)
_RECORD_FIELD = {"case": "scenario", "tip_length_cm": "length_cm"}


def run_columns() -> tuple[str, ...]:
    """The columns of ``planner_runs.csv``, one a run: :data:`RUN_COLUMNS`, then each
    registered metric that is not a field of the record
    (:func:`harness.bench.metrics.extra_metrics`) under its name."""
    return (*RUN_COLUMNS, *(m.name for m in extra_metrics()))


def _run_row(run: PlannerRun, columns: Sequence[str]) -> dict[str, object]:
    """A run's row of ``planner_runs.csv``."""
    record = run.record
    cells: Mapping[str, object] = {"reason": run.reason, **record.metrics}
    return {
        c: cells[c] if c in cells else getattr(record, _RECORD_FIELD.get(c, c)) for c in columns
    }


@dataclass(frozen=True)
class PlannerRow:
    """A planner's row of the table: its runs on one scenario summed up.

    Attributes:
        case: scenario name.
        paper_case: the paper's name for it, or "".
        planner: planner name.
        kind: planner kind.
        deterministic: whether its seed is irrelevant.
        runs: runs made (seeds).
        successes: runs that succeeded.
        tip_length_cm: median tip length over the successful runs [cm].
        gap_pct: its excess over the reference length [%].
        min_clearance_cm: smallest certified trajectory clearance over the runs [cm].
        max_curvature_per_cm: median of the runs' largest curvature [1/cm].
        curvature_sq_integral_per_cm: median integral of curvature squared [1/cm].
        motion_time_s: median motion time [s].
        torque_margin: smallest torque margin over the runs (pull-out over required torque,
            both joints; ``hw.replay`` refuses below the record's safety factor).
        torque_motion_time_s: median motion time under the torque-limited time law [s].
        plan_time_ms: median planning time [ms].
        plan_time_p25_ms: 25th percentile [ms].
        plan_time_p75_ms: 75th percentile [ms].
        joint_length_rad: median joint path length [rad].
        states: median states.
        collision_checks: median validity checks.
        failures: the failure reasons with their counts, or "".
        paper_length_cm: the paper's length for this planner, if it has one [cm].
        paper_time_s: the paper's time [s] (MATLAB, unknown hardware).
    """

    case: str
    paper_case: str
    planner: str
    kind: str
    deterministic: bool
    runs: int
    successes: int
    tip_length_cm: float
    gap_pct: float
    min_clearance_cm: float
    max_curvature_per_cm: float
    curvature_sq_integral_per_cm: float
    motion_time_s: float
    torque_margin: float
    torque_motion_time_s: float
    plan_time_ms: float
    plan_time_p25_ms: float
    plan_time_p75_ms: float
    joint_length_rad: float
    states: float
    collision_checks: float
    failures: str
    paper_length_cm: float
    paper_time_s: float


@dataclass(frozen=True)
class Convergence:
    """The reference length at two grid resolutions.

    Attributes:
        case: scenario name.
        resolutions_cm: (coarse, fine) grid spacings [cm].
        lengths_cm: the reference length at each [cm].
    """

    case: str
    resolutions_cm: tuple[float, float]
    lengths_cm: tuple[float, float]

    @property
    def difference_cm(self) -> float:
        """|coarse - fine| [cm]."""
        return abs(self.lengths_cm[0] - self.lengths_cm[1])


@dataclass
class PlannerTable:
    """Everything the planner table computed, before anything is written.

    Attributes:
        rows: one per scenario and planner.
        runs: every run.
        reference_cm: the reference length per scenario [cm].
        convergence: the reference at two resolutions per scenario.
        examples: the seed-0 run of each successful planner per scenario, for figures and
            trajectory files.
        maps: the workspace map per scenario.
        scenarios: the scenarios by name.
    """

    rows: list[PlannerRow] = field(default_factory=list)
    runs: list[PlannerRun] = field(default_factory=list)
    reference_cm: dict[str, float] = field(default_factory=dict)
    convergence: dict[str, Convergence] = field(default_factory=dict)
    examples: dict[str, dict[str, RunResult]] = field(default_factory=dict)
    maps: dict[str, WorkspaceMap] = field(default_factory=dict)
    scenarios: dict[str, Scenario] = field(default_factory=dict)


def _failure_reason(outcome: RunOutcome) -> str:
    """The table's words for why a run failed: the no-path reason, where a path was
    rejected, or the first words of the error.

    Raises:
        Exception: the error of a run that a planner's bug ended (not a harness error).
    """
    e, failure = outcome.error, outcome.record.failure
    if failure.startswith("no_path_"):
        return failure.removeprefix("no_path_")
    if isinstance(e, PathRejected):
        return f"path rejected at sample {e.sample}: {e.reason.describe(e.obstacle)}"
    if isinstance(e, TrajectoryCollides):
        return "trajectory collides between samples"
    if isinstance(e, HarnessError):
        return _short(str(e))
    outcome.unwrap()
    raise AssertionError("unreachable: a failed run raises")


def _one_run(
    scenario: Scenario, name: str, planner: Planner, seed: int, repeats: int
) -> tuple[PlannerRun, RunResult | None]:
    """One run, as the table's record and, when it succeeded, its result."""
    outcome = run_once(scenario, name, planner=planner, seed=seed, repeats=repeats)
    if outcome.ok:
        return PlannerRun(outcome.record), outcome.result
    return PlannerRun(outcome.record, _failure_reason(outcome)), None


#: A worker process's scenarios and planners, by (scenario file, planner name), each built
#: and warmed up (one untimed run) on its first seed in that process.
_WORKER_PLANNERS: dict[tuple[str, str], tuple[Scenario, Planner]] = {}


def _start_worker() -> None:
    """A worker's start: every planner module imported and the planning kernels compiled (or
    loaded), once for the whole table, before any seed is timed."""
    from planners import known_kinds, planner_class
    from planners.warmup import warm_kernels

    for kind in known_kinds():
        planner_class(kind)
    warm_kernels(known_kinds())


def _seed_in_worker(source: str, name: str, seed: int) -> PlannerRun:
    """One seed's run in a worker process; the scenario is read and the planner built (and
    warmed up, untimed) on the worker's first seed of it."""
    key = (source, name)
    if key not in _WORKER_PLANNERS:
        from harness.core.scenario_file import load_scenario
        from planners import build_planner

        sc = load_scenario(source)
        planner = build_planner(sc, name)
        _one_run(sc, name, planner, 0, 0)  # no seed pays for a planner's first call
        _WORKER_PLANNERS[key] = (sc, planner)
    sc, planner = _WORKER_PLANNERS[key]
    record, _ = _one_run(sc, name, planner, seed, 0)
    return record


@contextmanager
def worker_pool(jobs: int) -> Iterator[Executor]:
    """``jobs`` worker processes for the seeds of randomised planners, started (spawned, and
    warmed up by :func:`_start_worker`) once for a whole table."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=jobs, mp_context=context, initializer=_start_worker
    ) as pool:
        yield pool


def _seeds_in_workers(pool: Executor, sc: Scenario, name: str, seeds: int) -> list[PlannerRun]:
    """Every seed of a randomised planner on the pool's workers, in seed order."""
    return list(pool.map(_seed_in_worker, [str(sc.source)] * seeds, [name] * seeds, range(seeds)))


def _short(message: str) -> str:
    """An error message without its file prefix, cut to a table cell."""
    text = message.split(": ", 1)[-1] if message.startswith("planner ") else message
    return text if len(text) <= 60 else text[:57] + "..."


def _summarise(
    scenario: Scenario, planner: Planner, runs: Sequence[PlannerRun], reference: float
) -> PlannerRow:
    ok = [r.record for r in runs if r.record.success]

    def med(attr: str) -> float:
        vals = [getattr(r, attr) for r in ok]
        return float(np.median(vals)) if vals else math.nan

    if planner.deterministic and ok:
        p25, p50, p75 = ok[0].plan_time_p25_ms, ok[0].plan_time_ms, ok[0].plan_time_p75_ms
    elif ok:
        p25, p50, p75 = (
            float(v) for v in np.percentile([r.plan_time_ms for r in ok], [25, 50, 75])
        )
    else:
        p25 = p50 = p75 = math.nan
    reasons: dict[str, int] = {}
    for r in runs:
        if not r.record.success:
            reasons[r.reason] = reasons.get(r.reason, 0) + 1
    length = med("length_cm")
    torque_times = [
        r.metrics["torque_motion_time_s"]
        for r in ok
        if math.isfinite(r.metrics["torque_motion_time_s"])
    ]
    name = runs[0].record.planner
    paper = scenario.paper_results.get(name)
    return PlannerRow(
        case=scenario.name,
        paper_case=scenario.paper_case,
        planner=name,
        kind=planner.kind,
        deterministic=planner.deterministic,
        runs=len(runs),
        successes=len(ok),
        tip_length_cm=length,
        gap_pct=100.0 * (length - reference) / reference,
        min_clearance_cm=min((r.min_clearance_cm for r in ok), default=math.nan),
        max_curvature_per_cm=med("max_curvature_per_cm"),
        curvature_sq_integral_per_cm=med("curvature_sq_integral_per_cm"),
        motion_time_s=med("motion_time_s"),
        torque_margin=min((r.metrics["torque_margin"] for r in ok), default=math.nan),
        torque_motion_time_s=float(np.median(torque_times)) if torque_times else math.nan,
        plan_time_ms=p50,
        plan_time_p25_ms=p25,
        plan_time_p75_ms=p75,
        joint_length_rad=med("joint_length_rad"),
        states=med("states"),
        collision_checks=med("collision_checks"),
        failures="; ".join(f"{k} x{v}" for k, v in sorted(reasons.items())),
        paper_length_cm=paper.length_cm if paper else math.nan,
        paper_time_s=paper.time_s if paper else math.nan,
    )


def run_planner_table(
    scenarios: Sequence[Scenario],
    *,
    planners_for: Callable[[Scenario], Mapping[str, Planner]] = build_planners,
    repeats: int = DETERMINISTIC_REPEATS,
    seeds: int | None = None,
    jobs: int = 1,
    progress: Callable[[str], None] | None = None,
) -> PlannerTable:
    """Run every planner of every scenario; nothing is written here.

    Args:
        scenarios: the scenarios.
        planners_for: builds the planners of a scenario (by default, all it names).
        repeats: timed runs of a deterministic planner (its one seed).
        seeds: seeds per randomised planner, overriding each planner's ``seeds``.
        jobs: worker processes for the seeds of a randomised planner (1: in this process).
            A worker reads the scenario from its file and builds the planner itself, so
            this needs the default ``planners_for`` and scenarios loaded from files.
        progress: called with a label before each planner.

    Returns:
        The rows, the runs, the reference and its convergence, example runs and maps.
    """
    with ExitStack() as stack:
        pool = stack.enter_context(worker_pool(jobs)) if jobs > 1 else None
        return _run_table(scenarios, planners_for, repeats, seeds, pool, progress)


def _run_table(
    scenarios: Sequence[Scenario],
    planners_for: Callable[[Scenario], Mapping[str, Planner]],
    repeats: int,
    seeds: int | None,
    pool: Executor | None,
    progress: Callable[[str], None] | None,
) -> PlannerTable:
    table = PlannerTable()
    for sc in scenarios:
        wsmap = analyse_workspace(sc)
        table.maps[sc.name] = wsmap
        table.scenarios[sc.name] = sc
        built = dict(planners_for(sc))
        ref_name = next((n for n, p in built.items() if p.kind == REFERENCE_KIND), None)
        ref = built[ref_name] if ref_name else ShortestPlanner("reference")
        res = float(getattr(ref, "resolution_cm", 1.0))
        safety = float(getattr(ref, "safety_cm", 0.01))
        try:
            lengths = tuple(
                shortest_path(sc, resolution_cm=r, safety_cm=safety).length_cm
                for r in (res, res / 2.0)
            )
        except NoPath:
            lengths = (math.nan, math.nan)
        table.convergence[sc.name] = Convergence(
            sc.name, (res, res / 2.0), (lengths[0], lengths[1])
        )
        examples: dict[str, RunResult] = {}
        found: dict[str, list[PlannerRun]] = {}
        for name, planner in built.items():
            if progress:
                progress(f"{sc.name}: {name}")
            n_seeds = 1 if planner.deterministic else (seeds or planner.seeds)
            runs = []
            if not planner.deterministic:
                # One untimed run first, so that no seed pays for imports or compilation
                # (run_once warms a deterministic planner up before its repeats); its
                # path is the one drawn and written.
                _, warm = _one_run(sc, name, planner, 0, 0)
                if warm is not None:
                    examples[name] = warm
            parallel = pool is not None and not planner.deterministic and sc.source is not None
            if parallel and pool is not None and planners_for is build_planners:
                runs = _seeds_in_workers(pool, sc, name, n_seeds)
            else:
                for seed in range(n_seeds):
                    rep = repeats if planner.deterministic else 0
                    record, run = _one_run(sc, name, planner, seed, rep)
                    runs.append(record)
                    if run is not None and name not in examples:
                        examples[name] = run
            found[name] = runs
            table.runs += runs
        if ref_name and examples.get(ref_name):
            reference = examples[ref_name].polyline_length_cm
        else:
            reference = lengths[0]
        table.reference_cm[sc.name] = reference
        table.examples[sc.name] = examples
        for name, runs in found.items():
            table.rows.append(_summarise(sc, built[name], runs, reference))
    return table


def _f(value: float, digits: int = 3) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"


def render_planner_markdown(table: PlannerTable) -> str:
    """The table and its notes as Markdown."""
    out = [
        "# Planners against the shortest path",
        "",
        "Written by `make benchmark` (`python -m harness planners`). Every planner a scenario "
        "file names, through the same check, time law and continuous certificate of the "
        "written trajectory. *gap*: tip length over the reference, the shortest "
        "collision-free tip path (`shortest`). Lengths in cm, clearance in cm (certified "
        "over the whole re-timed trajectory, between samples too), curvature in 1/cm, "
        "planning time in ms on this machine (median [25th-75th percentile] over the seeds "
        f"of a randomised planner, over {DETERMINISTIC_REPEATS} repeats of a deterministic "
        "one). *torque margin*: the smallest, over the runs, both joints and the written "
        "trajectory, of the pull-out torque at that moment's step rate over the torque the "
        "motion needs (`hw.replay` refuses below the hardware record's safety factor); "
        "*motion time, torque law*: the same path timed by the torque-limited time law "
        "instead of the constant limits (n/a: the motors cannot move the arm).",
        "",
        "| case | planner | kind | success | tip length | gap [%] | joint length [rad] | min "
        "clearance | max curvature | integral of curvature^2 | motion time [s] | torque margin | "
        "motion time, torque law [s] | planning [ms] | states | checks | paper length | "
        "paper time [s] |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | "
        "---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in table.rows:
        success = f"{r.successes}/{r.runs}"
        timing = (
            f"{_f(r.plan_time_ms, 2)} [{_f(r.plan_time_p25_ms, 2)}-{_f(r.plan_time_p75_ms, 2)}]"
        )
        out.append(
            f"| {r.case} | {r.planner} | {r.kind} | {success} | {_f(r.tip_length_cm, 4)} | "
            f"{_f(r.gap_pct, 3)} | {_f(r.joint_length_rad)} | {_f(r.min_clearance_cm)} | "
            f"{_f(r.max_curvature_per_cm)} | "
            f"{_f(r.curvature_sq_integral_per_cm)} | {_f(r.motion_time_s)} | "
            f"{_f(r.torque_margin, 2)} | {_f(r.torque_motion_time_s)} | {timing} | "
            f"{_f(r.states, 0)} | {_f(r.collision_checks, 0)} | {_f(r.paper_length_cm, 4)} | "
            f"{_f(r.paper_time_s, 4)} |"
        )
    failed = [r for r in table.rows if r.failures]
    if failed:
        out += ["", "Failures:", ""]
        out += [f"- {r.case} / {r.planner}: {r.failures}" for r in failed]
    out += ["", "## The paper's rows against the reference", ""]
    out += [
        "| case | paper's planner | paper length [cm] | reference [cm] | gap [%] |",
        "| --- | --- | ---: | ---: | ---: |",
    ]
    for name, sc in table.scenarios.items():
        ref = table.reference_cm[name]
        for pname, pr in sc.paper_results.items():
            gap = 100.0 * (pr.length_cm - ref) / ref
            out.append(f"| {name} | {pname} | {pr.length_cm:.4f} | {_f(ref, 4)} | {_f(gap)} |")
    out += [
        "",
        "## The reference does not depend on its grid",
        "",
        "`shortest` searches a grid only to choose the way round the obstacles; string "
        "pulling and an exact taut refinement (profile hulls tested with the exact "
        "clearance) then fix the path. Its length at two grid resolutions:",
        "",
        "| case | grid [cm] | length [cm] | grid [cm] | length [cm] | difference [cm] |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for c in table.convergence.values():
        out.append(
            f"| {c.case} | {c.resolutions_cm[0]:g} | {_f(c.lengths_cm[0], 5)} | "
            f"{c.resolutions_cm[1]:g} | {_f(c.lengths_cm[1], 5)} | {_f(c.difference_cm, 5)} |"
        )
    out += [
        "",
        "The reference keeps `[task] min_clearance_cm` plus its `safety_cm` (0.01 cm) from "
        "every obstacle, so that the re-timed trajectory, which leaves the planned samples "
        "by far less, stays collision-free; the length is the infimum at that clearance.",
        "",
        "## Definitions",
        "",
        "- *tip length*: the length of the polyline through the planned tip samples.",
        "- *curvature*: at each interior sample, the heading's turn over the mean of its two "
        "segments; a polyline corner counts as one large value.",
        "- *motion time*: the time-optimal, rest-to-rest time law under the scenario's joint "
        "limits; the arm stops at every corner, which is what a grid path costs.",
        "- *planning*: wall-clock time of `Planner.solve`, after one untimed warm-up run.",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, numpy {np.__version__}, on {platform.system()}.",
        "",
    ]
    return "\n".join(out)


def write_planner_table(
    table: PlannerTable, out_dir: Path, *, trajectories_of: Callable[[str, str], bool]
) -> list[Path]:
    """Write planners.md, planners.csv, planner_runs.csv, the figures and trajectories.

    Args:
        table: what :func:`run_planner_table` computed.
        out_dir: the folder.
        trajectories_of: whether to write the seed-0 trajectory of (scenario, planner)
            as ``CASE_PLANNER.npz`` (Table 3 writes its own).

    Returns:
        The paths written, each through a temporary file and a rename.
    """
    from harness.bench import figures
    from harness.sim.draw import save_figure

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = pd.DataFrame([asdict(r) for r in table.rows])
    columns = run_columns()
    runs = pd.DataFrame([_run_row(r, columns) for r in table.runs], columns=list(columns))
    written = [
        write_text_atomic(out_dir / "planners.csv", rows.to_csv(index=False, float_format="%.6g")),
        write_text_atomic(
            out_dir / "planner_runs.csv", runs.to_csv(index=False, float_format="%.6g")
        ),
        write_text_atomic(out_dir / "planners.md", render_planner_markdown(table)),
    ]
    for case, examples in table.examples.items():
        sc, wsmap = table.scenarios[case], table.maps[case]
        paths = {name: run.plan.path.xy for name, run in examples.items()}
        ref = next(
            (r.planner for r in table.rows if r.case == case and r.kind == REFERENCE_KIND), None
        )
        fig = figures.planners_figure(sc, wsmap, paths, table.reference_cm[case], ref)
        written.append(save_figure(fig, output_path(out_dir, f"{case}_planners.png")))
        grouped: dict[str, list[tuple[tuple[float, float], ...]]] = {}
        for kept in table.runs:
            r = kept.record
            if r.scenario == case and r.success and r.history:
                grouped.setdefault(r.planner, []).append(r.history)
        if grouped:
            fig = figures.convergence_figure(sc, grouped, table.reference_cm[case])
            written.append(save_figure(fig, output_path(out_dir, f"{case}_convergence.png")))
        for name, run in examples.items():
            if trajectories_of(case, name):
                written.append(run.trajectory.save(output_path(out_dir, f"{case}_{name}.npz")))
    return written
