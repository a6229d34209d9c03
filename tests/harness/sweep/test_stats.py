"""The ranking's statistics against independent oracles: scipy's bootstrap and Wilcoxon,
Holm's procedure as a sequence of decisions, and plain loops."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.sweep.stats import (
    bootstrap_median_interval,
    holm_adjust,
    paired_comparisons,
    per_problem,
    performance_profile,
)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_median_interval_agrees_with_scipys_percentile_bootstrap(seed) -> None:
    from scipy.stats import bootstrap

    rng = np.random.default_rng(seed)
    values = rng.lognormal(size=80)
    lo, hi = bootstrap_median_interval(values)
    theirs = bootstrap(
        (values,), np.median, method="percentile", n_resamples=20_000, random_state=seed
    ).confidence_interval
    spread = np.subtract(*np.percentile(values, [75, 25]))
    assert lo <= np.median(values) <= hi
    assert lo == pytest.approx(theirs.low, abs=0.1 * spread)
    assert hi == pytest.approx(theirs.high, abs=0.1 * spread)
    assert bootstrap_median_interval(values) == (lo, hi)  # seeded: the same every time


def test_the_median_interval_of_nothing_or_one_value() -> None:
    assert all(math.isnan(x) for x in bootstrap_median_interval([math.nan]))
    assert bootstrap_median_interval([2.5]) == (2.5, 2.5)


def _holm_rejects(p: list[float], alpha: float) -> set[int]:
    """Holm's procedure as its decisions: reject in ascending order while p_(k) <= alpha /
    (m - k), k from 0."""
    order = sorted(range(len(p)), key=lambda i: p[i])
    rejected: set[int] = set()
    for k, i in enumerate(order):
        if p[i] > alpha / (len(p) - k):
            break
        rejected.add(i)
    return rejected


@pytest.mark.parametrize("seed", range(10))
def test_holm_adjusted_p_values_reject_what_the_procedure_rejects(seed) -> None:
    rng = np.random.default_rng(seed)
    p = list(rng.uniform(0, 0.2, size=int(rng.integers(1, 12))) ** 2)
    q = holm_adjust(p)
    assert all(qi >= pi for qi, pi in zip(q, p, strict=True)) and max(q) <= 1.0
    for alpha in (0.001, 0.01, 0.05, 0.1):
        assert {i for i, qi in enumerate(q) if qi <= alpha} == _holm_rejects(p, alpha)


def _rows(shift: dict[str, float], scenes: int, seeds: int = 1, fail: float = 0.0) -> list[dict]:
    rng = np.random.default_rng(7)
    base = rng.uniform(0, 5, size=scenes)
    rows = []
    for name, d in shift.items():
        for s in range(scenes):
            for seed in range(seeds):
                ok = bool(rng.random() >= fail)
                rows.append(
                    {
                        "planner": name,
                        "scenario": f"scene_{s:03d}",
                        "seed": seed,
                        "path_exists": s % 10 != 9,  # every tenth scene has no path
                        "success": ok,
                        "gap_pct": base[s] + d + rng.normal(scale=0.3) if ok else math.nan,
                    }
                )
    return rows


def test_paired_comparisons_are_wilcoxon_on_the_shared_problems_by_hand() -> None:
    from scipy.stats import wilcoxon

    rows = _rows({"a": 0.0, "b": 0.4, "c": 0.05}, scenes=40, seeds=3, fail=0.2)
    got = {(c.a, c.b): c for c in paired_comparisons(rows)}
    assert list(got) == [("a", "b"), ("a", "c"), ("b", "c")]
    ps = []
    for a, b in got:
        # The oracle: loops over the rows, the median over each scene's successful seeds.
        def value(name: str, scene: str) -> float | None:
            v = [
                r["gap_pct"]
                for r in rows
                if r["planner"] == name and r["scenario"] == scene and r["success"]
                and r["path_exists"]
            ]  # fmt: skip
            return float(np.median(v)) if v else None

        scenes = sorted({r["scenario"] for r in rows})
        pairs = [(value(a, s), value(b, s)) for s in scenes]
        d = np.array([x - y for x, y in pairs if x is not None and y is not None])
        assert got[a, b].problems == d.size
        assert got[a, b].median_difference == pytest.approx(np.median(d))
        assert got[a, b].p_value == pytest.approx(wilcoxon(d[d != 0]).pvalue)
        ps.append(got[a, b].p_value)
    assert [got[k].p_holm for k in got] == pytest.approx(holm_adjust(ps))
    # a shifted 0.4 % below b on every scene wins; a and c, 0.05 apart in 0.3 noise, tie.
    assert got["a", "b"].better == "a" and got["b", "c"].better == "c"
    assert got["a", "c"].better == ""


def test_a_planner_compared_with_itself_shifted_by_nothing_is_no_better() -> None:
    rows = _rows({"a": 0.0}, scenes=30)
    twin = [{**r, "planner": "b"} for r in rows]
    (only,) = paired_comparisons(rows + twin)
    assert only.p_value == 1.0 and only.better == "" and only.median_difference == 0.0


def test_the_performance_profile_equals_a_loop_over_problems() -> None:
    rng = np.random.default_rng(3)
    problems = [f"s{i}" for i in range(25)]
    costs = {
        name: {s: float(rng.uniform(1, 4)) for s in problems if rng.random() > drop}
        for name, drop in (("a", 0.0), ("b", 0.3), ("c", 0.6))
    }
    taus = np.array([1.0, 1.2, 1.5, 2.0, 4.0, 100.0])
    got = performance_profile(costs, problems, taus)
    for name in costs:
        for k, tau in enumerate(taus):
            within = 0
            for s in problems:
                best = min(c[s] for c in costs.values() if s in c)
                if s in costs[name] and costs[name][s] <= tau * best:
                    within += 1
            assert got[name][k] == pytest.approx(within / len(problems))
    assert got["a"][-1] == 1.0 and got["c"][-1] < 1.0  # failures are never within a factor


def test_per_problem_values_leave_out_failures_and_scenes_without_a_path() -> None:
    rows = _rows({"a": 0.0}, scenes=20, seeds=2, fail=0.5)
    values = per_problem(rows, "gap_pct")["a"]
    solved = {r["scenario"] for r in rows if r["success"] and r["path_exists"]}
    assert set(values) == solved
    assert not any(s.endswith("9") for s in values)
