"""Process isolation of a batch of runs: a forked child, a memory limit, a hard timeout each.

:func:`run_batch` is the sweep's Dask task. It reads the batch's scenarios and writes each
run's row (:mod:`harness.sweep.runs`); :func:`supervise` runs them in a child process that
the worker forks. The child caps its own address space, so a run that exhausts its memory
fails alone (``memory``); the worker kills the child when a run passes its hard timeout
(``timeout``) and sees it die of a crash or the kernel's OOM killer (``crashed``), then goes
on with the rest of the batch in a fresh child.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import pickle
import select
import signal
import struct
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from harness.core.errors import ScenarioError
from harness.core.scenario import Scenario
from harness.sweep.runs import (
    Limits,
    RunFn,
    RunSpec,
    base_row,
    run_outcome,
    scenario_from_text,
    utc_now,
)

__all__ = ["Ending", "Job", "run_batch", "supervise"]


@dataclass(frozen=True)
class Job:
    """A run handed to the child.

    Attributes:
        position: the run's index in its batch.
        spec: the run.
        scenario: its scenario.
        timeout_s: its hard timeout [s].
    """

    position: int
    spec: RunSpec
    scenario: Scenario
    timeout_s: float


def _send(fd: int, obj: object) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    buf = struct.pack("<I", len(data)) + data
    view = memoryview(buf)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _child(fd: int, run_fn: RunFn, jobs: Sequence[Job], memory_mb: int) -> None:
    """Body of the forked child: run each job, send ``(position, outcome)``; never returns."""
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
        for job in jobs:
            _send(fd, (job.position, run_outcome(run_fn, job.scenario, job.spec)))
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


def _fork(run_fn: RunFn, jobs: Sequence[Job], memory_mb: int) -> tuple[int, _Reader]:
    r, w = os.pipe()
    with warnings.catch_warnings():
        # A Dask worker has threads; the child only computes and exits through os._exit.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:
        os.close(r)
        _child(w, run_fn, jobs, memory_mb)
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


@dataclass(frozen=True)
class Ending:
    """How one run left the child.

    Attributes:
        position: the run's index in its batch.
        outcome: the outcome columns the child sent (:func:`harness.sweep.runs.run_outcome`);
            None when the child sent none: it was killed, or died, during the run.
        timed_out: the run passed its hard timeout and its child was killed.
        exit: how the child ended during the run: "killed by SIGSEGV", "exited with status
            1", or "" (a clean exit); "" when ``outcome`` is given.
    """

    position: int
    outcome: dict[str, Any] | None
    timed_out: bool = False
    exit: str = ""


def supervise(run_fn: RunFn, jobs: Sequence[Job], memory_mb: int) -> list[Ending]:
    """Run the jobs in order in forked children, each under its hard timeout.

    One child runs the jobs one after another, under an address space of its own size at
    the fork plus ``memory_mb`` [MiB]. A job that passes its timeout has its child killed; a
    child that dies takes the job it was running; either way the jobs after it go on in a
    fresh child.

    Returns:
        One ending per job, in the order of ``jobs`` (the order they run and end in).
    """
    todo = list(jobs)
    ended: list[Ending] = []
    while todo:
        pid, reader = _fork(run_fn, todo, memory_mb)
        deadline = time.monotonic() + todo[0].timeout_s
        try:
            while todo:
                what, msg = reader.get(deadline)
                if what == "ok":
                    pos, outcome = msg
                    ended.append(Ending(pos, outcome))
                    todo = [j for j in todo if j.position != pos]
                    if todo:
                        deadline = time.monotonic() + todo[0].timeout_s
                    continue
                job = todo.pop(0)
                how = _reap(pid, kill=what == "timeout")
                pid = 0
                ended.append(Ending(job.position, None, timed_out=what == "timeout", exit=how))
                break
        finally:
            os.close(reader.fd)
            if pid:
                _reap(pid, kill=False)
    return ended


def _prepare(
    specs: Sequence[RunSpec], texts: Mapping[str, str], limits: Limits, suite: str, commit: str
) -> tuple[list[dict[str, Any]], list[Job]]:
    """Each run's base row, and a job for each run whose scenario reads (the others' rows
    are ``bad_scenario`` failures already)."""
    rows: list[dict[str, Any]] = []
    jobs: list[Job] = []
    for pos, spec in enumerate(specs):
        try:
            scenario: Scenario | None = scenario_from_text(texts[spec.scenario])
        except (ScenarioError, KeyError) as e:
            scenario = None
            problem = str(e)
        rows.append(base_row(spec, scenario, suite, commit))
        if scenario is None:
            rows[-1].update(failure_reason="bad_scenario", failure_detail=problem)
            continue
        budget = rows[-1]["budget_s"]
        timeout_s = limits.run_timeout_s(budget if math.isfinite(budget) else 1.0)
        jobs.append(Job(pos, spec, scenario, timeout_s))
    return rows, jobs


def _ending_columns(end: Ending, job: Job, memory_mb: int) -> dict[str, Any]:
    """The columns a run's ending gives its row: its outcome, or why it has none."""
    if end.outcome is not None:
        return end.outcome
    if end.timed_out:
        return {
            "failure_reason": "timeout",
            "failure_detail": f"still running after the hard timeout of {job.timeout_s:g} s; "
            "killed",
            "run_time_s": job.timeout_s,
        }
    return {
        "failure_reason": "crashed",
        "failure_detail": f"the run's process {end.exit or 'ended early'} "
        f"(memory limit {memory_mb} MiB)",
    }


def _optimiser(row: Mapping[str, Any]) -> str:
    """The ``optimizer`` of a row's planner table, or ""."""
    try:
        options = json.loads(str(row.get("planner_options") or "{}"))
    except json.JSONDecodeError:
        return ""
    return str(options.get("optimizer", "")) if isinstance(options, dict) else ""


def run_batch(
    specs: Sequence[RunSpec],
    texts: Mapping[str, str],
    limits: Limits,
    *,
    suite: str = "",
    commit: str = "",
    run_fn: RunFn,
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
        run_fn: what one run does (:func:`harness.sweep.engine.run_planner` in a sweep).

    Returns:
        One row per run, in the order of ``specs``.
    """
    from planners import known_kinds
    from planners.optimised import load_optimiser
    from planners.warmup import warm_kernels

    # Import every planner module here, once per worker: the children inherit them, and
    # a child's memory limit is not spent on loading libraries.
    known_kinds()
    rows, jobs = _prepare(specs, texts, limits, suite, commit)
    # Compile (or load) the batch's numba kernels here, before any run's budget starts: the
    # children inherit them, and a warm worker pays nothing for the next batch.
    warm_kernels({rows[job.position]["planner_kind"] for job in jobs})
    # Likewise the metaheuristics' libraries (mealpy: 3 s to import, once per worker).
    for optimiser in {_optimiser(rows[job.position]) for job in jobs}:
        load_optimiser(optimiser)
    by_position = {job.position: job for job in jobs}
    for end in supervise(run_fn, jobs, limits.memory_mb):
        rows[end.position].update(_ending_columns(end, by_position[end.position], limits.memory_mb))
    for row in rows:
        row.setdefault("finished_utc", utc_now())
    return rows
