"""Pulling a free polyline taut inside the free region, with exact clearance tests only.

Two steps. :func:`string_pull` keeps only the vertices a straight segment cannot skip. Then
:func:`tighten` repeats, around each remaining corner, the exact local answer: between the
corner's two neighbours A and B the shortest free path on the corner's side of the chord AB
is the upper convex hull of the forbidden region's profile over AB (its height above the
chord, found by bisection on the exact free test at many points of the chord). Corners are
updated alternately (odd, then even), so each hull sees fixed neighbours, until the length
stops falling. No grid is involved, so the result does not depend on the grid that found
the first path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from planners.grid._freespace import FreeSpace, polyline_length

__all__ = ["TautSettings", "string_pull", "tighten"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TautSettings:
    """Resolutions of the exact refinement.

    Attributes:
        check_step_cm: spacing of the samples that test a segment [cm].
        profile_step_cm: spacing of the profile samples along a chord [cm].
        levels: heights tested at once along each profile normal before bisecting.
        bisections: bisection steps per profile sample (height resolution: the corner's
            height / (levels * 2**bisections)).
        lift_cm: each hull vertex is raised this far above the profile (not above the
            polyline it replaces), so that the chords between profile samples clear a
            boundary curved down to a radius of profile_step_cm**2 / (8 lift_cm) [cm].
        tolerance_cm: stop once a sweep shortens the path by less than this [cm].
        max_sweeps: stop after this many sweeps in any case.
    """

    check_step_cm: float = 0.05
    profile_step_cm: float = 0.1
    levels: int = 4
    bisections: int = 10
    lift_cm: float = 1e-3
    tolerance_cm: float = 1e-4
    max_sweeps: int = 40


def string_pull(
    space: FreeSpace, xy: FloatArray, step_cm: float, batch: int = 16, coarse: float = 4.0
) -> FloatArray:
    """Drop every vertex that a free straight segment can skip (greedy, from the start).

    Candidate segments are screened at ``coarse`` times the step; the one kept is then
    tested at ``step_cm`` (and, should it fail there, the next shorter one is tried).

    Args:
        space: the free region.
        xy: a free polyline, shape (N, 2) [cm].
        step_cm: sample spacing of the segment test that decides [cm].
        batch: candidate segments screened per call.
        coarse: how much coarser the screening is.

    Returns:
        The kept vertices, shape (M, 2), M <= N, first and last included.
    """
    n = len(xy)
    kept = [0]
    anchor = 0
    while anchor < n - 1:
        reach = anchor + 1
        k = anchor + 2
        while k < n:
            cand = np.arange(k, min(k + batch, n))
            ends = np.repeat(xy[anchor][None], cand.size, 0)
            ok = space.segments_free(ends, xy[cand], coarse * step_cm)
            stop = cand.size if ok.all() else int(np.argmin(ok))
            if stop:
                reach = int(cand[stop - 1])
            if stop < cand.size:
                break
            k = int(cand[-1]) + 1
        while (
            reach > anchor + 1
            and not space.segments_free(xy[anchor][None], xy[reach][None], step_cm)[0]
        ):
            reach -= 1
        kept.append(reach)
        anchor = reach
    return np.asarray(xy[kept], dtype=float)


@numba.njit(cache=True)
def _upper_hull_kernel(t: FloatArray, h: FloatArray) -> NDArray[np.int64]:
    hull = np.empty(t.size, dtype=np.int64)
    m = 0
    for k in range(t.size):
        while m >= 2:
            a, b = hull[m - 2], hull[m - 1]
            cross = (t[b] - t[a]) * (h[k] - h[a]) - (h[b] - h[a]) * (t[k] - t[a])
            if cross >= 0.0:
                m -= 1
            else:
                break
        hull[m] = k
        m += 1
    return hull[:m]


def _upper_hull(t: FloatArray, h: FloatArray) -> NDArray[np.int64]:
    """Indices of the upper convex hull of points (t, h) sorted by t, ends included
    (Andrew's monotone chain; collinear points dropped)."""
    return _upper_hull_kernel(
        np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(h, dtype=float)
    )


@dataclass
class _Corner:
    """One corner's profile problem: the chord frame and the sample heights."""

    a: FloatArray
    e: FloatArray
    n: FloatArray
    t: FloatArray
    top: FloatArray
    length: float


def _corner(xy: FloatArray, lo: int, hi: int, step: float) -> _Corner | None:
    """The chord from vertex lo - 1 to hi + 1 and the polyline's height over it."""
    a, b = xy[lo - 1], xy[hi + 1]
    chord = b - a
    length = float(np.hypot(*chord))
    if length <= 0.0:
        return None
    e = chord / length
    n = np.array([-e[1], e[0]])
    rel = xy[lo - 1 : hi + 2] - a
    tv, dv = rel @ e, rel @ n
    side = np.sign(dv[1:-1].sum())
    if side == 0.0 or np.any(np.diff(tv) <= 0.0):
        return None
    n, dv = n * side, dv * side
    if np.any(dv < -1e-12):
        return None
    m = max(int(np.ceil(length / step)), 2)
    t = np.linspace(0.0, length, m + 1)[1:-1]
    return _Corner(a, e, n, t, np.interp(t, tv, dv), length)


def _profiles(space: FreeSpace, corners: list[_Corner], s: TautSettings) -> list[FloatArray]:
    """Height of the forbidden region above each corner's chord, per sample (exact test)."""
    t = np.concatenate([c.t for c in corners])
    top = np.concatenate([c.top for c in corners])
    a = np.concatenate([np.repeat(c.a[None], c.t.size, 0) for c in corners])
    e = np.concatenate([np.repeat(c.e[None], c.t.size, 0) for c in corners])
    nn = np.concatenate([np.repeat(c.n[None], c.t.size, 0) for c in corners])
    base = a + t[:, None] * e
    frac = np.arange(s.levels) / s.levels  # 0 (the chord) up to below the polyline
    d = top[:, None] * frac[None, :]
    free = space.free((base[:, None, :] + d[..., None] * nn[:, None, :]).reshape(-1, 2))
    free = free.reshape(t.size, s.levels)
    blocked = ~free
    # Highest blocked level; the boundary lies between it and the next level up.
    any_blocked = blocked.any(axis=1)
    top_blocked = s.levels - 1 - np.argmax(blocked[:, ::-1], axis=1)
    lo = np.where(any_blocked, d[np.arange(t.size), top_blocked], 0.0)
    hi = np.where(any_blocked, top * (top_blocked + 1) / s.levels, 0.0)
    live = np.flatnonzero(any_blocked)
    for _ in range(s.bisections):
        if not live.size:
            break
        mid = 0.5 * (lo[live] + hi[live])
        ok = space.free(base[live] + mid[:, None] * nn[live])
        hi[live] = np.where(ok, mid, hi[live])
        lo[live] = np.where(ok, lo[live], mid)
    hi = np.where(any_blocked, np.minimum(hi + s.lift_cm, top), 0.0)
    out, k = [], 0
    for c in corners:
        out.append(hi[k : k + c.t.size])
        k += c.t.size
    return out


def tighten(
    space: FreeSpace, xy: FloatArray, settings: TautSettings | None = None
) -> tuple[FloatArray, int]:
    """Pull a string-pulled free polyline taut around its corners.

    Args:
        space: the free region.
        xy: free polyline from :func:`string_pull`, shape (N, 2) [cm].
        settings: the refinement's resolutions.

    Returns:
        (the taut polyline, shape (M, 2) [cm]; the number of sweeps run).
    """
    s = settings or TautSettings()
    path = np.asarray(xy, dtype=float)
    # Each interior vertex belongs to a corner group; a group is replaced by its hull.
    group = np.concatenate([[-1], np.arange(len(path) - 2), [-1]])
    length = polyline_length(path)
    sweeps = 0
    while sweeps < s.max_sweeps:
        sweeps += 1
        for parity in (0, 1):
            ids = [int(g) for g in np.unique(group[group >= 0]) if g % 2 == parity]
            spans = []
            for g in ids:
                where = np.flatnonzero(group == g)
                spans.append((g, int(where[0]), int(where[-1])))
            jobs = [(g, lo, hi, _corner(path, lo, hi, s.profile_step_cm)) for g, lo, hi in spans]
            live = [(g, lo, hi, c) for g, lo, hi, c in jobs if c is not None]
            if not live:
                continue
            heights = _profiles(space, [c for *_, c in live], s)
            pieces: dict[int, FloatArray] = {}
            for (g, _, _, c), h in zip(live, heights, strict=True):
                tt = np.concatenate([[0.0], c.t, [c.length]])
                hh = np.concatenate([[0.0], h, [0.0]])
                hull = _upper_hull(tt, hh)[1:-1]
                pieces[g] = c.a + tt[hull, None] * c.e + hh[hull, None] * c.n
            new_pts, new_group = [path[0]], [-1]
            k = 1
            while k < len(path) - 1:
                g = int(group[k])
                where = np.flatnonzero(group == g)
                if g in pieces:
                    pts = pieces[g]
                    new_pts.extend(pts)
                    new_group.extend([g] * len(pts))
                else:
                    new_pts.extend(path[where])
                    new_group.extend([g] * where.size)
                k = int(where[-1]) + 1
            new_pts.append(path[-1])
            new_group.append(-1)
            path = np.asarray(new_pts)
            group = np.asarray(new_group)
            # Renumber the groups along the path so that parities keep alternating.
            inner = group[1:-1]
            if inner.size:
                _, first = np.unique(inner, return_index=True)
                order = np.argsort(np.argsort(first))
                remap = dict(zip(np.unique(inner).tolist(), order.tolist(), strict=True))
                group = np.concatenate([[-1], [remap[int(v)] for v in inner], [-1]])
        new_length = polyline_length(path)
        if length - new_length < s.tolerance_cm:
            length = new_length
            break
        length = new_length
    return path, sweeps
