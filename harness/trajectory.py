"""From a checked path to a timed joint trajectory, and the trajectory file format.

Time law: time-optimal along the path (a discretised TOPP in the style of TOPP-RA). With s the
tip's arc length [cm] and x = (ds/dt)^2, each joint's speed is q'(s) ds/dt and its
acceleration q'(s) s'' + q''(s) x. A backward pass finds the largest x at every sample from
which the arm can still stop at the goal within the per-joint acceleration limits; a forward
pass from rest accelerates as hard as those limits and that bound allow. The arm starts and
stops at rest, and at any corner of the path. Between samples s'' is constant, so s(t) is
exact there; q(s) is a cubic spline through the path samples (one per smooth piece), and the
output samples it on a uniform time grid. Finally, where the finite differences of that grid
exceed a limit (by a few percent, between path samples), the whole motion is slowed by one
uniform factor until speeds and accelerations on the grid are within the limits.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from harness.errors import TrajectoryFileError
from harness.kinematics import Arm, forward_kinematics
from harness.npzfile import read_npz
from harness.workspace import write_npz_atomic

if TYPE_CHECKING:
    from harness.scenario import Scenario

__all__ = [
    "TRAJECTORY_FORMAT",
    "TRAJECTORY_VERSION",
    "Trajectory",
    "load_trajectory",
    "time_parameterise",
    "trajectory_scenario",
]

FloatArray = NDArray[np.float64]
TRAJECTORY_FORMAT = "planar2r-trajectory"
TRAJECTORY_VERSION = 1
DEFAULT_DT_S = 0.01
_EPS = 1e-12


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
        meta.setdefault("units", {"time_s": "s", "q_rad": "rad", "xy_cm": "cm"})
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


CORNER_DEG = 2.0


def _corners(xy: FloatArray) -> NDArray[np.intp]:
    """Interior samples where the path turns by more than CORNER_DEG: tangent jumps."""
    d = np.diff(xy, axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    turn = np.abs(np.diff(heading))
    sharp = np.flatnonzero(turn > math.radians(CORNER_DEG))
    # A corner between two samples shows at both: keep the sharper of each adjacent run.
    keep = [i for i in sharp if not (i - 1 in sharp and turn[i - 1] >= turn[i])]
    keep = [i for i in keep if not (i + 1 in sharp and turn[i + 1] > turn[i])]
    return np.asarray(keep, dtype=np.intp) + 1


def _split_rest_to_rest(
    q: FloatArray, xy: FloatArray, corners: NDArray[np.intp]
) -> tuple[FloatArray, FloatArray]:
    """Insert the midpoint of every segment that starts and ends at rest.

    The arm is at rest at the start, the end and every corner; a segment between two of them
    (a coarsely sampled path, a polyline with short legs) needs a sample inside it where it
    can move, or it could not be timed at all. The midpoint is joint-linear and on the chord,
    so the path itself does not change.
    """
    rest = np.zeros(q.shape[0], dtype=bool)
    rest[[0, -1]] = True
    rest[corners] = True
    both = np.flatnonzero(rest[:-1] & rest[1:])
    if both.size == 0:
        return q, xy
    q_mid = 0.5 * (q[both] + q[both + 1])
    xy_mid = 0.5 * (xy[both] + xy[both + 1])
    return np.insert(q, both + 1, q_mid, axis=0), np.insert(xy, both + 1, xy_mid, axis=0)


class _PiecewiseSpline:
    """q(s) as C2 cubic splines between corners, C0 across them.

    A single spline through a corner would ring; one per smooth piece keeps the output on
    the path and lets the time law stop exactly at the corner.
    """

    def __init__(self, s: FloatArray, q: FloatArray, corners: NDArray[np.intp]) -> None:
        self.s = s
        self.bounds = np.concatenate([[0], corners, [s.size - 1]]).astype(int)
        self.pieces = [
            CubicSpline(s[a : b + 1], q[a : b + 1], axis=0)
            for a, b in zip(self.bounds[:-1], self.bounds[1:], strict=True)
        ]

    def derivatives(self) -> tuple[FloatArray, FloatArray]:
        """q'(s) and q''(s) at every sample; at a corner, those of the piece that starts there."""
        dq = np.empty((self.s.size, 2))
        ddq = np.empty((self.s.size, 2))
        for piece, a, b in zip(self.pieces, self.bounds[:-1], self.bounds[1:], strict=True):
            dq[a : b + 1] = piece(self.s[a : b + 1], 1)
            ddq[a : b + 1] = piece(self.s[a : b + 1], 2)
        for piece, a in zip(self.pieces[1:], self.bounds[1:-1], strict=True):
            dq[a], ddq[a] = piece(self.s[a], 1), piece(self.s[a], 2)
        return dq, ddq

    def __call__(self, s_query: FloatArray) -> FloatArray:
        idx = np.clip(
            np.searchsorted(self.s[self.bounds[1:-1]], s_query, side="right"),
            0,
            len(self.pieces) - 1,
        )
        out = np.empty((s_query.size, 2))
        for k, piece in enumerate(self.pieces):
            mask = idx == k
            if np.any(mask):
                out[mask] = piece(s_query[mask])
        return out


def _max_x(dq: FloatArray, ddq: FloatArray, v_max: FloatArray, a_max: FloatArray) -> FloatArray:
    """Largest x = (ds/dt)^2 at each sample allowed by speed and by feasible accelerations."""
    n = dq.shape[0]
    bound = np.full(n, np.inf)
    mag = np.abs(dq)
    moving = mag > _EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.minimum(bound, np.where(moving, (v_max / mag) ** 2, np.inf).min(axis=1))
        # A joint whose q' is ~0 still needs |q'' x| <= a_max.
        still = np.where(~moving & (np.abs(ddq) > _EPS), a_max / np.abs(ddq), np.inf)
        bound = np.minimum(bound, still.min(axis=1))
        # Each joint allows s'' in [L_j(x), U_j(x)]; they must overlap: L_j(x) <= U_k(x).
        for j in range(2):
            for k in range(2):
                if j == k:
                    continue
                both = moving[:, j] & moving[:, k]
                c = ddq[:, k] / np.where(both, dq[:, k], 1) - ddq[:, j] / np.where(
                    both, dq[:, j], 1
                )
                rhs = a_max[k] / np.where(both, mag[:, k], 1) + a_max[j] / np.where(
                    both, mag[:, j], 1
                )
                bound = np.minimum(bound, np.where(both & (c > _EPS), rhs / c, np.inf))
    return bound


def _max_path_accel(x: float, dq: FloatArray, ddq: FloatArray, a_max: FloatArray) -> float:
    """Largest s'' [cm/s^2] that keeps every joint inside its acceleration limit at x."""
    hi = math.inf
    for j in range(2):
        a = float(dq[j])
        if abs(a) > _EPS:
            hi = min(hi, (-float(ddq[j]) * x + float(a_max[j]) * math.copysign(1.0, a)) / a)
    return hi


def time_parameterise(
    arm: Arm, q: FloatArray, xy: FloatArray, *, dt: float = DEFAULT_DT_S
) -> tuple[FloatArray, FloatArray]:
    """Time-optimal timing of a path under the arm's per-joint speed and acceleration limits.

    Args:
        arm: supplies ``max_velocity`` [rad/s] and ``max_acceleration`` [rad/s^2].
        q: joint angles along the path, shape (N, 2) [rad].
        xy: tip positions along the path, shape (N, 2) [cm]; their arc length is the path
            coordinate.
        dt: the output time step [s]; the grid is shortened so it ends exactly at the end.

    Returns:
        (time_s, q_rad): uniform times from 0 to the motion time, shape (K,) [s], and the
        joint angles at those times, shape (K, 2) [rad].

    Raises:
        ValueError: ``dt`` is not positive, or the path has fewer than 3 samples or repeats
            a point.
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a positive time in s (got {dt!r})")
    q = np.asarray(q, dtype=float)
    xy = np.asarray(xy, dtype=float)
    if q.shape[0] < 3:
        raise ValueError(f"a path needs at least 3 samples to be timed (got {q.shape[0]})")
    ds = np.hypot(*np.diff(xy, axis=0).T)
    if np.any(ds <= 0.0):
        raise ValueError(f"the path repeats a point at sample {int(np.argmax(ds <= 0.0)) + 1}")
    q, xy = _split_rest_to_rest(q, xy, _corners(xy))
    ds = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    corners = _corners(xy)
    q_of_s = _PiecewiseSpline(s, q, corners)
    dq, ddq = q_of_s.derivatives()
    v_max = np.asarray(arm.max_velocity)
    a_max = np.asarray(arm.max_acceleration)
    x_max = _max_x(dq, ddq, v_max, a_max)
    x_max[corners] = 0.0  # a corner of the path can only be passed at rest
    n = s.size

    # Backward pass: K[i] is the largest x from which the arm can still reach rest at the end.
    reach = np.empty(n)
    reach[-1] = 0.0
    for i in range(n - 2, -1, -1):
        bound = x_max[i]
        h = 2.0 * ds[i]
        for j in range(2):
            a = dq[i, j]
            if abs(a) <= _EPS:
                continue
            # x + h * L_j(x) <= K[i+1] with L_j(x) = -b x / a - a_max / |a|.
            coef = 1.0 - h * ddq[i, j] / a
            rhs = reach[i + 1] + h * a_max[j] / abs(a)
            if coef > _EPS:
                bound = min(bound, rhs / coef)
        reach[i] = max(bound, 0.0)

    # Forward pass from rest, as fast as the limits and the backward bound allow.
    x = np.empty(n)
    x[0] = 0.0
    for i in range(n - 1):
        hi = _max_path_accel(x[i], dq[i], ddq[i], a_max)
        x[i + 1] = max(min(reach[i + 1], x[i] + 2.0 * ds[i] * hi), 0.0)
    x[-1] = 0.0

    sdot = np.sqrt(x)
    both_rest = sdot[:-1] + sdot[1:] <= _EPS
    if np.any(both_rest):
        i = int(np.argmax(both_rest))
        raise ValueError(f"the path has corners at both ends of segment {i}; it cannot be timed")
    seg_t = 2.0 * ds / (sdot[:-1] + sdot[1:])

    # The limits hold at the samples of the path; between them the grid can exceed them by a
    # few percent. Slowing the whole motion uniformly by a factor lam scales speeds by 1/lam
    # and accelerations by 1/lam^2, which restores them on the output grid.
    lam = 1.0
    for _ in range(4):
        t, q_t = _resample(s, x / lam**2, seg_t * lam, q_of_s, q, dt)
        h = t[1] - t[0]
        v_ratio = (np.abs(np.diff(q_t, axis=0)) / h / v_max).max()
        a_ratio = (np.abs(np.diff(q_t, 2, axis=0)) / h**2 / a_max).max() if t.size > 2 else 0.0
        worst = max(v_ratio, math.sqrt(a_ratio))
        if worst <= 1.0:
            break
        lam *= worst * 1.001
    # The spline through the samples can overshoot a joint limit that the path touches (a
    # reference path along the shoulder's limit): the motion stays inside the limits, and
    # the motion certificate checks the clearance of what is written.
    q_lo = np.array([arm.shoulder_limits[0], arm.elbow_limits[0]])
    q_hi = np.array([arm.shoulder_limits[1], arm.elbow_limits[1]])
    return t, np.clip(q_t, q_lo, q_hi)


def _resample(
    s: FloatArray,
    x: FloatArray,
    seg_t: FloatArray,
    q_of_s: _PiecewiseSpline,
    q: FloatArray,
    dt: float,
) -> tuple[FloatArray, FloatArray]:
    """Sample the timed path on a uniform grid from 0 to its end."""
    n = s.size
    ds = np.diff(s)
    sdot = np.sqrt(x)
    t_knots = np.concatenate([[0.0], np.cumsum(seg_t)])
    total = float(t_knots[-1])
    k = max(math.ceil(total / dt - 1e-9), 1) + 1
    t = np.linspace(0.0, total, k)
    # Inside a segment s'' is constant: s = s_i + v_i tau + (v_{i+1}^2 - v_i^2) tau^2 / (4 ds).
    seg = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, n - 2)
    tau = np.minimum(t - t_knots[seg], seg_t[seg])
    acc = (x[seg + 1] - x[seg]) / (2.0 * ds[seg])
    s_t = np.clip(s[seg] + sdot[seg] * tau + 0.5 * acc * tau * tau, s[seg], s[seg + 1])
    s_t[-1] = s[-1]
    q_t = q_of_s(s_t)
    q_t[[0, -1]] = q[[0, -1]]
    return t, q_t


def trajectory_from_path(
    arm: Arm,
    q: FloatArray,
    xy: FloatArray,
    meta: dict[str, Any],
    *,
    scenario_file: Path | None = None,
    dt: float = DEFAULT_DT_S,
) -> Trajectory:
    """Time a checked path (see :func:`time_parameterise`) into a :class:`Trajectory`."""
    t, q_t = time_parameterise(arm, q, xy, dt=dt)
    _, tip = forward_kinematics(arm, q_t)
    meta = {**meta, "dt_s": float(t[1] - t[0]), "time_law": "time-optimal (TOPP), rest to rest"}
    return Trajectory(time_s=t, q_rad=q_t, xy_cm=tip, meta=meta, scenario_file=scenario_file)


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
    from harness.errors import ScenarioError
    from harness.scenario import load_scenario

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
