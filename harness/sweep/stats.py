"""The statistics of a sweep's ranking: intervals, paired tests and performance profiles.

- :func:`wilson_interval`: the Wilson score interval of a success rate;
- :func:`bootstrap_median_interval`: a percentile-bootstrap interval of a median, seeded, so
  that a report drawn twice from the same rows says the same.
- :func:`paired_comparisons`: every pair of planners on the problems both solved, by the
  Wilcoxon signed-rank test on the per-problem differences, with Holm's step-down correction
  over all pairs (the family-wise error rate held at ``alpha``).
- :func:`summarise`: each planner's line of the ranking (:class:`PlannerSummary`);
- :func:`performance_profile`: Dolan and More's profile, the share of problems on which a
  planner's cost is within a factor ``tau`` of the best planner's on that problem.

A problem is a scene where the reference found a path. A randomised planner's value on a
problem is its median over the seeds it succeeded with; a planner that failed every seed of
a problem has no value there (the success rate accounts for it).
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "PairedComparison",
    "PlannerSummary",
    "bootstrap_median_interval",
    "holm_adjust",
    "paired_comparisons",
    "per_problem",
    "performance_profile",
    "summarise",
    "wilson_interval",
]

#: z of a two-sided 95% interval.
Z95 = 1.959963984540054
#: Resamples of a bootstrap interval.
BOOTSTRAP_RESAMPLES = 4000
#: The bootstrap's seed: the same rows give the same interval.
BOOTSTRAP_SEED = 20261217


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion: (low, high), both in [0, 1].

    ``(nan, nan)`` when ``n`` is 0.
    """
    if n <= 0:
        return math.nan, math.nan
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def bootstrap_median_interval(
    values: Sequence[float] | NDArray[np.float64],
    *,
    level: float = 0.95,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """The percentile-bootstrap interval of the median of ``values`` (non-finite dropped).

    ``(nan, nan)`` without values; a single value gives it twice.
    """
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    medians = np.median(v[rng.integers(0, v.size, size=(resamples, v.size))], axis=1)
    tail = 100.0 * (1.0 - level) / 2.0
    lo, hi = np.percentile(medians, [tail, 100.0 - tail])
    return float(lo), float(hi)


def per_problem(rows: Sequence[Mapping[str, Any]], metric: str) -> dict[str, dict[str, float]]:
    """Planner -> problem (scene) -> the median of ``metric`` over its successful runs there,
    on the problems where the reference found a path."""
    values: dict[str, dict[str, list[float]]] = {}
    for r in rows:
        if not (r.get("path_exists") and r.get("success")):
            continue
        x = r.get(metric)
        if x is None or not math.isfinite(float(x)):
            continue
        values.setdefault(str(r["planner"]), {}).setdefault(str(r["scenario"]), []).append(float(x))
    return {p: {s: float(np.median(v)) for s, v in by.items()} for p, by in values.items()}


def holm_adjust(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given (each at most 1)."""
    m = len(p_values)
    order = sorted(range(m), key=lambda i: p_values[i])
    adjusted = [0.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p_values[i]))
        adjusted[i] = running
    return adjusted


@dataclass(frozen=True)
class PairedComparison:
    """Two planners on the problems both solved.

    Attributes:
        a, b: the planners' names.
        problems: how many problems both have a value on.
        median_difference: median of (a's value - b's value) over them; lower is a's win
            for a cost such as the gap.
        p_value: the Wilcoxon signed-rank test's two-sided p-value (1 without a
            difference).
        p_holm: the p-value after Holm's correction over every pair of the comparison.
        better: ``a`` or ``b``, the one with the lower values, where ``p_holm < alpha``;
            else "".
    """

    a: str
    b: str
    problems: int
    median_difference: float
    p_value: float
    p_holm: float
    better: str


def _wilcoxon_p(differences: NDArray[np.float64]) -> float:
    from scipy.stats import wilcoxon

    d = differences[differences != 0.0]  # Wilcoxon's own rule: zero differences say nothing
    if d.size == 0:
        return 1.0
    return float(wilcoxon(d, method="auto").pvalue)


def paired_comparisons(
    rows: Sequence[Mapping[str, Any]],
    metric: str = "gap_pct",
    *,
    planners: Sequence[str] | None = None,
    alpha: float = 0.05,
) -> list[PairedComparison]:
    """Every pair of ``planners`` (default: those with a value, in the order they first
    appear) compared on ``metric``, a cost (lower is better), over the problems both have a
    value on; Holm's correction over all pairs."""
    values = per_problem(rows, metric)
    names = [p for p in (planners or dict.fromkeys(str(r["planner"]) for r in rows)) if p in values]
    raw: list[tuple[str, str, int, float, float]] = []
    for a, b in itertools.combinations(names, 2):
        shared = sorted(values[a].keys() & values[b].keys())
        d = np.array([values[a][s] - values[b][s] for s in shared], dtype=float)
        median = float(np.median(d)) if d.size else math.nan
        raw.append((a, b, d.size, median, _wilcoxon_p(d)))
    adjusted = holm_adjust([p for *_, p in raw])
    out = []
    for (a, b, n, median, p), q in zip(raw, adjusted, strict=True):
        decided = q < alpha and math.isfinite(median) and median != 0.0
        better = (a if median < 0 else b) if decided else ""
        out.append(PairedComparison(a, b, n, median, p, q, better))
    return out


def performance_profile(
    costs: Mapping[str, Mapping[str, float]],
    problems: Sequence[str],
    taus: Sequence[float] | NDArray[np.float64],
) -> dict[str, NDArray[np.float64]]:
    """Dolan-More profiles: planner -> the share of ``problems`` on which its cost is at most
    ``tau`` times the best planner's on that problem, for each ``tau`` (>= 1).

    ``costs[planner][problem]`` is a positive cost; a missing or non-finite one is a failure,
    never within any factor. A problem no planner solved counts against every planner.
    """
    names = list(costs)
    if not problems:
        return {p: np.zeros(len(taus)) for p in names}
    c = np.array([[float(costs[p].get(s, math.inf)) for s in problems] for p in names], dtype=float)
    c[~np.isfinite(c)] = math.inf
    best = c.min(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(np.isfinite(best), c / best, math.inf)
    ratio[np.isnan(ratio)] = 1.0  # 0 / 0: both at the best possible cost
    t = np.asarray(taus, dtype=float)
    share = (ratio[:, :, None] <= t[None, None, :]).mean(axis=1)
    return {p: share[i] for i, p in enumerate(names)}


@dataclass(frozen=True)
class PlannerSummary:
    """One planner's line of the summary table.

    Attributes:
        planner: the planner's name.
        runs: runs on problems where the reference found a path.
        successes: of those, runs with a certified trajectory.
        success_rate: successes / runs.
        ci_low: lower end of the 95% Wilson interval of the success rate.
        ci_high: upper end.
        median_gap_pct: median gap to the reference over successful runs [%].
        gap_ci_low: lower end of the 95% bootstrap interval of that median [%].
        gap_ci_high: upper end [%].
        median_time_s: median planning time over all runs [s].
        p90_time_s: 90th percentile planning time over all runs [s].
        median_checks: median pose validity checks per run, over all runs.
        median_smoothness_per_cm: median integral of squared curvature over length, over
            successful runs [1/cm].
        median_motion_time_s: median duration of the timed trajectory, over successful runs [s].
        min_torque_margin: smallest torque margin (pull-out over required torque, both
            joints) over successful runs; NaN where the sweep kept none.
        failures: failure reason -> count, over every run (problems without a path too).
    """

    planner: str
    runs: int
    successes: int
    success_rate: float
    ci_low: float
    ci_high: float
    median_gap_pct: float
    gap_ci_low: float
    gap_ci_high: float
    median_time_s: float
    p90_time_s: float
    median_checks: float
    median_smoothness_per_cm: float
    median_motion_time_s: float
    min_torque_margin: float
    failures: dict[str, int]


def _median(values: Sequence[float], q: float = 50.0) -> float:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    return float(np.percentile(v, q)) if v.size else math.nan


def summarise(rows: Sequence[dict[str, Any]]) -> list[PlannerSummary]:
    """The summary of each planner, in the order planners first appear."""
    planners = list(dict.fromkeys(r["planner"] for r in rows))
    out = []
    for name in planners:
        mine = [r for r in rows if r["planner"] == name]
        solvable = [r for r in mine if r["path_exists"]]
        wins = sum(1 for r in solvable if r["success"])
        low, high = wilson_interval(wins, len(solvable))
        times = [r["planning_time_s"] for r in mine]
        done = [r for r in mine if r["success"]]
        gaps = [r["gap_pct"] for r in done]
        gap_low, gap_high = bootstrap_median_interval(gaps)
        out.append(
            PlannerSummary(
                planner=name,
                runs=len(solvable),
                successes=wins,
                success_rate=wins / len(solvable) if solvable else math.nan,
                ci_low=low,
                ci_high=high,
                median_gap_pct=_median(gaps),
                gap_ci_low=gap_low,
                gap_ci_high=gap_high,
                median_time_s=_median(times),
                p90_time_s=_median(times, 90.0),
                median_checks=_median([float(r.get("collision_checks", 0)) for r in mine]),
                median_smoothness_per_cm=_median(
                    [r.get("smoothness_per_cm", math.nan) for r in done]
                ),
                median_motion_time_s=_median([r.get("motion_time_s", math.nan) for r in done]),
                min_torque_margin=_median([r.get("torque_margin", math.nan) for r in done], 0.0),
                failures=dict(Counter(r["failure_reason"] for r in mine if not r["success"])),
            )
        )
    return out
