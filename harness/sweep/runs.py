"""One run of a sweep: its key, its limits, the contract of what runs it, and its row.

A run is one planner of one scenario with one seed (:class:`RunSpec`). Whatever runs it (a
:data:`RunFn`) returns its outcome columns or raises :class:`RunFailed`; :func:`run_outcome`
turns either, or any other exception, into the columns of a finished run, and
:func:`base_row` gives the columns known before it starts: the scenario's family
parameters, the planner's table, where and with what software it runs. The column set is
:func:`harness.sweep.storage.columns`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import math
import os
import platform
import socket
import subprocess
import time
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from harness.core.errors import HarnessError, ScenarioError
from harness.core.scenario import Scenario
from harness.core.scenario_file import parse_scenario

__all__ = [
    "DEFAULT_MEMORY_MB",
    "SWEEP_FAILURES",
    "Limits",
    "RunFailed",
    "RunFn",
    "RunSpec",
    "SweepError",
    "base_row",
    "git_commit",
    "run_outcome",
    "scenario_from_text",
    "utc_now",
]

#: The failure words only a sweep gives, beside ``harness.bench.run.FAILURES``: a planner
#: table or a scenario file that could not be read, and the isolated child's ends.
SWEEP_FAILURES: tuple[str, ...] = (
    "bad_planner_table",
    "bad_scenario",
    "timeout",
    "memory",
    "crashed",
    "worker_lost",
)
#: A run's hard timeout when none is given: this many times its budget, plus the slack.
TIMEOUT_FACTOR = 3.0
TIMEOUT_SLACK_S = 10.0
#: Address space one run may add to its worker when none is given [MiB].
DEFAULT_MEMORY_MB = 2048


@dataclass(frozen=True)
class RunSpec:
    """One run: a planner of a scenario with one seed.

    Attributes:
        scenario: the scenario name (its file is ``scenarios/NAME.toml`` of the sweep).
        planner: a ``[planners.NAME]`` of the scenario.
        seed: the planning seed.
    """

    scenario: str
    planner: str
    seed: int

    @property
    def run_id(self) -> str:
        """The run's key in the results table."""
        return f"{self.scenario}/{self.planner}/{self.seed}"


class SweepError(HarnessError):
    """A sweep cannot start or resume: a bad option, an unreachable scheduler, a foreign folder."""


@dataclass(frozen=True)
class Limits:
    """What one run may use before it is stopped and recorded as failed.

    Attributes:
        timeout_s: hard wall-clock limit of one run [s]; None: ``3 x budget + 10 s``.
        memory_mb: address space a run may add to its worker [MiB].
    """

    timeout_s: float | None = None
    memory_mb: int = DEFAULT_MEMORY_MB

    def __post_init__(self) -> None:
        if self.timeout_s is not None and not (
            math.isfinite(self.timeout_s) and self.timeout_s > 0
        ):
            raise SweepError(
                f"--timeout must be a positive number of seconds (got {self.timeout_s})"
            )
        if self.memory_mb < 16:
            raise SweepError(f"--memory-mb must be at least 16 (got {self.memory_mb})")

    def run_timeout_s(self, budget_s: float) -> float:
        """The hard timeout of a run whose planning budget is ``budget_s`` [s]."""
        if self.timeout_s is not None:
            return self.timeout_s
        return TIMEOUT_FACTOR * budget_s + TIMEOUT_SLACK_S


#: What runs one planner on one scenario with one seed and returns its outcome columns
#: (a subset of :func:`harness.sweep.storage.columns`). Raising is a failed run; must be
#: importable on the workers.
RunFn = Callable[[Scenario, str, int], dict[str, Any]]


class RunFailed(Exception):
    """A run that ended without a trajectory, with its reason word and one sentence.

    Attributes:
        reason: the ``failure_reason`` word.
        detail: the ``failure_detail`` sentence.
        budget_ended: for ``no_path_budget``, which budget ended it ("time" or "work");
            else "".
    """

    def __init__(self, reason: str, detail: str, *, budget_ended: str = "") -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail
        self.budget_ended = budget_ended


def utc_now() -> str:
    """Now, as the ``finished_utc`` column writes it (ISO 8601, milliseconds, UTC)."""
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def git_commit() -> str:
    """planar2r's git commit (12 hex digits) in this process's checkout; "" if unknown."""
    root = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip()


@functools.cache
def _environment() -> dict[str, str]:
    """Host, machine and package versions of this process (the same for all its runs)."""
    versions = {"python": platform.python_version()}
    for pkg in ("planar2r", "numpy", "scipy", "dask", "distributed", "pyarrow", "ompl", "numba"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            versions[pkg] = metadata.version(pkg)
    return {
        "host": socket.gethostname(),
        "machine": f"{platform.platform()}; {platform.processor() or platform.machine()}; "
        f"{os.cpu_count()} cores",
        "versions": json.dumps(versions, sort_keys=True),
    }


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"local-{os.getpid()}"


@functools.lru_cache(maxsize=256)
def scenario_from_text(text: str) -> Scenario:
    """A scenario from its TOML text, its digest that of the text (cached: a batch reuses a
    worker's parsed scenarios).

    Raises:
        ScenarioError: the text is not a valid scenario.
    """
    scenario = parse_scenario(tomllib.loads(text), file="<sweep>")
    return dataclasses.replace(scenario, digest=hashlib.sha256(text.encode()).hexdigest())


def base_row(spec: RunSpec, scenario: Scenario | None, suite: str, commit: str) -> dict[str, Any]:
    """The columns of a run known before it starts, as a failed run (``success`` False).

    Args:
        spec: the run.
        scenario: its scenario; None when its file could not be read (the scenario columns
            are then empty).
        suite: the suite name.
        commit: planar2r's git commit on the driver.
    """
    g: Mapping[str, Any] = scenario.generated if scenario is not None else {}
    table = scenario.planners.get(spec.planner) if scenario is not None else None
    options = dict(table.table) if table is not None else {}
    budget = options.get("budget_s", 1.0)

    def work(key: str) -> int:
        v = options.get(key, 0)
        return v if isinstance(v, int) and not isinstance(v, bool) else -1

    env = _environment()
    versions = json.loads(env["versions"])
    versions["planar2r_commit"] = commit
    return {
        "run_id": spec.run_id,
        "suite": suite,
        "scenario": spec.scenario,
        "scenario_sha256": scenario.digest if scenario is not None else "",
        "family": g.get("family", ""),
        "family_index": g.get("index", -1),
        "obstacle_count": len(scenario.obstacles) if scenario is not None else -1,
        "clutter": g.get("clutter", math.nan),
        "shapes": g.get("shapes", ""),
        "link_radius_cm": scenario.arm.link_radius if scenario is not None else math.nan,
        "elbow": scenario.arm.elbow.value if scenario is not None else "",
        "path_exists": bool(g.get("path_exists", False)),
        "reference_length_cm": g.get("reference_length_cm", math.nan),
        "planner": spec.planner,
        "planner_kind": str(options.get("kind", spec.planner)),
        "planner_options": json.dumps(options, sort_keys=True, default=str),
        "budget_s": float(budget) if isinstance(budget, int | float) else math.nan,
        "budget_checks": work("budget_checks"),
        "budget_iterations": work("budget_iterations"),
        "seed": spec.seed,
        "success": False,
        "failure_reason": "",
        "failure_detail": "",
        "worker": _worker_address(),
        "host": env["host"],
        "machine": env["machine"],
        "versions": json.dumps(versions, sort_keys=True),
    }


def run_outcome(run_fn: RunFn, scenario: Scenario, spec: RunSpec) -> dict[str, Any]:
    """Run one planner and give its outcome columns; any failure becomes the reason columns.

    Besides what ``run_fn`` returns: ``run_time_s`` (the whole call [s]), ``planning_time_s``
    where the run did not report one (the time it took to fail [s]), ``finished_utc``, and
    ``gap_pct`` for a success on a scenario with a reference length [%].
    """
    t0 = time.perf_counter()
    try:
        out = dict(run_fn(scenario, spec.planner, spec.seed))
    except RunFailed as e:
        out = {
            "success": False,
            "failure_reason": e.reason,
            "failure_detail": e.detail,
            "budget_ended": e.budget_ended,
        }
    except ScenarioError as e:
        out = {"success": False, "failure_reason": "bad_planner_table", "failure_detail": str(e)}
    except MemoryError:
        out = {"success": False, "failure_reason": "memory", "failure_detail": "MemoryError"}
    except Exception as e:  # a planner's own bug is a failed run, not a failed sweep
        out = {
            "success": False,
            "failure_reason": "error",
            "failure_detail": f"{type(e).__name__}: {e}"[:500],
        }
    out["run_time_s"] = time.perf_counter() - t0
    # A run that failed before the planner reported its time: the time it took to fail.
    out.setdefault("planning_time_s", out["run_time_s"])
    out["finished_utc"] = utc_now()
    ref, length = out.get("reference_length_cm"), out.get("length_cm")
    if out.get("success") and ref is None:
        ref = scenario.generated.get("reference_length_cm", math.nan)
    if out.get("success") and isinstance(ref, float) and math.isfinite(ref) and ref > 0:
        out["gap_pct"] = 100.0 * (float(length or math.nan) / ref - 1.0)
    return out
