"""Writes results/speed.md from the pytest-benchmark figures of `make benchmark`."""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent.parent / "results"
TARGETS_MS = {"test_workspace_analysis_1mm": 500.0, "test_plan_and_validate": 2.0}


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
