"""The trajectory file: a timed joint trajectory, saved and read back as a checked .npz.

The time law that makes one from a path is :mod:`harness.core.timelaw`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from harness.core.errors import TrajectoryFileError
from harness.core.npzfile import read_npz
from harness.core.workspace import write_npz_atomic

if TYPE_CHECKING:
    from harness.core.scenario import Scenario

__all__ = [
    "TRAJECTORY_FORMAT",
    "TRAJECTORY_VERSION",
    "UNITS",
    "Trajectory",
    "load_trajectory",
    "trajectory_scenario",
]

FloatArray = NDArray[np.float64]
TRAJECTORY_FORMAT = "planar2r-trajectory"
TRAJECTORY_VERSION = 1
#: The unit of each array of a trajectory file, as its ``meta_json.units`` records them.
UNITS = {"time_s": "s", "q_rad": "rad", "xy_cm": "cm"}


@dataclass(frozen=True)
class Trajectory:
    """A timed joint trajectory on a uniform time grid.

    Attributes:
        time_s: sample times from 0, uniformly spaced, shape (N,) [s].
        q_rad: joint angles (theta1, theta2), shape (N, 2) [rad].
        xy_cm: tip positions, forward kinematics of ``q_rad``, shape (N, 2) [cm].
        meta: what a replay needs to know: scenario, planner, inputs, units, limits.
        scenario_file: the scenario file it was planned from; saved relative to the .npz.
    """

    time_s: FloatArray
    q_rad: FloatArray
    xy_cm: FloatArray
    meta: dict[str, Any] = field(default_factory=dict)
    scenario_file: Path | None = None

    @property
    def duration_s(self) -> float:
        """Motion time from rest to rest [s]."""
        return float(self.time_s[-1])

    def save(self, path: str | Path) -> Path:
        """Write the trajectory to ``path`` (.npz) through a temporary file and a rename."""
        path = Path(path)
        meta = dict(self.meta)
        meta.setdefault("units", dict(UNITS))
        if self.scenario_file is not None:
            meta["scenario_file"] = os.path.relpath(
                self.scenario_file.resolve(), path.parent.resolve()
            ).replace(os.sep, "/")
        write_npz_atomic(
            path,
            format=np.array(TRAJECTORY_FORMAT),
            format_version=np.array(TRAJECTORY_VERSION),
            time_s=self.time_s,
            q_rad=self.q_rad,
            xy_cm=self.xy_cm,
            meta_json=np.array(json.dumps(meta, sort_keys=True)),
        )
        return path


_REQUIRED = ("format", "format_version", "time_s", "q_rad", "xy_cm", "meta_json")
#: Most samples a trajectory file may hold: 10 hours at the default 10 ms step.
MAX_SAMPLES = 3_600_000
#: Largest ``meta_json`` accepted [bytes] and its deepest nesting.
MAX_META_BYTES = 1024 * 1024
MAX_META_DEPTH = 32


def _json_depth(value: Any) -> int:
    """Nesting depth of parsed JSON, without recursion."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, depth = stack.pop()
        deepest = max(deepest, depth)
        if isinstance(item, dict):
            stack.extend((v, depth + 1) for v in item.values())
        elif isinstance(item, list):
            stack.extend((v, depth + 1) for v in item)
    return deepest


def _nesting_upper_bound(text: str) -> int:
    """Largest bracket depth of JSON text, counted before parsing (strings may overcount)."""
    depth = deepest = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def _scalar_text(path: Path, name: str, arr: NDArray[np.generic]) -> str:
    if arr.shape != () or arr.dtype.kind not in "US":
        raise TrajectoryFileError(
            path, name, f"must be a single string; is {arr.dtype} {arr.shape}"
        )
    value = arr.item()
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else str(value)


def load_trajectory(path: str | Path) -> Trajectory:
    """Read a trajectory file written by :meth:`Trajectory.save`, checking everything.

    Array headers are checked before any data is read, so a file that declares a huge shape
    is refused without allocating it.

    Raises:
        TrajectoryFileError: naming the file and the field: not an npz, not ours, another
            format version, missing arrays, wrong shapes or sizes, NaN or infinite values,
            times that do not increase, or metadata that is not a small JSON object.
    """
    path = Path(path)

    def fail(field: str, message: str) -> NoReturn:
        raise TrajectoryFileError(path, field, message)

    sample_bytes = 8 * MAX_SAMPLES
    arrays = read_npz(
        path,
        fail,
        max_bytes={
            "format": 4 * 64,
            "format_version": 16,
            "time_s": sample_bytes,
            "q_rad": 2 * sample_bytes,
            "xy_cm": 2 * sample_bytes,
            "meta_json": 4 * MAX_META_BYTES,
        },
    )
    if "format" not in arrays:
        fail("format", f"not a planar2r trajectory (expected {TRAJECTORY_FORMAT!r}, no entry)")
    fmt = _scalar_text(path, "format", arrays["format"])
    if fmt != TRAJECTORY_FORMAT:
        fail("format", f"not a planar2r trajectory (expected {TRAJECTORY_FORMAT!r}, got {fmt!r})")
    missing = [k for k in _REQUIRED if k not in arrays]
    if missing:
        fail(missing[0], "missing array")
    version = arrays["format_version"]
    if version.shape != () or version.dtype.kind not in "iu":
        fail(
            "format_version",
            f"must be a whole number, {TRAJECTORY_VERSION} for this planar2r; is "
            f"{version.dtype} of shape {version.shape} ({version.tolist()})",
        )
    if int(version) != TRAJECTORY_VERSION:
        fail(
            "format_version",
            f"format version {int(version)} is not the one this planar2r reads "
            f"({TRAJECTORY_VERSION})",
        )
    t, q, xy = arrays["time_s"], arrays["q_rad"], arrays["xy_cm"]
    if t.ndim != 1 or t.size < 2:
        fail("time_s", f"must have shape (N,), N >= 2; has {t.shape}")
    for name, arr in (("q_rad", q), ("xy_cm", xy)):
        if arr.shape != (t.size, 2):
            fail(name, f"must have shape ({t.size}, 2); has {arr.shape}")
    for name, arr in (("time_s", t), ("q_rad", q), ("xy_cm", xy)):
        if arr.dtype.kind != "f":
            fail(name, f"must hold floats; holds {arr.dtype}")
        bad = ~np.isfinite(arr)
        if np.any(bad):
            fail(name, f"sample {int(np.argwhere(bad)[0][0])} is NaN or infinite")
    t, q, xy = (np.array(a, dtype=np.float64) for a in (t, q, xy))
    if t[0] != 0.0 or np.any(np.diff(t) <= 0.0):
        fail("time_s", "must start at 0 and increase strictly")
    text = _scalar_text(path, "meta_json", arrays["meta_json"])
    if len(text.encode("utf-8", "replace")) > MAX_META_BYTES:
        fail("meta_json", f"is longer than {MAX_META_BYTES:,} bytes")
    if _nesting_upper_bound(text) > 4 * MAX_META_DEPTH:
        fail("meta_json", f"is nested deeper than {MAX_META_DEPTH} levels")
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as e:
        fail("meta_json", f"not valid JSON ({e.msg} at character {e.pos})")
    except RecursionError:
        fail("meta_json", f"is nested deeper than {MAX_META_DEPTH} levels")
    if not isinstance(meta, dict):
        fail("meta_json", "must be a JSON object")
    if _json_depth(meta) > MAX_META_DEPTH:
        fail("meta_json", f"is nested deeper than {MAX_META_DEPTH} levels")
    rel = meta.get("scenario_file")
    if rel is not None and not isinstance(rel, str):
        fail("meta_json.scenario_file", f"must be a path string; is {type(rel).__name__}")
    digest = meta.get("scenario_sha256")
    if digest is not None and not isinstance(digest, str):
        fail("meta_json.scenario_sha256", f"must be a hex string; is {type(digest).__name__}")
    try:
        source = (path.parent / rel).resolve() if rel else None
    except (OSError, ValueError) as e:
        fail("meta_json.scenario_file", f"is not a usable path ({e})")
    return Trajectory(time_s=t, q_rad=q, xy_cm=xy, meta=meta, scenario_file=source)


def trajectory_scenario(path: str | Path, trajectory: Trajectory) -> Scenario:
    """Load the scenario a trajectory file was planned from, and check it is unchanged.

    Raises:
        TrajectoryFileError: naming the .npz and ``meta_json.scenario_file`` when the file is
            not named, missing or invalid (with the scenario's own error), or
            ``meta_json.scenario_sha256`` when the scenario changed since planning.
    """
    from harness.core.errors import ScenarioError
    from harness.core.scenario_file import load_scenario

    path = Path(path)
    field = "meta_json.scenario_file"
    source = trajectory.scenario_file
    if source is None:
        raise TrajectoryFileError(path, field, "names no scenario file")
    if not source.is_file():
        raise TrajectoryFileError(path, field, f"the scenario file {source} does not exist")
    try:
        scenario = load_scenario(source)
    except ScenarioError as e:
        raise TrajectoryFileError(path, field, f"the scenario it names is invalid: {e}") from None
    recorded = trajectory.meta.get("scenario_sha256")
    if recorded and recorded != scenario.digest:
        raise TrajectoryFileError(
            path,
            "meta_json.scenario_sha256",
            f"{source} has changed since this trajectory was planned; plan it again",
        )
    return scenario
