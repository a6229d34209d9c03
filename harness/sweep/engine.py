"""Sweeps: every planner of a suite on every generated scenario and seed, on Dask, one row a run.

``python -m harness sweep SUITE --out DIR`` generates the suite's scenarios into
``DIR/scenarios/``, then runs planners x scenarios x seeds on a Dask cluster: a
``LocalCluster`` with one worker process per core, or an existing cluster (``--scheduler``).
Runs travel in batches (so the engine costs well under 5 ms a run); each batch runs in a
child process that the worker forks, so that a run which hangs past its hard timeout is
killed and one that exhausts its memory limit fails alone. The driver writes each finished
batch at once as a Parquet part file under ``DIR/runs/`` (a temporary name, then a rename):
a sweep killed at any point keeps every finished run, and ``--resume`` runs only the runs no
part file holds. :func:`read_runs` gives the table, one row a run (:data:`COLUMNS`).
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import pickle
import platform
import select
import signal
import socket
import struct
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any, TextIO

import pyarrow as pa  # type: ignore[import-untyped]
import pyarrow.parquet as pq  # type: ignore[import-untyped]

from harness.bench.progress import Progress
from harness.core.atomic import write_atomic
from harness.core.errors import HarnessError, ScenarioError
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario, parse_scenario
from harness.sweep.suite import Suite, generate_scenario, load_suite

__all__ = [
    "COLUMNS",
    "Limits",
    "Progress",
    "RunFn",
    "RunSpec",
    "SweepError",
    "SweepSummary",
    "read_runs",
    "run_planner",
    "run_sweep",
]

MANIFEST = "sweep.json"
SWEEP_FORMAT = 1
#: How long a scheduler address may take to answer [s].
CONNECT_TIMEOUT_S = 5.0
#: A run's hard timeout when none is given: this many times its budget, plus the slack.
TIMEOUT_FACTOR = 3.0
TIMEOUT_SLACK_S = 10.0
DEFAULT_MEMORY_MB = 2048
MAX_BATCH = 64

#: One row per run: column name, Arrow type, meaning (units in the name).
COLUMNS: tuple[tuple[str, pa.DataType, str], ...] = (
    ("run_id", pa.string(), "scenario/planner/seed"),
    ("suite", pa.string(), "suite name"),
    ("scenario", pa.string(), "scenario name"),
    ("scenario_sha256", pa.string(), "SHA-256 of the scenario file"),
    ("family", pa.string(), "scenario family"),
    ("family_index", pa.int64(), "index within the family"),
    ("obstacle_count", pa.int64(), "number of obstacles"),
    ("clutter", pa.float64(), "obstacle area over the reachable area"),
    ("shapes", pa.string(), "obstacle shapes present"),
    ("link_radius_cm", pa.float64(), "link radius [cm]"),
    ("elbow", pa.string(), "IK branch"),
    ("path_exists", pa.bool_(), "the reference planner found a path"),
    ("reference_length_cm", pa.float64(), "reference (shortest) tip path length [cm]"),
    ("planner", pa.string(), "planner name"),
    ("planner_kind", pa.string(), "planner kind"),
    ("planner_options", pa.string(), "the planner's table, JSON"),
    ("budget_s", pa.float64(), "planning budget [s]"),
    ("budget_checks", pa.int64(), "work budget in pose validity checks, 0 if none"),
    ("budget_iterations", pa.int64(), "work budget in planner iterations, 0 if none"),
    ("seed", pa.int64(), "planning seed"),
    ("success", pa.bool_(), "a certified collision-free trajectory was produced"),
    ("failure_reason", pa.string(), "'' on success, else a reason word"),
    ("failure_detail", pa.string(), "one sentence"),
    ("budget_ended", pa.string(), "which budget ended a no_path_budget run: time, work; else ''"),
    ("length_cm", pa.float64(), "tip path length, polyline through the samples [cm]"),
    ("arc_length_cm", pa.float64(), "true arc length of a curve planner [cm], else NaN"),
    ("gap_pct", pa.float64(), "length over the reference, minus one [%]"),
    ("min_clearance_cm", pa.float64(), "certified clearance of the trajectory [cm]"),
    ("max_curvature_per_cm", pa.float64(), "largest discrete curvature of the tip path [1/cm]"),
    ("smoothness_per_cm", pa.float64(), "integral of squared curvature over length [1/cm]"),
    ("motion_time_s", pa.float64(), "duration of the timed trajectory [s]"),
    ("planning_time_s", pa.float64(), "the planner's own time [s]"),
    ("simplification_time_s", pa.float64(), "path simplification time [s], NaN if none"),
    ("iterations", pa.int64(), "planner iterations"),
    ("states", pa.int64(), "graph or tree states"),
    ("collision_checks", pa.int64(), "pose validity checks"),
    ("run_time_s", pa.float64(), "wall time of the whole run, checks and time law too [s]"),
    ("worker", pa.string(), "Dask worker address"),
    ("host", pa.string(), "host name"),
    ("machine", pa.string(), "platform, processor and core count"),
    ("versions", pa.string(), "software versions, JSON"),
    ("finished_utc", pa.string(), "when the run ended, ISO 8601"),
)
SCHEMA = pa.schema([(name, typ) for name, typ, _ in COLUMNS])
#: Columns that depend on when and where a run ran, not on what it computed.
VOLATILE = (
    "planning_time_s",
    "simplification_time_s",
    "run_time_s",
    "worker",
    "host",
    "machine",
    "versions",
    "finished_utc",
)
_INT_COLUMNS = {n for n, t, _ in COLUMNS if pa.types.is_integer(t)}
_FLOAT_COLUMNS = {n for n, t, _ in COLUMNS if pa.types.is_floating(t)}


class SweepError(HarnessError):
    """A sweep cannot start or resume: a bad option, an unreachable scheduler, a foreign folder."""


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
#: (a subset of :data:`COLUMNS`). Raising is a failed run; must be importable on the workers.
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


def run_planner(scenario: Scenario, planner_name: str, seed: int) -> dict[str, Any]:
    """The default run: :func:`harness.bench.run.run_once` (plan, check every sample, time the
    path, certify the trajectory), as the outcome columns of its row.

    Returns:
        The outcome columns of a successful run.

    Raises:
        RunFailed: no path, a rejected path, a trajectory that collides or another planning
            error, with its reason word (one of :data:`harness.bench.run.FAILURES`).
        Exception: an error the planner raised, unchanged.
    """
    from harness.bench.run import run_once

    outcome = run_once(scenario, planner_name, seed=seed)
    r = outcome.record
    if not r.success:
        # A verdict on the run is stored under its own word; any other error goes on to
        # _outcome, which names it (a bad planner table, memory, a planner's bug).
        if r.failure != "error":
            raise RunFailed(r.failure, r.failure_detail, budget_ended=r.budget_ended)
        outcome.unwrap()
    return {
        "planner_kind": r.kind,
        "success": True,
        "length_cm": r.length_cm,
        "arc_length_cm": r.arc_length_cm,
        "min_clearance_cm": r.min_clearance_cm,
        "max_curvature_per_cm": r.max_curvature_per_cm,
        "smoothness_per_cm": r.curvature_sq_integral_per_cm,
        "motion_time_s": r.motion_time_s,
        "planning_time_s": r.planner_time_s,
        "simplification_time_s": r.simplification_time_s,
        "iterations": r.iterations,
        "states": r.states,
        "collision_checks": r.collision_checks,
    }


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
def _parse(text: str) -> Scenario:
    """A scenario from its TOML text (cached: a batch reuses a worker's parsed scenarios)."""
    import dataclasses
    import hashlib
    import tomllib

    scenario = parse_scenario(tomllib.loads(text), file="<sweep>")
    return dataclasses.replace(scenario, digest=hashlib.sha256(text.encode()).hexdigest())


def _base_row(spec: RunSpec, scenario: Scenario | None, suite: str, commit: str) -> dict[str, Any]:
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


def _outcome(run_fn: RunFn, scenario: Scenario, spec: RunSpec) -> dict[str, Any]:
    """Run one planner and turn any failure into the reason columns."""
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
    out["finished_utc"] = datetime.now(UTC).isoformat(timespec="milliseconds")
    ref, length = out.get("reference_length_cm"), out.get("length_cm")
    if out.get("success") and ref is None:
        ref = scenario.generated.get("reference_length_cm", math.nan)
    if out.get("success") and isinstance(ref, float) and math.isfinite(ref) and ref > 0:
        out["gap_pct"] = 100.0 * (float(length or math.nan) / ref - 1.0)
    return out


# -- the isolated child process that runs a batch -------------------------------------------


def _send(fd: int, obj: object) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    buf = struct.pack("<I", len(data)) + data
    view = memoryview(buf)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _child(
    fd: int, run_fn: RunFn, todo: Sequence[tuple[int, RunSpec, Scenario]], memory_mb: int
) -> None:
    """Body of the forked child: run each run, send ``(position, outcome)``; never returns."""
    status = 0
    try:
        import faulthandler
        import resource

        # A crash is the run's row ("crashed", with the signal), not a dump over the bar.
        faulthandler.disable()

        with open("/proc/self/statm") as fh:
            vsize = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
        cap = vsize + memory_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        for pos, spec, scenario in todo:
            _send(fd, (pos, _outcome(run_fn, scenario, spec)))
    except BaseException:
        status = 1
    finally:
        os._exit(status)


class _Reader:
    """Length-prefixed pickles from the child's pipe, each awaited until a deadline."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self.buf = b""

    def get(self, deadline: float) -> tuple[str, Any]:
        """("ok", message), ("timeout", None) or ("eof", None)."""
        while True:
            if len(self.buf) >= 4:
                (n,) = struct.unpack("<I", self.buf[:4])
                if len(self.buf) >= 4 + n:
                    msg = pickle.loads(self.buf[4 : 4 + n])
                    self.buf = self.buf[4 + n :]
                    return "ok", msg
            left = deadline - time.monotonic()
            if left <= 0:
                return "timeout", None
            ready, _, _ = select.select([self.fd], [], [], left)
            if not ready:
                return "timeout", None
            chunk = os.read(self.fd, 1 << 16)
            if not chunk:
                return "eof", None
            self.buf += chunk


def _fork(
    run_fn: RunFn, todo: Sequence[tuple[int, RunSpec, Scenario]], memory_mb: int
) -> tuple[int, _Reader]:
    r, w = os.pipe()
    with warnings.catch_warnings():
        # A Dask worker has threads; the child only computes and exits through os._exit.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:
        os.close(r)
        _child(w, run_fn, todo, memory_mb)
    os.close(w)
    return pid, _Reader(r)


def _reap(pid: int, kill: bool) -> str:
    """Wait for the child; a description of how it ended ("" for a clean exit)."""
    if kill:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        return f"killed by {signal.Signals(sig).name}"
    code = os.WEXITSTATUS(status)
    return "" if code == 0 else f"exited with status {code}"


def run_batch(
    specs: Sequence[RunSpec],
    texts: Mapping[str, str],
    limits: Limits,
    *,
    suite: str = "",
    commit: str = "",
    run_fn: RunFn = run_planner,
) -> list[dict[str, Any]]:
    """Run a batch of runs in a forked child, under a hard timeout and a memory limit each.

    This is the Dask task. A run that passes its timeout is killed and recorded as
    ``timeout``; a child that dies (the kernel's OOM killer, a crash) fails the run it was in
    (``crashed``), and the rest of the batch goes on in a fresh child.

    Args:
        specs: the runs.
        texts: scenario TOML text by scenario name, for every scenario of ``specs``.
        limits: timeout and memory limit per run.
        suite: the suite name, for the rows.
        commit: planar2r's git commit on the driver, for the rows.
        run_fn: what one run does (:func:`run_planner`).

    Returns:
        One row per run, in the order of ``specs``.
    """
    from planners import known_kinds
    from planners.warmup import warm_kernels

    # Import every planner module here, once per worker: the children inherit them, and
    # a child's memory limit is not spent on loading libraries.
    known_kinds()
    rows: list[dict[str, Any]] = []
    todo: list[tuple[int, RunSpec, Scenario]] = []
    timeouts: list[float] = []
    for pos, spec in enumerate(specs):
        try:
            scenario: Scenario | None = _parse(texts[spec.scenario])
        except (ScenarioError, KeyError) as e:
            scenario = None
            problem = str(e)
        rows.append(_base_row(spec, scenario, suite, commit))
        if scenario is None:
            rows[-1].update(failure_reason="bad_scenario", failure_detail=problem)
            timeouts.append(0.0)
            continue
        budget = rows[-1]["budget_s"]
        timeouts.append(limits.run_timeout_s(budget if math.isfinite(budget) else 1.0))
        todo.append((pos, spec, scenario))
    # Compile (or load) the batch's numba kernels here, before any run's budget starts: the
    # children inherit them, and a warm worker pays nothing for the next batch.
    warm_kernels({rows[pos]["planner_kind"] for pos, _, _ in todo})
    while todo:
        pid, reader = _fork(run_fn, todo, limits.memory_mb)
        deadline = time.monotonic() + timeouts[todo[0][0]]
        try:
            while todo:
                what, msg = reader.get(deadline)
                if what == "ok":
                    pos, outcome = msg
                    rows[pos].update(outcome)
                    todo = [t for t in todo if t[0] != pos]
                    if todo:
                        deadline = time.monotonic() + timeouts[todo[0][0]]
                    continue
                pos = todo.pop(0)[0]
                ended = _reap(pid, kill=what == "timeout")
                pid = 0
                if what == "timeout":
                    rows[pos].update(
                        failure_reason="timeout",
                        failure_detail=f"still running after the hard timeout of "
                        f"{timeouts[pos]:g} s; killed",
                        run_time_s=timeouts[pos],
                    )
                else:
                    rows[pos].update(
                        failure_reason="crashed",
                        failure_detail=f"the run's process {ended or 'ended early'} "
                        f"(memory limit {limits.memory_mb} MiB)",
                    )
                break
        finally:
            os.close(reader.fd)
            if pid:
                _reap(pid, kill=False)
    for row in rows:
        row.setdefault("finished_utc", datetime.now(UTC).isoformat(timespec="milliseconds"))
    return rows


def generate_task(suite: Suite, family: str, index: int) -> tuple[str, str]:
    """Dask task: one scenario of the suite, as (name, TOML text)."""
    g = generate_scenario(suite, family, index)
    return g.name, g.toml


# -- storage ---------------------------------------------------------------------------------


def _table(rows: Sequence[Mapping[str, Any]]) -> pa.Table:
    cols: dict[str, list[Any]] = {name: [] for name, _, _ in COLUMNS}
    for row in rows:
        for name in cols:
            v = row.get(name)
            if v is None:
                v = math.nan if name in _FLOAT_COLUMNS else (0 if name in _INT_COLUMNS else None)
                if name in ("success", "path_exists"):
                    v = False
                elif v is None:
                    v = ""
            cols[name].append(v)
    return pa.table(cols, schema=SCHEMA)


def _write_part(runs_dir: Path, name: str, rows: Sequence[Mapping[str, Any]]) -> Path:
    table = _table(rows)

    def write(tmp: str) -> None:
        pq.write_table(table, tmp)
        # On disk before the rename: a machine lost after it keeps the whole part.
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)

    return write_atomic(runs_dir / name, write)


def read_runs(sweep_dir: str | Path) -> pa.Table:
    """Every stored run of a sweep folder, sorted by ``run_id``; one row per run.

    Raises:
        SweepError: the folder holds no sweep.
    """
    runs_dir = Path(sweep_dir) / "runs"
    if not (Path(sweep_dir) / MANIFEST).is_file():
        raise SweepError(f"{sweep_dir}: holds no sweep (no {MANIFEST})")
    parts = sorted(runs_dir.glob("part-*.parquet"))
    if not parts:
        return SCHEMA.empty_table()
    table = pa.concat_tables([pq.read_table(p, schema=SCHEMA) for p in parts])
    return table.sort_by("run_id")


def _stored_ids(sweep_dir: Path) -> set[str]:
    """The run ids of every readable part; an unreadable part is renamed ``corrupt-*``, so
    that its runs count as missing and run again."""
    parts = sorted((sweep_dir / "runs").glob("part-*.parquet"))
    ids: set[str] = set()
    for p in parts:
        try:
            ids.update(pq.read_table(p, columns=["run_id"]).column(0).to_pylist())
        except (pa.ArrowException, OSError):
            p.rename(p.with_name("corrupt-" + p.name))
    return ids


# -- the driver ------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did.

    Attributes:
        out: the sweep folder.
        total: runs in the sweep.
        ran: runs this invocation ran.
        failed: of those, the failed runs.
        skipped: runs already stored (resume).
        wall_s: wall time of this invocation [s].
        workers: Dask workers used.
    """

    out: Path
    total: int
    ran: int
    failed: int
    skipped: int
    wall_s: float
    workers: int


@dataclass
class _Cluster:
    """A Dask client, and the LocalCluster it owns (None on an existing scheduler)."""

    client: Any
    cluster: Any = None
    workers: int = 0

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


def _connect(scheduler: str | None, workers: int | None) -> _Cluster:
    """A Dask client on the given scheduler, or on a new LocalCluster of worker processes."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(  # type: ignore[no-untyped-call]
                scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False
            )
        except (OSError, TimeoutError, ValueError) as e:
            raise SweepError(
                f"--scheduler {scheduler}: no Dask scheduler answers there within "
                f"{CONNECT_TIMEOUT_S:g} s ({type(e).__name__}); nothing was written"
            ) from None
        n = len(client.scheduler_info().get("workers", {}))
        return _Cluster(client, None, n)
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address="127.0.0.1:0",  # loopback, a free port: never 8787 taken by another
        silence_logs=50,
        host="127.0.0.1",
    )
    client = Client(cluster, set_as_default=False)  # type: ignore[no-untyped-call]
    return _Cluster(client, cluster, n)


def _git_commit() -> str:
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


def _manifest(suite: Suite) -> dict[str, Any]:
    return {
        "format": SWEEP_FORMAT,
        "suite": suite.name,
        "suite_file": str(suite.source),
        "suite_sha256": suite.digest,
        "scenarios": suite.total,
        "planners": sorted(suite.planners),
    }


def _check_folder(out: Path, suite: Suite, resume: bool) -> None:
    mpath = out / MANIFEST
    if not mpath.exists():
        # Nothing stored yet: with or without --resume, every run is missing.
        if out.exists() and any(out.iterdir()):
            raise SweepError(
                f"{out}: exists, is not empty and holds no sweep ({MANIFEST}); give a new or "
                "empty --out folder"
            )
        return
    if not resume:
        raise SweepError(
            f"{out}: already holds a sweep; pass --resume to finish it, or give another --out"
        )
    try:
        found = json.loads(mpath.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise SweepError(f"{mpath}: unreadable sweep manifest ({e})") from None
    if found.get("suite") != suite.name or found.get("suite_sha256") != suite.digest:
        raise SweepError(
            f"--resume: {out} holds a sweep of suite {found.get('suite')!r} "
            f"({found.get('suite_file')}, sha256 {str(found.get('suite_sha256'))[:12]}), not of "
            f"suite {suite.name!r} ({suite.source}, sha256 {suite.digest[:12]}); "
            "refusing to mix them"
        )


def _runs(suite: Suite, first: Scenario) -> list[RunSpec]:
    """Every run: scenarios in suite order, planners in file order, seeds 0..seeds-1."""
    from planners import build_planner

    seeds = {name: build_planner(first, name).seeds for name in suite.planners}
    names = [f"{fam}_{i:05d}" for fam, i in suite.members()]
    return [RunSpec(s, p, k) for s in names for p in suite.planners for k in range(seeds[p])]


def _batches(runs: Sequence[RunSpec], size: int) -> Iterator[list[RunSpec]]:
    for i in range(0, len(runs), size):
        yield list(runs[i : i + size])


def run_sweep(
    suite_path: str | Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    batch: int | None = None,
    limits: Limits | None = None,
    stream: TextIO | None = sys.stderr,
    run_fn: RunFn = run_planner,
    max_runs: int | None = None,
) -> SweepSummary:
    """Generate a suite's scenarios (where missing) and run every missing run on Dask.

    Args:
        suite_path: the suite TOML file.
        out: the sweep folder: ``sweep.json``, ``scenarios/``, ``runs/part-*.parquet``.
        scheduler: address of an existing Dask scheduler; None starts a LocalCluster.
        workers: LocalCluster worker processes (default: one per core).
        resume: finish the sweep in ``out`` (which must be of the same suite file); a new or
            empty ``out`` starts the sweep.
        batch: runs per Dask task (default: enough tasks to keep every worker busy, at most
            64 runs a task).
        limits: hard timeout and memory limit of a run.
        stream: where the progress bar goes (None: nowhere).
        run_fn: what one run does (tests swap in planners that hang or crash).
        max_runs: stop after this many runs (a partial sweep, for tests and trials).

    Raises:
        SuiteError: a bad suite file.
        SweepError: a bad option, an unreachable scheduler, or a folder of another suite.
    """
    t0 = time.monotonic()
    out = Path(out)
    suite = load_suite(suite_path)
    limits = limits or Limits()
    if workers is not None and workers < 1:
        raise SweepError(f"--workers must be at least 1 (got {workers})")
    if batch is not None and batch < 1:
        raise SweepError(f"--batch must be at least 1 (got {batch})")
    _check_folder(out, suite, resume)
    conn = _connect(scheduler, workers)
    try:
        n_workers = max(conn.workers, 1)
        scen_dir = out / "scenarios"
        if not (out / MANIFEST).exists():
            out.mkdir(parents=True, exist_ok=True)
            body = json.dumps(_manifest(suite), indent=2) + "\n"
            _write_text(out / MANIFEST, body)
        texts = _generate(conn.client, suite, scen_dir)
        first = load_scenario(scen_dir / f"{next(iter(texts))}.toml")
        runs = _runs(suite, first)
        stored = _stored_ids(out)
        missing = [r for r in runs if r.run_id not in stored]
        if max_runs is not None:
            missing = missing[:max_runs]
        size = batch or max(1, min(MAX_BATCH, math.ceil(len(missing) / (4 * n_workers))))
        skipped = len(runs) - len(_pending(runs, stored))
        progress = Progress(len(runs), stream, already=skipped)
        ran, failed = _execute(
            conn.client, suite, missing, texts, size, limits, run_fn, out, progress
        )
        progress.close()
        if not set(r.run_id for r in runs) - _stored_ids(out):
            table = read_runs(out)
            write_atomic(out / "runs.parquet", lambda tmp: pq.write_table(table, tmp))
    finally:
        conn.close()
    return SweepSummary(out, len(runs), ran, failed, skipped, time.monotonic() - t0, n_workers)


def _write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` whole or not at all."""
    return write_atomic(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def _pending(runs: Sequence[RunSpec], stored: set[str]) -> list[RunSpec]:
    return [r for r in runs if r.run_id not in stored]


def _generate(client: Any, suite: Suite, scen_dir: Path) -> dict[str, str]:
    """Every scenario's TOML text by name; the missing files are generated on the cluster."""
    from distributed import as_completed

    texts: dict[str, str] = {}
    todo = []
    for fam, i in suite.members():
        path = scen_dir / f"{fam}_{i:05d}.toml"
        if path.is_file():
            texts[path.stem] = path.read_text(encoding="utf-8")
        else:
            todo.append((fam, i))
    if todo:
        futures = [client.submit(generate_task, suite, fam, i, pure=False) for fam, i in todo]
        for fut in as_completed(futures, loop=client.loop):  # type: ignore[no-untyped-call]
            name, text = fut.result()
            _write_text(scen_dir / f"{name}.toml", text)
            texts[name] = text
    return {f"{fam}_{i:05d}": texts[f"{fam}_{i:05d}"] for fam, i in suite.members()}


def _execute(
    client: Any,
    suite: Suite,
    runs: Sequence[RunSpec],
    texts: Mapping[str, str],
    size: int,
    limits: Limits,
    run_fn: RunFn,
    out: Path,
    progress: Progress,
) -> tuple[int, int]:
    """Submit the runs in batches and store each finished batch at once."""
    from distributed import as_completed

    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    commit = _git_commit()
    stamp = f"{datetime.now(UTC):%Y%m%dT%H%M%S}-{os.getpid()}"
    futures = {}
    for k, specs in enumerate(_batches(runs, size)):
        batch_texts = {s.scenario: texts[s.scenario] for s in specs}
        fut = client.submit(
            run_batch, specs, batch_texts, limits, suite=suite.name, commit=commit,
            run_fn=run_fn, pure=False,
        )  # fmt: skip
        futures[fut] = (k, specs)
    ran = failed = 0
    try:
        for fut in as_completed(list(futures), loop=client.loop):  # type: ignore[no-untyped-call]
            k, specs = futures[fut]
            try:
                rows = fut.result()
            except Exception as e:  # the worker died under this batch again and again
                rows = [
                    {**_base_row(s, _parse(texts[s.scenario]), suite.name, commit),
                     "failure_reason": "worker_lost",
                     "failure_detail": f"{type(e).__name__}: {e}"[:500]}
                    for s in specs
                ]  # fmt: skip
            _write_part(runs_dir, f"part-{stamp}-{k:06d}.parquet", rows)
            bad = sum(1 for r in rows if not r.get("success"))
            ran += len(rows)
            failed += bad
            progress.update(len(rows), bad)
    finally:
        for fut in futures:
            fut.release()
    return ran, failed
