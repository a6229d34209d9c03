"""Command line of issue 9: ``python -m harness sweep``, ``report`` and ``ompl-log``.

Kept apart from ``harness.cli`` so that parsing the command line imports neither Dask nor
pyarrow; :func:`add_parsers` registers the subcommands.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_parsers"]

#: Address space one run may add to its worker [MiB] (harness.sweep.DEFAULT_MEMORY_MB).
DEFAULT_MEMORY_MB = 2048


def _sweep(args: argparse.Namespace) -> int:
    from harness.families import load_suite
    from harness.sweep import Limits, run_sweep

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
    from harness.report import write_report

    report = write_report(Path(args.sweep_dir), Path(args.out))
    print(f"wrote {len(report.written)} files to {args.out}/")
    if report.reference_runs is not None:
        print(report.reference_runs.line())
    print(report.reference_line())
    return 0


def _ompl_log(args: argparse.Namespace) -> int:
    from harness.ompl_log import export_ompl_logs

    written = export_ompl_logs(Path(args.sweep_dir), Path(args.out))
    print(
        f"wrote {len(written)} OMPL benchmark logs to {args.out}/ "
        "(ompl_benchmark_statistics.py turns them into Planner Arena's database)"
    )
    return 0


def add_parsers(sub: Any) -> None:
    """Add ``sweep``, ``report`` and ``ompl-log`` to the subparsers of ``python -m harness``."""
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
    p.set_defaults(func=_report)

    p = sub.add_parser("ompl-log", help="export a sweep folder as OMPL benchmark log files")
    p.add_argument("sweep_dir", help="a folder written by `python -m harness sweep`")
    p.add_argument("--out", default="results/sweep/ompl", help="output folder")
    p.set_defaults(func=_ompl_log)
