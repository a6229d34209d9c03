"""Workspace analysis: each point of a grid classified as acceptable or forbidden, and why.

This is the first half of the paper's Figures 6 and 7 and its Figure 8: a point is acceptable
when the arm's configured IK branch reaches it inside the joint limits and neither link then
touches an obstacle (the margin rule of :mod:`harness.core.collision` with margin 0: a
clearance of exactly 0 is a collision).
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, NoReturn

import numpy as np
from numpy.typing import NDArray

from harness.core.atomic import write_atomic
from harness.core.collision import clearance, keeps_margin
from harness.core.errors import WorkspaceFileError
from harness.core.kinematics import inverse_kinematics
from harness.core.npzfile import read_npz

if TYPE_CHECKING:
    from harness.core.scenario import Scenario

__all__ = [
    "Classification",
    "PointClass",
    "WorkspaceMap",
    "analyse_workspace",
    "classify_points",
    "load_workspace",
]

FloatArray = NDArray[np.float64]
WORKSPACE_FORMAT = 1
#: Most grid points one analysis covers (a 0.05 cm grid over the paper's 100 x 50 cm).
MAX_GRID_POINTS = 2_100_000


class PointClass(IntEnum):
    """Why a workspace point is acceptable or forbidden; checked in this order."""

    ACCEPTABLE = 0
    OUT_OF_REACH = 1  # R > l1 + l2: the outer forbidden zone
    INNER_ZONE = 2  # R < |l1 - l2|: the geometric inner hole
    JOINT_LIMITS = 3  # reachable, but the IK pose breaks a joint limit
    COLLISION = 4  # a link touches an obstacle

    def describe(self, obstacle: int = -1) -> str:
        """A short human phrase; ``obstacle`` is the 0-based index of the obstacle hit."""
        if self is PointClass.COLLISION and obstacle >= 0:
            return f"the arm touches obstacle {obstacle + 1}"
        return {
            PointClass.ACCEPTABLE: "acceptable",
            PointClass.OUT_OF_REACH: "beyond the arm's reach",
            PointClass.INNER_ZONE: "inside the inner zone",
            PointClass.JOINT_LIMITS: "outside the joint limits",
            PointClass.COLLISION: "the arm touches an obstacle",
        }[self]


class Classification(NamedTuple):
    """What :func:`classify_points` finds at each of N tip positions.

    Attributes:
        classes: the :class:`PointClass` of each point, shape (N,).
        obstacle: 0-based index of the obstacle with the smallest clearance, -1 where the
            pose does not exist, breaks a limit, or there are no obstacles, shape (N,).
        q: joint angles on the arm's IK branch, NaN where the pose does not exist, shape
            (N, 2) [rad].
        clearance: clearance of the arm to each obstacle, NaN where the pose does not exist or
            breaks a limit, shape (N, M) [cm].
    """

    classes: NDArray[np.uint8]
    obstacle: NDArray[np.int16]
    q: FloatArray
    clearance: FloatArray

    @property
    def min_clearance(self) -> FloatArray:
        """Smallest clearance over the obstacles, shape (N,) [cm]; inf without obstacles."""
        if self.clearance.shape[1] == 0:
            return np.where(np.isnan(self.q[:, 0]), np.nan, np.inf)
        return np.min(self.clearance, axis=1)


def classify_points(scenario: Scenario, xy: FloatArray) -> Classification:
    """Classify tip positions and measure the arm's clearance there.

    Args:
        scenario: the arm and obstacles.
        xy: tip positions, shape (N, 2) [cm].

    Returns:
        The classes, nearest obstacles, joint angles and clearances of the points.
    """
    xy = np.asarray(xy, dtype=float)
    arm = scenario.arm
    n, m = xy.shape[0], len(scenario.obstacles)
    r = np.hypot(xy[:, 0], xy[:, 1])
    classes = np.zeros(n, dtype=np.uint8)
    obstacle = np.full(n, -1, dtype=np.int16)
    q_all = np.full((n, 2), np.nan)
    clear = np.full((n, m), np.nan)

    # A tolerance of 1e-9 cm keeps points exactly on the rim reachable.
    classes[r > arm.reach + 1e-9] = PointClass.OUT_OF_REACH
    classes[r < arm.inner_radius - 1e-9] = PointClass.INNER_ZONE
    live = np.flatnonzero(classes == PointClass.ACCEPTABLE)
    q = inverse_kinematics(arm, xy[live], check=False)
    in_limits = arm.within_limits(q)
    classes[live[~in_limits]] = PointClass.JOINT_LIMITS
    q_all[live] = q
    live, q = live[in_limits], q[in_limits]
    if m and live.size:
        c = clearance(arm, scenario.obstacles, q)
        worst = np.argmin(c, axis=1)
        obstacle[live] = worst
        clear[live] = c
        free = keeps_margin(c[np.arange(live.size), worst], 0.0)
        classes[live[~free]] = PointClass.COLLISION
    return Classification(classes, obstacle, q_all, clear)


@dataclass(frozen=True)
class WorkspaceMap:
    """A classified grid over the workspace (the paper's Figure 8).

    Attributes:
        scenario: name of the scenario analysed.
        resolution_cm: grid spacing [cm].
        x: grid abscissae, shape (nx,) [cm].
        y: grid ordinates, shape (ny,) [cm].
        classes: :class:`PointClass` per point, shape (ny, nx).
        obstacle: index of the nearest obstacle where collision was checked, else -1,
            shape (ny, nx).
    """

    scenario: str
    resolution_cm: float
    x: FloatArray
    y: FloatArray
    classes: NDArray[np.uint8]
    obstacle: NDArray[np.int16]

    def counts(self) -> dict[str, int]:
        """Number of grid points per class, by lower-case class name."""
        return {c.name.lower(): int(np.count_nonzero(self.classes == c)) for c in PointClass}

    def collisions_by_obstacle(self, n_obstacles: int) -> list[int]:
        """Number of grid points forbidden by each obstacle (1-based order of the file)."""
        hit = self.obstacle[self.classes == PointClass.COLLISION]
        return [int(np.count_nonzero(hit == j)) for j in range(n_obstacles)]

    def save(self, path: str | Path) -> Path:
        """Write the map to ``path`` (.npz) through a temporary file and a rename."""
        path = Path(path)
        meta = {
            "format": "planar2r-workspace",
            "format_version": WORKSPACE_FORMAT,
            "scenario": self.scenario,
            "resolution_cm": self.resolution_cm,
            "classes": {c.name.lower(): int(c) for c in PointClass},
        }
        write_npz_atomic(
            path,
            meta_json=np.array(json.dumps(meta)),
            x_cm=self.x,
            y_cm=self.y,
            classes=self.classes,
            obstacle=self.obstacle,
        )
        return path


def write_npz_atomic(path: Path, **arrays: NDArray[np.generic]) -> None:
    """Save arrays to a compressed .npz at ``path``, never leaving a half-written file there.

    Unlike ``np.savez_compressed``, the zip entries carry a fixed date, so the same arrays
    always give the same bytes and a re-run leaves committed results unchanged.
    """

    def write(tmp: str) -> None:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for name, array in arrays.items():
                info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                with zf.open(info, "w", force_zip64=True) as fh:
                    np.lib.format.write_array(fh, np.asanyarray(array), allow_pickle=False)

    write_atomic(path, write)


def load_workspace(path: str | Path) -> WorkspaceMap:
    """Read a map written by :meth:`WorkspaceMap.save`, checking headers before data.

    Raises:
        WorkspaceFileError: naming the file and the field: not an npz, not a workspace map,
            another format version, missing arrays, inconsistent shapes or values.
    """
    path = Path(path)

    def fail(field: str, message: str) -> NoReturn:
        raise WorkspaceFileError(path, field, message)

    cells = MAX_GRID_POINTS
    arrays = read_npz(
        path,
        fail,
        max_bytes={"x_cm": 8 * cells, "y_cm": 8 * cells, "classes": cells, "obstacle": 2 * cells},
    )
    for name in ("meta_json", "x_cm", "y_cm", "classes", "obstacle"):
        if name not in arrays:
            fail(name, "missing array")
    raw = arrays["meta_json"]
    if raw.shape != () or raw.dtype.kind != "U" or len(str(raw.item())) > 65536:
        fail("meta_json", "must be one short JSON string")
    try:
        meta = json.loads(str(raw.item()))
    except (json.JSONDecodeError, RecursionError) as e:
        fail("meta_json", f"not valid JSON ({e})")
    if not isinstance(meta, dict) or meta.get("format") != "planar2r-workspace":
        fail("meta_json.format", "not a planar2r workspace map")
    version = meta.get("format_version")
    if type(version) is not int or version != WORKSPACE_FORMAT:
        fail("meta_json.format_version", f"must be {WORKSPACE_FORMAT}; is {version!r}")
    resolution: Any = meta.get("resolution_cm")
    if type(resolution) not in (int, float) or not 0.0 < resolution < math.inf:
        fail("meta_json.resolution_cm", f"must be a positive length [cm]; is {resolution!r}")
    scenario_name: Any = meta.get("scenario")
    if not isinstance(scenario_name, str):
        fail("meta_json.scenario", f"must be a string; is {scenario_name!r}")
    x, y, classes, obstacle = (arrays[k] for k in ("x_cm", "y_cm", "classes", "obstacle"))
    for key, arr in (("x_cm", x), ("y_cm", y)):
        if arr.ndim != 1 or arr.dtype.kind != "f" or not np.all(np.isfinite(arr)):
            fail(key, f"must be a finite float vector; is {arr.dtype} {arr.shape}")
        if np.any(np.diff(arr) <= 0.0):
            fail(key, "must increase strictly")
    for key, arr, kind in (("classes", classes, np.uint8), ("obstacle", obstacle, np.int16)):
        if arr.shape != (y.size, x.size) or arr.dtype != kind:
            fail(
                key,
                f"must be {np.dtype(kind)} of shape ({y.size}, {x.size}); "
                f"is {arr.dtype} {arr.shape}",
            )
    if classes.size and int(classes.max()) > max(PointClass):
        fail("classes", f"holds {int(classes.max())}, which is no point class")
    return WorkspaceMap(
        scenario=scenario_name,
        resolution_cm=float(resolution),
        x=np.array(x, dtype=np.float64),
        y=np.array(y, dtype=np.float64),
        classes=np.array(classes, dtype=np.uint8),
        obstacle=np.array(obstacle, dtype=np.int16),
    )


def analyse_workspace(scenario: Scenario, *, resolution: float = 0.5) -> WorkspaceMap:
    """Classify every point of a grid over the scenario's workspace.

    Args:
        scenario: the scenario.
        resolution: grid spacing [cm]; 0.1 (1 mm) gives about 500,000 points for the paper's
            100 x 50 cm workspace.

    Returns:
        The classified map; the grid includes both bounds when they fall on the spacing.

    Raises:
        ValueError: ``resolution`` is not a positive finite number.
    """
    if not (math.isfinite(resolution) and resolution > 0.0):
        raise ValueError(f"resolution must be a positive length in cm (got {resolution!r})")
    (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    points = ((x1 - x0) / resolution + 1.0) * ((y1 - y0) / resolution + 1.0)
    if points > MAX_GRID_POINTS:
        finest = math.sqrt((x1 - x0) * (y1 - y0) / MAX_GRID_POINTS)
        raise ValueError(
            f"resolution {resolution:g} cm gives {points:,.0f} grid points over the workspace; "
            f"at most {MAX_GRID_POINTS:,} are analysed (about {finest:.3g} cm or coarser)"
        )
    nx = math.floor((x1 - x0) / resolution + 1e-9) + 1
    ny = math.floor((y1 - y0) / resolution + 1e-9) + 1
    x = np.asarray(x0 + resolution * np.arange(nx), dtype=np.float64)
    y = np.asarray(y0 + resolution * np.arange(ny), dtype=np.float64)
    gx, gy = np.meshgrid(x, y)
    found = classify_points(scenario, np.stack([gx.ravel(), gy.ravel()], axis=1))
    return WorkspaceMap(
        scenario=scenario.name,
        resolution_cm=float(resolution),
        x=x,
        y=y,
        classes=found.classes.reshape(ny, nx),
        obstacle=found.obstacle.reshape(ny, nx),
    )
