"""Writes results/speed.md from the pytest-benchmark figures of `make benchmark`."""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

# The render benchmark draws in this process: MuJoCo reads MUJOCO_GL when first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

RESULTS = Path(__file__).resolve().parent.parent / "results"
TARGETS_MS = {
    "test_workspace_analysis_1mm": 500.0,
    "test_plan_and_validate": 2.0,
    "test_build_mujoco_model": 5.0,
    "test_kinematic_replay_10k_samples": 200.0,  # 50,000 samples/s
    "test_render_30_frames": 1033.0,  # 30 frames/s at 640 x 480 (31 frames)
    "test_shortest": 20.0,  # issue 8: the reference path on a paper case
}


def pytest_benchmark_update_json(config: Any, benchmarks: Any, output_json: dict) -> None:
    rows = []
    for bench in sorted(output_json["benchmarks"], key=lambda b: b["name"]):
        stats = bench["stats"]
        target = TARGETS_MS.get(bench["name"].split("[")[0])
        median_ms = stats["median"] * 1e3
        verdict = "-" if target is None else ("met" if median_ms < target else "MISSED")
        rows.append(
            f"| {bench['name']} | {median_ms:.3f} | {stats['iqr'] * 1e3:.3f} | "
            f"{stats['min'] * 1e3:.3f} | {stats['rounds']} | "
            f"{'-' if target is None else f'< {target:g}'} | {verdict} |"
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
        ]
    )
    RESULTS.mkdir(exist_ok=True)
    tmp = RESULTS / ".speed.md.tmp"
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(RESULTS / "speed.md")
