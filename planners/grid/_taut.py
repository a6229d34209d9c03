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
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from harness.core.polyline import polyline_length
from planners.grid._freespace import FreeSpace

__all__ = ["Taut", "TautSettings", "string_pull", "tighten"]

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


def _profiles(
    space: FreeSpace, corners: list[_Corner], s: TautSettings, levels: int
) -> list[FloatArray]:
    """Height of the forbidden region above each corner's chord, per sample (exact test).

    Each normal is tested at ``levels`` heights from the chord up to the polyline; the
    boundary is then bisected above the highest blocked one. A forbidden sliver thinner
    than the spacing of those heights can hide between them, so a hull that is not free is
    profiled again with more levels (:func:`_free_hulls`).
    """
    t = np.concatenate([c.t for c in corners])
    top = np.concatenate([c.top for c in corners])
    a = np.concatenate([np.repeat(c.a[None], c.t.size, 0) for c in corners])
    e = np.concatenate([np.repeat(c.e[None], c.t.size, 0) for c in corners])
    nn = np.concatenate([np.repeat(c.n[None], c.t.size, 0) for c in corners])
    base = a + t[:, None] * e
    frac = np.arange(levels) / levels  # 0 (the chord) up to below the polyline
    d = top[:, None] * frac[None, :]
    free = space.free((base[:, None, :] + d[..., None] * nn[:, None, :]).reshape(-1, 2))
    free = free.reshape(t.size, levels)
    blocked = ~free
    # Highest blocked level; the boundary lies between it and the next level up.
    any_blocked = blocked.any(axis=1)
    top_blocked = levels - 1 - np.argmax(blocked[:, ::-1], axis=1)
    lo = np.where(any_blocked, d[np.arange(t.size), top_blocked], 0.0)
    hi = np.where(any_blocked, top * (top_blocked + 1) / levels, 0.0)
    live = np.flatnonzero(any_blocked)
    hi[live] = space.bisect(base[live], nn[live], lo[live], hi[live], s.bisections)
    hi = np.where(any_blocked, np.minimum(hi + s.lift_cm, top), 0.0)
    out, k = [], 0
    for c in corners:
        out.append(hi[k : k + c.t.size])
        k += c.t.size
    return out


#: Heights per normal where a sliver hid: slivers down to 1/128 of a corner's height show.
DENSE_LEVELS = 128
#: Rounds of profiling again where hull segments are not free.
SLIVER_ROUNDS = 8


def _hulls(
    space: FreeSpace,
    path: FloatArray,
    spans: list[tuple[int, int, int]],
    step: float,
    levels: int,
    s: TautSettings,
) -> dict[int, FloatArray | None]:
    """The hull chain of each corner (group, first, last vertex), or None where the chain,
    tested at ``s.check_step_cm / 2``, is not free."""
    jobs = [(g, lo, hi, _corner(path, lo, hi, step)) for g, lo, hi in spans]
    live = [(g, lo, hi, c) for g, lo, hi, c in jobs if c is not None]
    if not live:
        return {}
    heights = _profiles(space, [c for *_, c in live], s, levels)
    chains: dict[int, FloatArray] = {}
    ends: dict[int, tuple[FloatArray, FloatArray]] = {}
    for (g, _, hi, c), h in zip(live, heights, strict=True):
        tt = np.concatenate([[0.0], c.t, [c.length]])
        hh = np.concatenate([[0.0], h, [0.0]])
        hull = _upper_hull(tt, hh)[1:-1]
        chains[g] = c.a + tt[hull, None] * c.e + hh[hull, None] * c.n
        ends[g] = (c.a, path[hi + 1])
    full = {g: np.concatenate([[ends[g][0]], chain, [ends[g][1]]]) for g, chain in chains.items()}
    starts = np.concatenate([f[:-1] for f in full.values()])
    stops = np.concatenate([f[1:] for f in full.values()])
    ok = space.segments_free(starts, stops, 0.5 * s.check_step_cm)
    out: dict[int, FloatArray | None] = {}
    k = 0
    for g, f in full.items():
        n = len(f) - 1
        out[g] = chains[g] if ok[k : k + n].all() else None
        k += n
    return out


def _free_hulls(
    space: FreeSpace, path: FloatArray, spans: list[tuple[int, int, int]], s: TautSettings
) -> dict[int, FloatArray]:
    """The free hull chain of each corner that has one.

    A hull chord can cut a sharp forbidden corner between two profile samples, or a
    forbidden sliver between two profile heights: such corners are profiled again where
    their hull is not free (:func:`_sliver_hull`); a corner that still fails is left out,
    so that it keeps its old vertices and the path stays free.
    """
    pieces: dict[int, FloatArray] = {}
    found = _hulls(space, path, spans, s.profile_step_cm, s.levels, s)
    pieces.update({g: c for g, c in found.items() if c is not None})
    todo = [span for span in spans if span[0] in found and found[span[0]] is None]
    for g, lo, hi in todo:
        chain = _sliver_hull(space, path, lo, hi, s)
        if chain is not None:
            pieces[g] = chain
    return pieces


def _sliver_hull(
    space: FreeSpace, path: FloatArray, lo: int, hi: int, s: TautSettings
) -> FloatArray | None:
    """The free hull chain of one corner whose profile missed a forbidden sliver, or None.

    Where a hull segment is not free, its blocked test points are projected on the chord and
    profiled there with :data:`DENSE_LEVELS` heights, which finds the sliver's top; the hull
    is rebuilt with those samples, up to :data:`SLIVER_ROUNDS` times.
    """
    c = _corner(path, lo, hi, s.profile_step_cm)
    if c is None:
        return None
    t, h = c.t, _profiles(space, [c], s, s.levels)[0]
    step = 0.5 * s.check_step_cm
    for _ in range(SLIVER_ROUNDS):
        tt = np.concatenate([[0.0], t, [c.length]])
        hh = np.concatenate([[0.0], h, [0.0]])
        hull = _upper_hull(tt, hh)
        full = c.a + tt[hull, None] * c.e + hh[hull, None] * c.n
        ok = space.segments_free(full[:-1], full[1:], step)
        if ok.all():
            return np.asarray(full[1:-1])
        where = []
        for k in np.flatnonzero(~ok):
            n = max(int(np.ceil(np.hypot(*(full[k + 1] - full[k])) / step)), 1)
            pts = full[k] + np.linspace(0.0, 1.0, n + 1)[:, None] * (full[k + 1] - full[k])
            blocked = pts[~space.free(pts)]
            where.append((blocked - c.a) @ c.e)
        new_t = np.unique(np.concatenate(where))
        new_t = new_t[(new_t > 0.0) & (new_t < c.length) & ~np.isin(new_t, t)]
        if not new_t.size:
            return None
        top = np.interp(new_t, c.t, c.top)
        sub = _Corner(c.a, c.e, c.n, new_t, top, c.length)
        new_h = _profiles(space, [sub], s, DENSE_LEVELS)[0]
        order = np.argsort(np.concatenate([t, new_t]), kind="stable")
        t = np.concatenate([t, new_t])[order]
        h = np.concatenate([h, new_h])[order]
    return None


def _replace_groups(
    path: FloatArray, group: NDArray[np.int64], pieces: dict[int, FloatArray]
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Put each new hull chain in place of its group's vertices; renumber the groups along
    the path so that odd and even keep alternating (a group whose chain is empty is gone)."""
    new_pts, new_group = [path[0]], [-1]
    k = 1
    while k < len(path) - 1:
        g = int(group[k])
        where = np.flatnonzero(group == g)
        pts = pieces[g] if g in pieces else path[where]
        new_pts.extend(pts)
        new_group.extend([g] * len(pts))
        k = int(where[-1]) + 1
    new_pts.append(path[-1])
    new_group.append(-1)
    inner = np.asarray(new_group[1:-1], dtype=np.int64)
    if inner.size:
        labels, first = np.unique(inner, return_index=True)
        order = np.argsort(np.argsort(first))
        remap = dict(zip(labels.tolist(), order.tolist(), strict=True))
        inner = np.asarray([remap[int(v)] for v in inner], dtype=np.int64)
    return np.asarray(new_pts), np.concatenate([[-1], inner, [-1]]).astype(np.int64)


class Taut(NamedTuple):
    """What :func:`tighten` gives.

    Attributes:
        xy: the taut polyline, shape (M, 2) [cm].
        sweeps: sweeps run.
        stuck: corners of the last sweep whose hull was not free and that kept their old
            vertices: where it is not 0 the path may not be taut there.
    """

    xy: FloatArray
    sweeps: int
    stuck: int


def tighten(space: FreeSpace, xy: FloatArray, settings: TautSettings | None = None) -> Taut:
    """Pull a string-pulled free polyline taut around its corners.

    Args:
        space: the free region.
        xy: free polyline from :func:`string_pull`, shape (N, 2) [cm].
        settings: the refinement's resolutions.

    Returns:
        The taut polyline, the sweeps run and the corners left stuck.
    """
    s = settings or TautSettings()
    path = np.asarray(xy, dtype=float)
    # Each interior vertex belongs to a corner group; a group is replaced by its hull.
    group = np.concatenate([[-1], np.arange(len(path) - 2), [-1]])
    length = polyline_length(path)
    sweeps = stuck = 0
    while sweeps < s.max_sweeps:
        sweeps += 1
        stuck = 0
        for parity in (0, 1):
            ids = [int(g) for g in np.unique(group[group >= 0]) if g % 2 == parity]
            spans = [(g, int(w[0]), int(w[-1])) for g in ids for w in [np.flatnonzero(group == g)]]
            pieces = _free_hulls(space, path, spans, s)
            stuck += len(spans) - len(pieces)
            if pieces:
                path, group = _replace_groups(path, group, pieces)
        new_length = polyline_length(path)
        if length - new_length < s.tolerance_cm:
            length = new_length
            break
        length = new_length
    return Taut(path, sweeps, stuck)
