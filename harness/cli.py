"""Command line: ``python -m harness``, its subcommands, and the one place each starts.

Subcommands: analyse, plan, planners, benchmark, replay, view, sweep, report, ompl-log. Each
imports what it needs when it runs, so ``--help`` loads none of the heavy libraries.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from harness.core.atomic import output_path
from harness.core.errors import HarnessError

if TYPE_CHECKING:
    from harness.bench.progress import Progress
    from harness.core.scenario import Scenario

__all__ = ["main"]

REPO_ROOT = Path(__file__).resolve().parent.parent


def load_checked(path: str | Path) -> Scenario:
    """Load a scenario and build each of its planners, so that a bad planner table is
    refused (file, field, value) before any command runs or writes."""
    from harness.core.scenario_file import load_scenario
    from planners import build_planners

    scenario = load_scenario(path)
    build_planners(scenario)
    return scenario


def _analyse(args: argparse.Namespace) -> int:
    from harness.bench import figures
    from harness.core.workspace import analyse_workspace
    from harness.sim.draw import save_figure

    scenario = load_checked(args.scenario)
    t0 = time.perf_counter()
    wsmap = analyse_workspace(scenario, resolution=args.resolution)
    elapsed = (time.perf_counter() - t0) * 1e3
    counts = wsmap.counts()
    total = wsmap.classes.size
    print(f"{scenario.name}: {total:,} points at {args.resolution:g} cm in {elapsed:.1f} ms")
    for name, n in counts.items():
        print(f"  {name:<13} {n:>9,}  {100.0 * n / total:5.1f} %")
    for i, n in enumerate(wsmap.collisions_by_obstacle(len(scenario.obstacles))):
        print(f"  obstacle {i + 1}: {n:,} points forbidden")
    out = Path(args.out)
    npz = wsmap.save(output_path(out, f"{scenario.name}_workspace.npz"))
    png = save_figure(
        figures.workspace_figure(scenario, wsmap),
        output_path(out, f"{scenario.name}_workspace.png"),
    )
    print(f"wrote {npz} and {png}")
    return 0


def _progress(total: int, quiet: bool) -> Progress:
    """The progress line of ``benchmark`` and ``planners``: on a terminal only, after 1 s."""
    from harness.bench.progress import Progress

    stream = None if quiet else sys.stderr
    return Progress(total, stream, unit="steps", delay_s=1.0, log_every_s=None, failures=False)


def _plan(args: argparse.Namespace) -> int:
    """Plan with one planner. Only its table is built (and refused when bad): a curve plan
    loads none of the libraries the scenario's other planners need."""
    from harness.bench.run import run_once
    from harness.core.scenario_file import load_scenario
    from planners import NoPath, build_planner, known_kinds

    scenario = load_scenario(args.scenario)
    if args.planner not in scenario.planners:
        print(
            f"error: {args.scenario}: no planner {args.planner!r}; this scenario has: "
            f"{', '.join(scenario.planners)} (planner kinds available: {', '.join(known_kinds())})",
            file=sys.stderr,
        )
        return 2
    out = Path(args.out)
    planner = build_planner(scenario, args.planner)
    outcome = run_once(scenario, args.planner, planner=planner, seed=args.seed)
    if isinstance(outcome.error, NoPath):
        e = outcome.error
        tail = f" ({e.detail})" if e.detail else ""
        print(f"{scenario.name}/{args.planner}: no path: {e.reason}{tail}", file=sys.stderr)
        return 3
    run = outcome.unwrap()
    # matplotlib only now: a run that fails has no figures to draw.
    from harness.bench import figures
    from harness.sim.draw import save_figure

    arc = "" if math.isnan(run.arc_length_cm) else f"arc length {run.arc_length_cm:.4f} cm, "
    print(
        f"{scenario.name}/{args.planner}: {arc}polyline "
        f"{run.polyline_length_cm:.4f} cm over {len(run.plan.path.xy)} samples, min clearance "
        f"{run.min_clearance_cm:.3f} cm (the trajectory, between samples too), motion time "
        f"{run.trajectory.duration_s:.3f} s"
    )
    stem = f"{scenario.name}_{args.planner}"
    npz = run.trajectory.save(output_path(out, f"{stem}.npz"))
    save_figure(figures.path_figure(run), output_path(out, f"{stem}_path.png"))
    save_figure(figures.joints_figure(run), output_path(out, f"{stem}_joints.png"))
    print(f"wrote {npz} and its figures")
    return 0


def _benchmark(args: argparse.Namespace) -> int:
    from harness.bench.table3 import (
        default_scenarios,
        run_benchmark,
        table3_planners,
        write_results,
    )

    paths = [Path(p) for p in args.scenarios] or default_scenarios(REPO_ROOT)
    if not paths:
        print("error: no scenario files given and none in scenarios/", file=sys.stderr)
        return 2
    out = Path(args.out)
    scenarios = [load_checked(p) for p in paths]
    n_plans = sum(len(table3_planners(sc)) for sc in scenarios)
    # Steps: one per analysis and plan, one per figure (3 + a map each + 2 per plan), videos.
    steps = len(scenarios) + n_plans + 3 + len(scenarios) + 2 * n_plans + 1
    progress = _progress(steps, args.quiet)
    try:
        result = run_benchmark(scenarios, repeats=args.repeats, progress=progress)
        written = write_results(result, out, videos=not args.no_video, progress=progress)
    finally:
        progress.close()
    print((out / "table3.md").read_text(encoding="utf-8"))
    print(f"wrote {len(written)} files to {out}/")
    return 0


def _planners(args: argparse.Namespace) -> int:
    from harness.bench.planner_table import run_planner_table, write_planner_table
    from harness.bench.table3 import default_scenarios, table3_planners

    paths = [Path(p) for p in args.scenarios] or default_scenarios(REPO_ROOT)
    if not paths:
        print("error: no scenario files given and none in scenarios/", file=sys.stderr)
        return 2
    scenarios = [load_checked(p) for p in paths]
    by_name = {sc.name: sc for sc in scenarios}
    progress = _progress(sum(len(sc.planners) for sc in scenarios), args.quiet)
    try:
        table = run_planner_table(scenarios, seeds=args.seeds, jobs=args.jobs, progress=progress)
    finally:
        progress.close()
    out = Path(args.out)
    written = write_planner_table(
        table,
        out,
        trajectories_of=lambda case, name: name not in table3_planners(by_name[case]),
    )
    print((out / "planners.md").read_text(encoding="utf-8"))
    print(f"wrote {len(written)} files to {out}/")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from harness.sim.replay import dynamic_replay, kinematic_replay, load_replay_inputs
    from harness.sim.video import render_videos

    trajectory, scenario, arm_model = load_replay_inputs(args.trajectory)
    kin = kinematic_replay(arm_model, scenario, trajectory.q_rad)
    dyn = dynamic_replay(arm_model, trajectory)
    print(f"{args.trajectory}: {scenario.name} / {trajectory.meta.get('planner', '?')}")
    print(f"  {kin.summary()}")
    print(f"  {dyn.summary()}")
    status = 0
    if kin.disagreements.size:
        print(f"  MuJoCo and the geometric analysis disagree at samples {kin.disagreements[:10]}")
        status = 1
    if not dyn.followable:
        status = 1
    if not args.no_video:
        outcome = render_videos([Path(args.trajectory)], Path(args.out))
        for line in outcome.messages:
            print(f"  {line}")
        for path in outcome.written:
            print(f"  wrote {path} ({outcome.backend})")
    return status


def _view(args: argparse.Namespace) -> int:
    import os

    from harness.sim.replay import load_replay_inputs

    trajectory, _, arm_model = load_replay_inputs(args.trajectory)
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print(
            "error: the viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
            "use `python -m harness replay` for an offscreen video",
            file=sys.stderr,
        )
        return 2
    import threading

    import mujoco
    import mujoco.viewer
    import numpy as np

    m = arm_model.model
    d = mujoco.MjData(m)
    with mujoco.viewer.launch_passive(m, d) as viewer:
        played = 0
        while viewer.is_running() and (args.loops == 0 or played < args.loops):
            played += 1
            start = time.monotonic()
            for t in trajectory.time_s:
                if not viewer.is_running():
                    break
                d.qpos[:2] = [
                    np.interp(t, trajectory.time_s, trajectory.q_rad[:, j]) for j in (0, 1)
                ]
                mujoco.mj_forward(m, d)
                viewer.sync()
                time.sleep(max(0.0, start + t - time.monotonic()))
            time.sleep(1.0)
    # The viewer renders in a thread of its own; GLFW must not be torn down at exit under
    # its feet (a segmentation fault), so let it finish first.
    for thread in threading.enumerate():
        if thread is not threading.current_thread():
            thread.join(timeout=5.0)
    return 0


#: Address space one run may add to its worker [MiB]: harness.sweep.runs.DEFAULT_MEMORY_MB, kept
#: here so that --help loads no sweep module (a test holds the two equal).
DEFAULT_MEMORY_MB = 2048


def _sweep(args: argparse.Namespace) -> int:
    from harness.sweep.engine import run_sweep
    from harness.sweep.runs import Limits
    from harness.sweep.suite import load_suite

    suite = load_suite(args.suite)
    out = Path(args.out) if args.out else Path("results") / "sweeps" / suite.name
    limits = Limits(args.timeout, args.memory_mb)
    try:
        s = run_sweep(
            args.suite,
            out,
            scheduler=args.scheduler,
            workers=args.workers,
            resume=args.resume,
            batch=args.batch,
            limits=limits,
            stream=None if args.quiet else sys.stderr,
        )
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: every finished run is stored in {out}/runs; "
            "`--resume` finishes the rest",
            file=sys.stderr,
        )
        return 130
    print(
        f"sweep {s.out}: {s.ran:,} runs this time ({s.failed:,} failed), {s.skipped:,} already "
        f"stored, {s.total:,} in all, on {s.workers} worker(s) in {s.wall_s:.1f} s"
    )
    return 0


def _report(args: argparse.Namespace) -> int:
    from harness.sweep.report import write_report

    report = write_report(
        Path(args.sweep_dir),
        Path(args.out),
        screenshots=args.screenshots,
        readme=Path(args.readme) if args.readme else None,
    )
    print(f"wrote {len(report.written)} files to {args.out}/")
    if report.reference_runs is not None:
        print(report.reference_runs.line())
    print(report.reference_line())
    return 0


def _ompl_log(args: argparse.Namespace) -> int:
    from harness.sweep.ompl_log import export_ompl_logs, planner_arena_database

    written = export_ompl_logs(Path(args.sweep_dir), Path(args.out))
    print(f"wrote {len(written)} OMPL benchmark logs to {args.out}/")
    if args.db:
        db = planner_arena_database(written, args.db)
        print(f"wrote {db}: OMPL's readBenchmarkLog database, which Planner Arena opens")
    return 0


def _add_sweep_parsers(sub: Any) -> None:
    """Add ``sweep``, ``report`` and ``ompl-log``; their modules load only when they run."""
    p = sub.add_parser("sweep", help="planners x generated scenarios x seeds on Dask, a row a run")
    p.add_argument("suite", help="suite TOML file (suites/default.toml)")
    p.add_argument("--out", help="sweep folder (results/sweeps/SUITE)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    p.add_argument("--workers", type=int, help="LocalCluster worker processes (one per core)")
    p.add_argument("--resume", action="store_true", help="run only the runs the folder lacks")
    p.add_argument("--batch", type=int, help="runs per Dask task (automatic)")
    p.add_argument("--timeout", type=float, help="hard timeout of one run [s] (3 x budget + 10)")
    p.add_argument(
        "--memory-mb", type=int, default=DEFAULT_MEMORY_MB, help="memory of one run [MiB]"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_sweep)

    p = sub.add_parser("report", help="summary table and figures of a sweep folder")
    p.add_argument("sweep_dir", help="a folder written by `python -m harness sweep`")
    p.add_argument("--out", default="results/sweep", help="output folder (results/sweep)")
    p.add_argument(
        "--screenshots",
        action="store_true",
        help="also picture the HTML report's front page and one scene in headless Chromium",
    )
    p.add_argument(
        "--readme",
        help="also write the findings between this Markdown file's sweep-findings markers",
    )
    p.set_defaults(func=_report)

    p = sub.add_parser("ompl-log", help="export a sweep folder as OMPL benchmark log files")
    p.add_argument("sweep_dir", help="a folder written by `python -m harness sweep`")
    p.add_argument("--out", default="results/sweep/ompl", help="output folder")
    p.add_argument(
        "--db", help="also write the logs' SQLite database for Planner Arena (planner_arena.db)"
    )
    p.set_defaults(func=_ompl_log)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m harness``."""
    parser = argparse.ArgumentParser(
        prog="python -m harness",
        description="planar2r: path planning benchmark for a 2R planar arm among obstacles.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("analyse", help="classify the workspace of a scenario (paper Fig. 8)")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--resolution", type=float, default=0.5, help="grid spacing [cm] (0.5)")
    p.add_argument("--out", default="results", help="output folder (results)")
    p.set_defaults(func=_analyse)

    p = sub.add_parser("plan", help="plan one scenario with one of its planners")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--planner", required=True, help="a [planners.NAME] of the scenario")
    p.add_argument("--seed", type=int, default=0, help="planning seed (0)")
    p.add_argument("--out", default="results", help="output folder (results)")
    p.set_defaults(func=_plan)

    p = sub.add_parser("planners", help="every planner of every scenario against the shortest path")
    p.add_argument("scenarios", nargs="*", help="scenario files (default: scenarios/case*.toml)")
    p.add_argument(
        "--seeds", type=int, default=None, help="seeds per randomised planner (its own seeds)"
    )
    p.add_argument(
        "--jobs", type=int, default=1, help="worker processes for randomised planners' seeds (1)"
    )
    p.add_argument("--out", default="results", help="output folder (results)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=_planners)

    p = sub.add_parser("replay", help="replay a trajectory in MuJoCo: contacts, physics, video")
    p.add_argument("trajectory", help="trajectory .npz written by plan or benchmark")
    p.add_argument("--out", default="results", help="folder for the video (results)")
    p.add_argument("--no-video", action="store_true", help="skip the offscreen video")
    p.set_defaults(func=_replay)

    p = sub.add_parser("view", help="play a trajectory in MuJoCo's viewer (needs a display)")
    p.add_argument("trajectory", help="trajectory .npz")
    p.add_argument("--loops", type=int, default=0, help="play this many times (0: until closed)")
    p.set_defaults(func=_view)

    p = sub.add_parser("benchmark", help="every scenario with every planner: Table 3 and figures")
    p.add_argument("scenarios", nargs="*", help="scenario files (default: scenarios/case*.toml)")
    p.add_argument("--repeats", type=int, default=30, help="timed runs per stage (30)")
    p.add_argument("--out", default="results", help="output folder (results)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--no-video", action="store_true", help="skip the offscreen videos")
    p.set_defaults(func=_benchmark)

    _add_sweep_parsers(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    if getattr(args, "repeats", 1) < 1:
        print("error: --repeats must be at least 1", file=sys.stderr)
        return 2
    seeds = getattr(args, "seeds", None)
    if seeds is not None and seeds < 1:
        print("error: --seeds must be at least 1", file=sys.stderr)
        return 2
    if getattr(args, "jobs", 1) < 1:
        print("error: --jobs must be at least 1", file=sys.stderr)
        return 2
    try:
        return int(args.func(args))
    except HarnessError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except (ValueError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except OSError as e:
        print(f"error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return 1
    except (MemoryError, RecursionError) as e:
        # A last guard: bounds on every input should make this unreachable.
        print(
            f"error: out of {'memory' if isinstance(e, MemoryError) else 'stack'}", file=sys.stderr
        )
        return 1
