"""Writes results/speed.md from the pytest-benchmark figures of `make benchmark`, and says
in the session's last lines which speed targets were missed."""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

# The render benchmark draws in this process: MuJoCo reads MUJOCO_GL when first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

RESULTS = Path(__file__).resolve().parent.parent / "results"
TARGETS_MS = {
    "test_workspace_analysis_1mm": 500.0,
    "test_plan_and_validate": 2.0,
    "test_build_mujoco_model": 5.0,
    "test_kinematic_replay_10k_samples": 200.0,  # 50,000 samples/s
    "test_render_30_frames": 1033.0,  # 30 frames/s at 640 x 480 (31 frames)
    "test_shortest": 20.0,  # the reference path on a paper case
    "test_single_pose_through_ompl_callback": 0.002,  # one pose through OMPL, 2 us
    "test_batch_1m_poses_fastcheck": 100.0,  # 10 million poses/s
    "test_optimised_curve_slsqp": 100.0,  # the gradient-optimised curve
    "test_refuse_hostile_scenario": 2000.0,  # a refusal within about 2 s
    "test_refuse_hostile_trajectory": 2000.0,
    "test_report_from_10000_stored_runs": 60_000.0,  # the sweep report of 10,000 runs
    "test_stepper_physics_3s_trajectory": 345.0,  # 3.45 s simulated at >= 10x real time
    "test_torque_law_case1_bezier": 10.0,  # the torque time law on a paper path
    "test_torque_check_10k_samples": 20.0,  # the torque check of 10,000 samples
}


@dataclass(frozen=True)
class Verdict:
    """One benchmark against its target.

    Attributes:
        name: the benchmark, with its parameters (``test_plan_and_validate[case1-bezier]``).
        median_ms: its median [ms].
        target_ms: the median it must stay under [ms], or None when it has no target.
    """

    name: str
    median_ms: float
    target_ms: float | None

    @property
    def missed(self) -> bool:
        """True when the median is not under the target."""
        return self.target_ms is not None and not self.median_ms < self.target_ms


_VERDICTS = pytest.StashKey[list[Verdict]]()
_FIGURES = pytest.StashKey[list[str]]()


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--speed-md",
        type=Path,
        default=RESULTS / "speed.md",
        help="where to write the speed-target table (default: results/speed.md)",
    )


def pytest_benchmark_update_json(config: Any, benchmarks: Any, output_json: dict) -> None:
    verdicts = [
        Verdict(
            bench["name"],
            bench["stats"]["median"] * 1e3,
            TARGETS_MS.get(bench["name"].split("[")[0]),
        )
        for bench in sorted(output_json["benchmarks"], key=lambda b: b["name"])
    ]
    config.stash[_VERDICTS] = verdicts
    config.stash[_FIGURES] = [
        f"{bench['name']}: {bench['extra_info']['figure']}"
        for bench in sorted(output_json["benchmarks"], key=lambda b: b["name"])
        if "figure" in bench.get("extra_info", {})
    ]
    stats = {bench["name"]: bench["stats"] for bench in output_json["benchmarks"]}
    rows = []
    for v in verdicts:
        s = stats[v.name]
        mark = "-" if v.target_ms is None else ("MISSED" if v.missed else "met")
        rows.append(
            f"| {v.name} | {v.median_ms:.3f} | {s['iqr'] * 1e3:.3f} | "
            f"{s['min'] * 1e3:.3f} | {s['rounds']} | "
            f"{'-' if v.target_ms is None else f'< {v.target_ms:g}'} | {mark} |"
        )
    text = "\n".join(
        [
            "# Speed targets (pytest-benchmark)",
            "",
            "Written by `make benchmark`; times in ms, measured side by side in one run on "
            f"{platform.machine()} with {os.cpu_count()} CPUs "
            f"(Python {platform.python_version()}).",
            "",
            "The replay target is 10,000 samples in 200 ms (50,000 samples/s); the render "
            "target is 31 frames of 640 x 480 in 1 s (30 frames/s), drawn by Mesa's EGL on "
            "the CPU.",
            "",
            "| benchmark | median | IQR | min | rounds | target | |",
            "| --- | ---: | ---: | ---: | ---: | --- | --- |",
            *rows,
            "",
            "Figures the benchmarks measured inside their runs:",
            "",
            *[f"- {line}" for line in config.stash[_FIGURES]],
            "",
        ]
    )
    out = Path(config.getoption("speed_md"))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out)


@pytest.hookimpl(trylast=True)
def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    """After pytest-benchmark's table: the figures benchmarks measured inside their runs
    (numba's first-run and warm times, the sweep engine's overhead per run, ...), then
    each missed target, or that all were met."""
    figures = config.stash.get(_FIGURES, [])
    if figures:
        terminalreporter.section("figures measured inside the benchmarks")
        for line in figures:
            terminalreporter.write_line(line)
    verdicts = config.stash.get(_VERDICTS, None)
    if verdicts is None:
        if not config.getoption("benchmark_disable", False):
            terminalreporter.write_line(
                "speed targets not checked: they are checked when the figures are saved "
                "(--benchmark-json, as `make benchmark` does)"
            )
        return
    speed_md = config.getoption("speed_md")
    measured = {v.name.split("[")[0] for v in verdicts}
    unmeasured = sorted(set(TARGETS_MS) - measured)
    missed = [v for v in verdicts if v.missed]
    terminalreporter.section("speed targets")
    for v in missed:
        terminalreporter.write_line(
            f"speed target MISSED: {v.name}: median {v.median_ms:.3f} ms, "
            f"target < {v.target_ms:g} ms",
            red=True,
        )
    for name in unmeasured:
        terminalreporter.write_line(f"speed target not measured (skipped?): {name}", yellow=True)
    checked = sum(v.target_ms is not None for v in verdicts)
    if missed:
        terminalreporter.write_line(
            f"{len(missed)} of {checked} speed targets MISSED (table: {speed_md})", red=True
        )
    elif unmeasured:
        terminalreporter.write_line(
            f"the {checked} speed targets measured are met, {len(unmeasured)} not measured "
            f"(table: {speed_md})",
            yellow=True,
        )
    else:
        terminalreporter.write_line(
            f"all speed targets met ({checked} benchmarks with a target; table: {speed_md})",
            green=True,
        )
