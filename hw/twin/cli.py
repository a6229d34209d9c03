"""``python -m hw.twin FILE.npz ... [--out TABLE.md]``: run each trajectory file in the
simulated UNO, replay its pulses in MuJoCo and print (or write) one table row each."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from harness.core.atomic import write_atomic
from harness.sim.replay import load_replay_inputs
from hw.command import run_command
from hw.config import DEFAULT_CONFIG, load_config
from hw.twin.compare import TwinReport
from hw.twin.simulate import simulate

__all__ = ["TABLE_HEADER", "build_parser", "main", "run", "table_row"]


def table_row(report: TwinReport, name: str) -> str:
    """One Markdown row of :func:`main`'s table."""
    dq, bound = report.max_joint_difference_rad, report.joint_bound_rad
    ex, pl = report.executed, report.planned
    st = report.stepper
    physics = (
        "- | - | -"
        if st is None
        else f"{st.lost_steps[0]} / {st.lost_steps[1]}"
        + (" (lagged beyond a full step)" if any(st.left_stable_region) else "")
        + " | "
        f"{st.max_load_angle_deg[0]:.1f} / {st.max_load_angle_deg[1]:.1f} | "
        f"{st.max_tracking_error_rad[0]:.2e} / {st.max_tracking_error_rad[1]:.2e}"
    )
    return (
        f"| {name} | {report.motion.time_s[-1]:.3f} | {report.max_tip_difference_cm:.4f} | "
        f"{dq[0]:.2e} / {dq[1]:.2e} | {bound[0]:.2e} / {bound[1]:.2e} | "
        f"{report.max_lag_s * 1e6:.1f} | {ex.mujoco_contact_samples.size} / "
        f"{ex.geometric_contact_samples.size} of {report.motion.time_s.size} | "
        f"{pl.mujoco_contact_samples.size} / {pl.geometric_contact_samples.size} | "
        f"{report.min_clearance_cm:.3f} / {report.min_between_cm:.3f} | {physics} | "
        f"{'yes' if report.complete else 'no'} | {'yes' if report.consistent else 'NO'} |"
    )


TABLE_HEADER = (
    "| trajectory | executed [s] | max tip difference [cm] | max joint difference [rad] | "
    "bound [rad] | max lag [us] | contacts MuJoCo / geometric, executed | same, planned | "
    "min clearance poses / between [cm] | lost full steps | max load angle [el. deg] | "
    "max tracking error [rad] | complete | consistent |\n"
    "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | "
    "--- | --- |"
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m hw.twin``."""
    parser = argparse.ArgumentParser(
        prog="python -m hw.twin",
        description="The firmware's pulses, from the simulator, move the MuJoCo arm.",
    )
    parser.add_argument("trajectories", nargs="+", help="trajectory .npz files")
    parser.add_argument("--config", default=str(DEFAULT_CONFIG), help="stepper configuration")
    parser.add_argument("--out", help="write the table to this Markdown file")
    return parser


def run(args: argparse.Namespace) -> int:
    """Everything after parsing: every file is read (and checked) before anything runs."""
    config = load_config(args.config)
    inputs = [(Path(f), *load_replay_inputs(f)) for f in args.trajectories]
    rows, consistent = [], True
    for path, trajectory, scenario, model in inputs:
        twin = simulate(trajectory, config, scenario, model)
        print(twin.report.summary(), flush=True)
        rows.append(table_row(twin.report, path.stem))
        consistent &= twin.report.consistent
    table = "\n".join([TABLE_HEADER, *rows]) + "\n"
    if args.out:
        text = (
            "# The twin: the firmware's pulses in the simulator, replayed in MuJoCo\n\n"
            "Written by `python -m hw.twin`; see hw/README.md for what each column means.\n\n"
            + table
        )
        write_atomic(Path(args.out), lambda p: Path(p).write_text(text, encoding="utf-8"))
        print(f"wrote {args.out}")
    else:
        print(table, end="")
    return 0 if consistent else 1


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hw.twin FILE.npz ... [--out TABLE.md]``: run each trajectory file in the
    simulated UNO, replay its pulses in MuJoCo and print (or write) one table row each.
    Any trajectory file with its scenario works, whichever planner wrote it."""
    args = build_parser().parse_args(argv)
    return run_command(lambda: run(args))
