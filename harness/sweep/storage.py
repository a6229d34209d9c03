"""The sweep folder on disk: its manifest, the run rows as Parquet part files, resuming.

A sweep folder holds ``sweep.json`` (which suite it runs), ``scenarios/NAME.toml`` and
``runs/part-*.parquet``: each finished batch is one part, written under a temporary name,
flushed to disk and renamed, so a sweep killed at any point keeps every finished run. When
every run is stored, ``runs.parquet`` holds them all. :func:`read_runs` gives the table, one
row a run (:func:`columns`); :func:`stored_ids` what ``--resume`` need not run again.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa  # type: ignore[import-untyped]
import pyarrow.parquet as pq  # type: ignore[import-untyped]
from numpy.typing import NDArray

from harness.bench.metrics import extra_metrics
from harness.core.atomic import write_atomic
from harness.core.polyline import simplify_polyline
from harness.sweep.runs import SweepError
from harness.sweep.suite import Suite

__all__ = [
    "MANIFEST",
    "VOLATILE",
    "check_folder",
    "columns",
    "history_of",
    "part_name",
    "path_of",
    "read_runs",
    "schema",
    "stored_history",
    "stored_ids",
    "stored_path",
    "write_all_runs",
    "write_manifest",
    "write_part",
    "write_text",
]

MANIFEST = "sweep.json"
#: 2: every run stores its tip path (``path_xy_cm``), which the report draws.
#: 3: every run stores its anytime history (``history_time_s``, ``history_length_cm``).
SWEEP_FORMAT = 3
#: How closely a stored path follows the planned one [cm]: far below a figure's pixel.
PATH_TOLERANCE_CM = 0.01
#: Paths of at most this many samples are stored whole.
PATH_WHOLE_UP_TO = 256
#: Most entries of a stored history: the first and last kept, the rest evenly thinned.
HISTORY_MAX_POINTS = 256

#: A column: its name, Arrow type and meaning (units in the name).
Column = tuple[str, pa.DataType, str]

#: The columns of every sweep; :func:`columns` adds the registered metrics after them.
_COLUMNS: tuple[Column, ...] = (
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
    (
        "path_xy_cm",
        pa.list_(pa.float32()),
        "the tip path's vertices x0, y0, x1, y1, ...: whole, or within PATH_TOLERANCE_CM of "
        "the planned path [cm]; empty without a path",
    ),
    (
        "history_time_s",
        pa.list_(pa.float64()),
        "an anytime planner's history: when its best path changed, on the clock of "
        "planning_time_s, from the budget's start [s]; empty for other planners and failed runs",
    ),
    (
        "history_length_cm",
        pa.list_(pa.float64()),
        "the tip length of its best path from that time on [cm], one per history_time_s",
    ),
    ("run_time_s", pa.float64(), "wall time of the whole run, checks and time law too [s]"),
    ("worker", pa.string(), "Dask worker address"),
    ("host", pa.string(), "host name"),
    ("machine", pa.string(), "platform, processor and core count"),
    ("versions", pa.string(), "software versions, JSON"),
    ("finished_utc", pa.string(), "when the run ended, ISO 8601"),
)


def columns() -> tuple[Column, ...]:
    """One row per run: column name, Arrow type, meaning (units in the name).

    Last come the registered metrics that are not fields of the run record
    (:func:`harness.bench.metrics.extra_metrics`), each under its name, float64 or int64 by
    its type, with its meaning.
    """
    added = tuple(
        (m.name, pa.int64() if m.dtype is int else pa.float64(), m.meaning) for m in extra_metrics()
    )
    return (*_COLUMNS, *added)


def schema() -> pa.Schema:
    """The Arrow schema of a sweep's rows: :func:`columns` without their meanings."""
    return pa.schema([(name, typ) for name, typ, _ in columns()])


#: Columns that depend on when and where a run ran, not on what it computed.
VOLATILE = (
    "planning_time_s",
    "history_time_s",
    "simplification_time_s",
    "run_time_s",
    "worker",
    "host",
    "machine",
    "versions",
    "finished_utc",
)


def stored_path(xy: NDArray[np.float64]) -> list[float]:
    """A tip path (N, 2) [cm] as its ``path_xy_cm`` cell, x and y interleaved, float32
    (4 nm at 100 cm): whole up to :data:`PATH_WHOLE_UP_TO` samples (a grid or sampling
    planner's vertices, nearly all of which a simplification would keep, at its cost), else
    the vertices that keep it within :data:`PATH_TOLERANCE_CM` (a curve's dense samples)."""
    xy = np.asarray(xy, dtype=float)
    kept = xy if len(xy) <= PATH_WHOLE_UP_TO else simplify_polyline(xy, PATH_TOLERANCE_CM)
    return kept.astype(np.float32).ravel().tolist()


def stored_history(
    history: Sequence[tuple[float, float]],
) -> tuple[list[float], list[float]]:
    """An anytime planner's history as its two cells, (``history_time_s`` [s],
    ``history_length_cm`` [cm]).

    Args:
        history: (time since the budget started [s], tip length of the best path [cm]) pairs,
            in time order, as a planner reports them (``PlanStats.history``).

    Returns:
        The times and lengths of the entries where the length changed (the first always):
        a step function equal to the planner's at every time. Past
        :data:`HISTORY_MAX_POINTS` entries, the first, the last and evenly spaced ones
        between them are kept (the same entries for the same history).
    """
    kept = [
        (float(t), float(v)) for i, (t, v) in enumerate(history) if i == 0 or v != history[i - 1][1]
    ]
    if len(kept) > HISTORY_MAX_POINTS:
        picks = np.unique(np.round(np.linspace(0, len(kept) - 1, HISTORY_MAX_POINTS)).astype(int))
        kept = [kept[i] for i in picks]
    return [t for t, _ in kept], [v for _, v in kept]


def history_of(row: Mapping[str, Any]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The stored history of a row: (times [s], best tip lengths [cm]), each shape (K,);
    both empty for a run without one."""
    times = np.asarray(row.get("history_time_s") or [], dtype=float)
    lengths = np.asarray(row.get("history_length_cm") or [], dtype=float)
    return times, lengths


def path_of(row: Mapping[str, Any]) -> NDArray[np.float64]:
    """The stored tip path of a row, shape (M, 2) [cm]; (0, 2) for a run without one."""
    return np.asarray(row.get("path_xy_cm") or [], dtype=float).reshape(-1, 2)


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` (UTF-8) whole or not at all."""
    return write_atomic(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def _manifest(suite: Suite) -> dict[str, Any]:
    return {
        "format": SWEEP_FORMAT,
        "suite": suite.name,
        "suite_file": str(suite.source),
        "suite_sha256": suite.digest,
        "scenarios": suite.total,
        "planners": sorted(suite.planners),
    }


def check_folder(out: Path, suite: Suite, resume: bool) -> None:
    """Refuse an ``--out`` folder that this sweep may not write into.

    Raises:
        SweepError: the folder holds something other than a sweep; it holds a sweep and
            ``resume`` is False; its manifest is unreadable or of another suite (naming both).
    """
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
    found = _read_manifest(out)
    if found.get("suite") != suite.name or found.get("suite_sha256") != suite.digest:
        raise SweepError(
            f"--resume: {out} holds a sweep of suite {found.get('suite')!r} "
            f"({found.get('suite_file')}, sha256 {str(found.get('suite_sha256'))[:12]}), not of "
            f"suite {suite.name!r} ({suite.source}, sha256 {suite.digest[:12]}); "
            "refusing to mix them"
        )


def write_manifest(out: Path, suite: Suite) -> None:
    """Create the sweep folder ``out`` with the suite's manifest; a folder that has one keeps it."""
    if not (out / MANIFEST).exists():
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / MANIFEST, json.dumps(_manifest(suite), indent=2) + "\n")


def _empty(typ: pa.DataType) -> Any:
    """What a column of type ``typ`` holds where a row has no value: NaN, 0, [], False or ""."""
    if pa.types.is_floating(typ):
        return math.nan
    if pa.types.is_integer(typ):
        return 0
    if pa.types.is_list(typ):
        return []
    return False if pa.types.is_boolean(typ) else ""


def _table(rows: Sequence[Mapping[str, Any]]) -> pa.Table:
    cols: dict[str, list[Any]] = {}
    for name, typ, _ in columns():
        empty = _empty(typ)
        cols[name] = [empty if row.get(name) is None else row[name] for row in rows]
    return pa.table(cols, schema=schema())


def part_name(stamp: str, batch: int) -> str:
    """The file name of the part holding batch ``batch`` of the driver run ``stamp``."""
    return f"part-{stamp}-{batch:06d}.parquet"


def write_part(runs_dir: Path, name: str, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Store ``rows`` as the part file ``runs_dir/name``, on disk before it appears.

    A column a row lacks is stored empty: NaN, 0, False or "" by its type.
    """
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


def _read_manifest(sweep_dir: Path) -> dict[str, Any]:
    """The manifest of a sweep folder of this format.

    Raises:
        SweepError: it is unreadable, or of another format (naming both).
    """
    mpath = sweep_dir / MANIFEST
    try:
        found: dict[str, Any] = json.loads(mpath.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise SweepError(f"{mpath}: unreadable sweep manifest ({e})") from None
    if found.get("format") != SWEEP_FORMAT:
        raise SweepError(
            f"{mpath}: format {found.get('format')!r}, and this planar2r reads and writes "
            f"format {SWEEP_FORMAT} (its runs store their paths and anytime histories); "
            f"remove {sweep_dir} or give "
            "another --out folder, and run the sweep again"
        )
    return found


def read_runs(sweep_dir: str | Path) -> pa.Table:
    """Every stored run of a sweep folder, sorted by ``run_id``; one row per run.

    Raises:
        SweepError: the folder holds no sweep, or one of another format.
    """
    runs_dir = Path(sweep_dir) / "runs"
    if not (Path(sweep_dir) / MANIFEST).is_file():
        raise SweepError(f"{sweep_dir}: holds no sweep (no {MANIFEST})")
    _read_manifest(Path(sweep_dir))
    parts = sorted(runs_dir.glob("part-*.parquet"))
    stored = schema()
    if not parts:
        return stored.empty_table()
    table = pa.concat_tables([pq.read_table(p, schema=stored) for p in parts])
    return table.sort_by("run_id")


def stored_ids(sweep_dir: Path) -> set[str]:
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


def write_all_runs(sweep_dir: Path) -> Path:
    """Store every run of the sweep in one file, ``runs.parquet``, as :func:`read_runs` gives
    them."""
    table = read_runs(sweep_dir)
    return write_atomic(sweep_dir / "runs.parquet", lambda tmp: pq.write_table(table, tmp))
