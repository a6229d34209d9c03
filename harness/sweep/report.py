"""The report of a sweep: a summary table per planner and the figures to look at.

``python -m harness report SWEEP_DIR`` writes to ``results/sweep/``: ``summary.md`` and
``summary.csv`` (per planner: success rate with a 95% Wilson interval over the problems that
have a path, median gap to the reference, median and 90th percentile planning time, failure
reasons), ``success_vs_clutter.png``, ``gap_vs_clutter.png`` (median gap and its
interquartile range in clutter bins), ``performance_profile.png`` (share of problems solved
against planning time), each of these a panel per planner family, ``gap_boxplot.png``,
``performance_profiles_dolan_more.png``, ``worst_cases.png`` (each planner's
worst runs drawn on their workspace maps, from the paths the sweep stored), and
``reference_check.md`` / ``.csv``: every run that beats the reference planner ``shortest``
(a success where the reference has no path, or a path shorter than the reference's by more
than :data:`REFERENCE_TOLERANCE_CM`), which should be empty when the reference is right.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import math
import os
import tomllib
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from numpy.typing import NDArray

from harness.bench.colours import by_family
from harness.core.atomic import output_path, write_atomic
from harness.core.scenario_file import load_scenario
from harness.core.workspace import PointClass, analyse_workspace
from harness.sim.draw import CLASS_COLOURS, draw_obstacles, save_figure
from harness.sweep.facets import FacetPanel, family_panels, row_colours, row_planners
from harness.sweep.findings import findings_markdown, replace_section
from harness.sweep.html import html_report
from harness.sweep.stats import (
    PairedComparison,
    PlannerSummary,
    paired_comparisons,
    per_problem,
    performance_profile,
    summarise,
    wilson_interval,
)
from harness.sweep.storage import history_of, path_of, read_runs, write_text

__all__ = [
    "REFERENCE_TOLERANCE_CM",
    "GapBin",
    "PlannerSummary",
    "ReferenceIssue",
    "SweepReport",
    "clutter_edges",
    "gap_boxplot_figure",
    "gap_by_clutter",
    "gap_vs_clutter_figure",
    "performance_profile_figure",
    "reference_check",
    "success_vs_clutter_figure",
    "summarise",
    "wilson_interval",
    "write_report",
]

WORST_PER_PLANNER = 3
#: A path shorter than the reference's by more than this beats the reference [cm].
REFERENCE_TOLERANCE_CM = 0.01
#: The kind of the reference planner every gap and "path exists" is measured against.
REFERENCE_KIND = "shortest"


def _fmt(x: float, spec: str) -> str:
    return "n/a" if not math.isfinite(x) else format(x, spec)


def _markdown_table(header: Sequence[str], align: str, rows: Iterable[Sequence[object]]) -> str:
    """A Markdown table: the header's cells, one alignment a column ("l" left, "r" right) and
    each row's cells (as ``str`` gives them), one line each."""

    def line(cells: Iterable[object]) -> str:
        return "| " + " | ".join(str(c) for c in cells) + " |\n"

    rule = line("---:" if a == "r" else "---" for a in align)
    return line(header) + rule + "".join(line(row) for row in rows)


def _records_csv(cls: type, records: Iterable[object]) -> str:
    """Dataclass records as CSV: a column a field, named and ordered as the class declares
    them; a ``float`` field as ``repr`` writes it (so it round-trips), a ``dict`` field as
    its ``key=value`` pairs in key order joined by ";"."""
    fields = dataclasses.fields(cls)

    def cell(value: Any, declared: object) -> object:
        if declared in ("float", float):
            return repr(value)
        if str(declared).startswith("dict"):
            return ";".join(f"{k}={v}" for k, v in sorted(value.items()))
        return value

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([f.name for f in fields])
    w.writerows([cell(getattr(r, f.name), f.type) for f in fields] for r in records)
    return buf.getvalue()


def summary_markdown(summaries: Sequence[PlannerSummary], sweep: str, total: int) -> str:
    """The summary as a Markdown table."""
    buf = io.StringIO()
    buf.write(f"# Sweep {sweep}: {total:,} runs\n\n")
    buf.write(
        "Success rate over the runs on problems where the reference planner found a path, "
        "with its 95% Wilson interval; gap to the reference over successful runs; planning "
        "time and collision checks over every run; smoothness (integral of squared curvature "
        "over length) and motion time under the time law over successful runs. The gap's "
        "interval is a 95% percentile bootstrap of its median.\n\n"
    )
    header, table = summary_cells(summaries)
    buf.write(_markdown_table(header, "lrrlrlrrrrrrl", table))
    return buf.getvalue()


def summary_cells(
    summaries: Sequence[PlannerSummary],
) -> tuple[tuple[str, ...], list[tuple[str, ...]]]:
    """The summary's column names and its rows, formatted: the one table of the Markdown
    summary and of the HTML report's rankings."""
    header: tuple[str, ...] = (
        "planner", "runs", "success", "95% CI", "median gap [%]", "gap 95% CI [%]",
        "median time [ms]", "p90 time [ms]", "checks", "smoothness [1/cm]", "motion [s]",
        "min torque margin", "failures",
    )  # fmt: skip
    table: list[tuple[str, ...]] = [
        (
            s.planner,
            str(s.runs),
            f"{_fmt(100 * s.success_rate, '.1f')}%",
            f"{_fmt(100 * s.ci_low, '.1f')}-{_fmt(100 * s.ci_high, '.1f')}%",
            _fmt(s.median_gap_pct, ".3f"),
            f"{_fmt(s.gap_ci_low, '.3f')} to {_fmt(s.gap_ci_high, '.3f')}",
            _fmt(1e3 * s.median_time_s, ".2f"),
            _fmt(1e3 * s.p90_time_s, ".2f"),
            _fmt(s.median_checks, ",.0f"),
            _fmt(s.median_smoothness_per_cm, ".4f"),
            _fmt(s.median_motion_time_s, ".3f"),
            _fmt(s.min_torque_margin, ".2f"),
            ", ".join(f"{k} {v}" for k, v in sorted(s.failures.items())) or "-",
        )
        for s in summaries
    ]
    return header, table


def pairwise_cells(
    comparisons: Sequence[PairedComparison],
) -> tuple[list[str], dict[tuple[str, str], str]]:
    """The paired comparisons as a matrix: the planners, and (row, column) -> the median of
    (row - column) over the problems both solved, and *better*, *worse* or ~ (Holm, 5%)."""
    names = list(dict.fromkeys([c.a for c in comparisons] + [c.b for c in comparisons]))
    cell: dict[tuple[str, str], str] = {}
    for c in comparisons:
        for row, col, sign in ((c.a, c.b, 1.0), (c.b, c.a, -1.0)):
            verdict = "better" if c.better == row else "worse" if c.better == col else "~"
            cell[row, col] = (
                f"{_fmt(sign * c.median_difference, '+.3f')} {verdict} "
                f"(p {_fmt(c.p_holm, '.2g')}, n {c.problems})"
            )
    return names, cell


def pairwise_markdown(comparisons: Sequence[PairedComparison], metric: str = "gap_pct") -> str:
    """The paired comparisons as a Markdown matrix (see :func:`pairwise_cells`)."""
    names, cell = pairwise_cells(comparisons)
    buf = io.StringIO()
    buf.write(f"# Paired comparisons on {metric}\n\n")
    buf.write(
        "Each cell: the row planner against the column planner on the problems (scenes with a "
        "path) both solved, a randomised planner's value per problem the median over its "
        "successful seeds. The number is the median of row minus column (lower is better); "
        "*better* or *worse* where the Wilcoxon signed-rank test, after Holm's correction over "
        "every pair, gives p < 0.05, else ~. n: the problems compared.\n\n"
    )
    table = [(r, *[("-" if r == c else cell.get((r, c), "")) for c in names]) for r in names]
    buf.write(_markdown_table(["", *names], "l" + "l" * len(names), table))
    return buf.getvalue()


def pairwise_csv(comparisons: Sequence[PairedComparison]) -> str:
    """The paired comparisons as CSV, a line per pair."""
    return _records_csv(PairedComparison, comparisons)


#: The Dolan-More profiles' costs: (column, label, cost of a row's value, largest tau shown).
PROFILE_COSTS: tuple[tuple[str, str, Callable[[float], float], float], ...] = (
    ("planning_time_s", "planning time", lambda x: max(x, 1e-6), 1e3),
    ("gap_pct", "path length (1 + gap)", lambda x: 1.0 + x / 100.0, 1.3),
    ("collision_checks", "collision checks", lambda x: max(x, 1.0), 1e3),
)


def dolan_more_figure(rows: Sequence[dict[str, Any]]) -> Figure:
    """Dolan-More performance profiles on planning time, path length and collision checks:
    the share of problems on which a planner is within a factor tau of the best planner."""
    problems = sorted({str(r["scenario"]) for r in rows if r["path_exists"]})
    names = [p.name for members in by_family(row_planners(rows)).values() for p in members]
    colours = row_colours(rows)
    fig, axes = plt.subplots(1, len(PROFILE_COSTS), figsize=(13, 4), sharey=True)
    for ax, (column, label, cost, top) in zip(axes, PROFILE_COSTS, strict=True):
        taus = np.geomspace(1.0, top, 300)
        values = per_problem(rows, column)
        costs = {p: {s: cost(v) for s, v in values.get(p, {}).items()} for p in names}
        profile = performance_profile(costs, problems, taus)
        for p in names:
            ax.step(taus, 100 * profile[p], where="post", label=p, color=colours[p])
        if top > 10:
            ax.set_xscale("log")
        ax.set_xlabel(f"tau: within this factor of the best [{label}]")
        ax.grid(alpha=0.3, which="both")
        ax.set_ylim(-2, 102)
    axes[0].set_ylabel("problems (with a path) [%]")
    axes[-1].legend(fontsize=7, loc="lower right")
    fig.suptitle("Dolan-More performance profiles (a failure is never within a factor)", fontsize=9)
    fig.tight_layout()
    return fig


def summary_csv(summaries: Sequence[PlannerSummary]) -> str:
    """The summary as CSV: a line per planner, a column per field of :class:`PlannerSummary`
    (floats round-trip)."""
    return _records_csv(PlannerSummary, summaries)


def clutter_edges(rows: Sequence[Mapping[str, Any]], bins: int) -> np.ndarray:
    """The edges of ``bins`` clutter quantile bins over the rows on problems with a path
    (clutter: obstacle area over reachable area, a fraction), repeated edges merged; empty
    without such rows."""
    clutter = np.array([r["clutter"] for r in rows if r["path_exists"]], dtype=float)
    if not clutter.size:
        return clutter
    return np.unique(np.quantile(clutter, np.linspace(0, 1, bins + 1)))


def _in_bins(
    rows: Sequence[Mapping[str, Any]], edges: np.ndarray
) -> list[tuple[float, float, list[Mapping[str, Any]]]]:
    """Each clutter bin (low, high) and the rows in it: half open, the last one closed."""
    out = []
    for a, b in itertools.pairwise(edges):
        last = b == edges[-1]
        inb = [r for r in rows if a <= r["clutter"] and (r["clutter"] < b or last)]
        out.append((float(a), float(b), inb))
    return out


def success_vs_clutter_figure(rows: Sequence[dict[str, Any]], bins: int = 5) -> Figure:
    """Success rate [%] (with 95% Wilson intervals) against clutter [%] in quantile bins, a
    panel per planner family (shared axes), planners in their colours."""
    solvable = [r for r in rows if r["path_exists"]]
    edges = clutter_edges(rows, bins)
    colours = row_colours(rows)
    fig, panels = family_panels(rows, "Success against clutter (95% Wilson intervals)")
    for ax, members in panels.values():
        for p in members:
            xs, ys, lo, hi = [], [], [], []
            mine = [r for r in solvable if r["planner"] == p.name]
            for a, b, inb in _in_bins(mine, edges):
                if not inb:
                    continue
                k = sum(1 for r in inb if r["success"])
                low, high = wilson_interval(k, len(inb))
                xs.append(100 * (a + b) / 2)
                ys.append(100 * k / len(inb))
                # Rounding can put an end of the interval a hair inside the rate itself.
                lo.append(max(ys[-1] - 100 * low, 0.0))
                hi.append(max(100 * high - ys[-1], 0.0))
            if xs:
                ax.errorbar(
                    xs, ys, yerr=[lo, hi], marker="o", ms=3, capsize=2, lw=1.2, label=p.name,
                    color=colours[p.name],
                )  # fmt: skip
        _panel_legend(ax)
    _label_panels(
        panels, "clutter: obstacle / reachable area [%]", "success [%] (problems with a path)"
    )
    for ax, _ in panels.values():
        ax.set_ylim(-5, 105)
    fig.tight_layout()
    return fig


@dataclass(frozen=True)
class GapBin:
    """One planner's gap to the reference in one clutter bin, over its successful runs.

    Attributes:
        clutter_low: the bin's lower edge (obstacle area over reachable area, a fraction).
        clutter_high: its upper edge (a fraction).
        runs: successful runs in the bin with a finite gap.
        median_pct: their median gap [%].
        q25_pct: its 25th percentile [%].
        q75_pct: its 75th percentile [%].
    """

    clutter_low: float
    clutter_high: float
    runs: int
    median_pct: float
    q25_pct: float
    q75_pct: float


def gap_by_clutter(rows: Sequence[Mapping[str, Any]], bins: int = 5) -> dict[str, list[GapBin]]:
    """Per planner (in the order they first appear), its gap to the reference in each
    clutter quantile bin (:func:`clutter_edges`) where it has a successful run with a
    finite gap: median and interquartile range."""
    edges = clutter_edges(rows, bins)
    out: dict[str, list[GapBin]] = {}
    for name in dict.fromkeys(str(r["planner"]) for r in rows):
        done = [
            r for r in rows
            if r["planner"] == name and r["success"] and r["path_exists"]
            and _finite(r.get("gap_pct"))
        ]  # fmt: skip
        out[name] = []
        for a, b, inb in _in_bins(done, edges):
            if inb:
                gaps = np.array([float(r["gap_pct"]) for r in inb])
                q25, median, q75 = np.percentile(gaps, [25.0, 50.0, 75.0])
                out[name].append(GapBin(a, b, len(inb), float(median), float(q25), float(q75)))
    return out


#: The smallest range of gaps a panel of :func:`gap_vs_clutter_figure` shows [%].
MIN_GAP_SPAN_PCT = 0.1


def gap_vs_clutter_figure(rows: Sequence[dict[str, Any]], bins: int = 5) -> Figure:
    """Gap to the reference [%] against clutter [%], a panel per planner family: per planner
    the median of its successful runs in each clutter quantile bin, with the interquartile
    range as a band. x is shared; y is each family's own, as their gaps differ by orders of
    magnitude."""
    colours = row_colours(rows)
    binned = gap_by_clutter(rows, bins)
    fig, panels = family_panels(
        rows,
        "Gap to the reference against clutter: median of successful runs, interquartile band",
        sharey=False,
    )
    for ax, members in panels.values():
        for p in members:
            got = binned.get(p.name, [])
            if not got:
                continue
            x = [100 * (g.clutter_low + g.clutter_high) / 2 for g in got]
            colour = colours[p.name]
            ax.fill_between(
                x, [g.q25_pct for g in got], [g.q75_pct for g in got], color=colour, alpha=0.18,
                lw=0,
            )  # fmt: skip
            ax.plot(x, [g.median_pct for g in got], "-o", ms=3, lw=1.2, color=colour, label=p.name)
        # At least 0.1 points of gap tall: a family that ties with the reference shows its
        # zero, not rounding noise of 1e-14 % blown up to the panel's height.
        low, high = ax.get_ylim()
        if high - low < MIN_GAP_SPAN_PCT:
            mid = (low + high) / 2
            ax.set_ylim(mid - MIN_GAP_SPAN_PCT / 2, mid + MIN_GAP_SPAN_PCT / 2)
        _panel_legend(ax, loc="upper left")
    _label_panels(panels, "clutter: obstacle / reachable area [%]", "gap to the reference [%]")
    fig.tight_layout()
    return fig


def _panel_legend(ax: Axes, loc: Literal["lower left", "upper left"] = "lower left") -> None:
    """A panel's legend of its planners, small, where there are any."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6, loc=loc, framealpha=0.8, handlelength=1.5)


def _label_panels(panels: Mapping[str, FacetPanel], xlabel: str, ylabel: str) -> None:
    """Axis labels on the panels of the first column and of the bottom row only."""
    axes = [ax for ax, _ in panels.values()]
    if not axes:
        return
    for ax in axes:
        spec = ax.get_subplotspec()
        if spec is not None and spec.is_first_col():
            ax.set_ylabel(ylabel, fontsize=8)
        if spec is not None and (spec.is_last_row() or ax is axes[-1] or _nothing_below(ax)):
            ax.set_xlabel(xlabel, fontsize=8)


def _nothing_below(ax: Axes) -> bool:
    """Whether the grid place below this panel holds no panel drawn (a hidden one)."""
    spec = ax.get_subplotspec()
    fig = ax.get_figure()
    if spec is None or fig is None:
        return True
    grid = spec.get_gridspec()
    row, col = spec.rowspan.start, spec.colspan.start
    if row + 1 >= grid.nrows:
        return True
    below = [
        a for a in fig.axes
        if (s := a.get_subplotspec()) is not None
        and s.rowspan.start == row + 1 and s.colspan.start == col
    ]  # fmt: skip
    return all(not a.axison for a in below)


def gap_boxplot_figure(rows: Sequence[dict[str, Any]]) -> Figure:
    """Box plots of the gap to the reference [%] of each planner's successful runs,
    planners by family in display order, in their colours."""
    colours = row_colours(rows)
    names = [p.name for members in by_family(row_planners(rows)).values() for p in members]
    data = [
        [
            r["gap_pct"]
            for r in rows
            if r["planner"] == n and r["success"] and math.isfinite(r["gap_pct"])
        ]
        for n in names
    ]
    fig, ax = plt.subplots(figsize=(max(7.0, 0.65 * len(names) + 1.5), 4))
    boxes = ax.boxplot([d if d else [math.nan] for d in data], showfliers=True, patch_artist=True)
    for box, n in zip(boxes["boxes"], names, strict=True):
        box.set_facecolor(colours[n])
        box.set_alpha(0.6)
    ax.set_xticks(
        range(1, len(names) + 1),
        [f"{n}\n(n={len(d)})" for n, d in zip(names, data, strict=True)],
        rotation=30,
        ha="right",
        fontsize=7,
    )
    ax.set_ylabel("gap to the reference [%]")
    ax.set_title("Tip path length over the shortest path's, successful runs")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def performance_profile_figure(rows: Sequence[dict[str, Any]]) -> Figure:
    """Share of problems (with a path) solved [%] within a planning time [s], a panel per
    planner family (shared axes), planners in their colours."""
    colours = row_colours(rows)
    fig, panels = family_panels(
        rows, "Performance profile: share of problems (with a path) solved within a time"
    )
    for ax, members in panels.values():
        for p in members:
            mine = [r for r in rows if r["planner"] == p.name and r["path_exists"]]
            if not mine:
                continue
            t = np.sort([r["planning_time_s"] for r in mine if r["success"]])
            share = 100.0 * np.arange(1, t.size + 1) / len(mine)
            ax.step(
                np.concatenate([[t[0] if t.size else 1e-6], t]),
                np.concatenate([[0.0], share]),
                where="post",
                lw=1.2,
                label=p.name,
                color=colours[p.name],
            )
        ax.set_xscale("log")
        _panel_legend(ax, loc="upper left")
    _label_panels(panels, "planning time [s]", "problems solved [%]")
    for ax, _ in panels.values():
        ax.set_ylim(-2, 102)
    fig.tight_layout()
    return fig


def worst_runs(
    rows: Sequence[dict[str, Any]], per_planner: int = WORST_PER_PLANNER
) -> list[dict[str, Any]]:
    """Each planner's worst runs: failures where a path exists (most cluttered first), then
    the largest gaps."""
    out = []
    for name in dict.fromkeys(r["planner"] for r in rows):
        mine = [r for r in rows if r["planner"] == name]
        failed = sorted(
            (r for r in mine if r["path_exists"] and not r["success"]),
            key=lambda r: (-r["clutter"], r["run_id"]),
        )
        gaps = sorted(
            (r for r in mine if r["success"] and math.isfinite(r["gap_pct"])),
            key=lambda r: (-r["gap_pct"], r["run_id"]),
        )
        out += (failed + gaps)[:per_planner]
    return out


def _draw_case(ax: Axes, sweep_dir: Path, row: dict[str, Any], colour: str = "#1f77b4") -> None:
    scenario = load_scenario(sweep_dir / "scenarios" / f"{row['scenario']}.toml")
    wsmap = analyse_workspace(scenario, resolution=0.5)
    cmap = ListedColormap([CLASS_COLOURS[c] for c in PointClass])
    h = wsmap.resolution_cm / 2
    ax.imshow(
        wsmap.classes, origin="lower", cmap=cmap, vmin=-0.5, vmax=len(PointClass) - 0.5,
        extent=(wsmap.x[0] - h, wsmap.x[-1] + h, wsmap.y[0] - h, wsmap.y[-1] + h),
        interpolation="nearest",
    )  # fmt: skip
    draw_obstacles(ax, scenario.obstacles)
    xy = path_of(row)  # as the sweep stored it: the report plans nothing
    if len(xy):
        ax.plot(xy[:, 0], xy[:, 1], "-", color=colour, lw=1.5, zorder=5)
    ax.plot(*scenario.start, "g^", ms=6, zorder=6)
    ax.plot(*scenario.goal, "rs", ms=5, zorder=6)
    what = f"gap {row['gap_pct']:.2f}%" if row["success"] else f"failed: {row['failure_reason']}"
    ax.set_title(f"{row['planner']}: {row['scenario']} seed {row['seed']}\n{what}", fontsize=7)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)


def worst_cases_figure(sweep_dir: Path, rows: Sequence[dict[str, Any]]) -> Figure:
    """Each planner's worst runs drawn on their workspace maps (one row per planner)."""
    worst = worst_runs(rows)
    colours = row_colours(rows)
    names = list(dict.fromkeys(r["planner"] for r in worst)) or ["(none)"]
    fig, axes = plt.subplots(
        len(names), WORST_PER_PLANNER, figsize=(3.6 * WORST_PER_PLANNER, 2.2 * len(names)),
        squeeze=False,
    )  # fmt: skip
    for i, name in enumerate(names):
        mine = [r for r in worst if r["planner"] == name]
        for j in range(WORST_PER_PLANNER):
            ax = axes[i][j]
            if j < len(mine):
                _draw_case(ax, sweep_dir, mine[j], colours[name])
            else:
                ax.axis("off")
    fig.suptitle("Worst cases per planner, on their workspace maps (stored paths)", fontsize=9)
    fig.tight_layout()
    return fig


@dataclass(frozen=True)
class ReferenceIssue:
    """One successful run that beats the reference: a row of the reference check.

    Attributes:
        scene: the scenario's name.
        family: the scenario's family.
        planner: the planner's name.
        seed: the run's seed.
        problem: ``"no path"`` (the reference has none), ``"reference failed"`` (the sweep's
            reference run ended otherwise: a timeout, a crash) or ``"shorter"`` (than the
            reference).
        reference: which reference says so: ``"scenario file"`` (the generator's verdict,
            ``path_exists`` and ``reference_length_cm``, the one every gap and success rate
            uses), ``"shortest run"`` (the sweep's own run of the reference planner), or
            ``"scenario file + shortest run"`` when both do (the figures are the file's).
        length_cm: the planner's tip path length [cm].
        reference_length_cm: the reference's length [cm]; NaN where it has no path.
        reference_reason: why the reference has no path, or "".
        difference_cm: reference length minus the planner's [cm] (> tolerance); NaN where the
            reference has no length.
    """

    scene: str
    family: str
    planner: str
    seed: int
    problem: str
    reference: str
    length_cm: float
    reference_length_cm: float
    reference_reason: str
    difference_cm: float


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and math.isfinite(x)


def _num(x: Any) -> float:
    """A length from a row [cm]; NaN where it is missing."""
    return float(x) if isinstance(x, int | float) else math.nan


def _issue(
    row: Mapping[str, Any], problem: str, source: str, ref_len: float, why: str
) -> ReferenceIssue:
    """The reference-check row of a successful run ``row``."""
    length = _num(row.get("length_cm"))
    return ReferenceIssue(
        scene=row["scenario"],
        family=str(row.get("family", "")),
        planner=row["planner"],
        seed=int(row["seed"]),
        problem=problem,
        reference=source,
        length_cm=length,
        reference_length_cm=ref_len,
        reference_reason=why,
        difference_cm=ref_len - length if problem == "shorter" else math.nan,
    )


def reference_check(
    rows: Sequence[Mapping[str, Any]],
    *,
    reasons: Mapping[str, str | None] | None = None,
    tolerance_cm: float = REFERENCE_TOLERANCE_CM,
) -> list[ReferenceIssue]:
    """Every successful run that beats the reference, against two references.

    The scenario file's verdict (each row's ``path_exists`` and ``reference_length_cm``)
    and the sweep's own run of the reference planner (kind ``shortest``; its lowest seed)
    on the same scene. A run beats a reference where the reference has no path, or where
    its ``length_cm`` is shorter than the reference's by more than ``tolerance_cm``. The
    reference run is not checked against itself, but it is against the scenario file.

    Args:
        rows: sweep rows (:func:`harness.sweep.storage.columns`); a missing column counts as empty.
        reasons: per scene, the scenario file's no-path reason; None where the file holds no
            verdict (the generator ran no reference), which skips the scenario-file check of
            that scene's "no path". A scene not given: ``"path_exists = false"``.
        tolerance_cm: how much shorter than the reference a path may be [cm].

    Returns:
        The issues, one per run and problem, sorted by scene, planner, seed and reference.
    """
    reasons = reasons or {}
    ref_names = list(
        dict.fromkeys(r["planner"] for r in rows if r.get("planner_kind") == REFERENCE_KIND)
    )
    ref_name = REFERENCE_KIND if REFERENCE_KIND in ref_names else next(iter(ref_names), None)
    ref_runs: dict[str, Mapping[str, Any]] = {}
    for r in sorted((r for r in rows if r["planner"] == ref_name), key=lambda r: r["seed"]):
        ref_runs.setdefault(r["scenario"], r)
    issues = []
    for r in rows:
        if not r.get("success"):
            continue
        scene, length = r["scenario"], _num(r.get("length_cm"))
        file_len = r.get("reference_length_cm", math.nan)
        if not r.get("path_exists"):
            why = reasons.get(scene, "path_exists = false")
            if why is not None:
                issues.append(_issue(r, "no path", "scenario file", math.nan, why))
        elif _finite(file_len) and file_len - length > tolerance_cm:
            issues.append(_issue(r, "shorter", "scenario file", float(file_len), ""))
        ref = ref_runs.get(scene)
        if ref is None or r["planner"] == ref_name:
            continue
        if not ref.get("success"):
            why = str(ref.get("failure_reason") or "")
            # A timeout or a crash of the reference is no verdict, but still no ground truth.
            problem = "no path" if why.startswith("no_path") else "reference failed"
            issues.append(_issue(r, problem, "shortest run", math.nan, why or "failed"))
        elif _finite(ref.get("length_cm")) and ref["length_cm"] - length > tolerance_cm:
            issues.append(_issue(r, "shorter", "shortest run", float(ref["length_cm"]), ""))
    # Where both references say the same of a run, one row names both (the file's figures).
    merged: dict[tuple[str, str, int, str], ReferenceIssue] = {}
    for i in issues:
        key = (i.scene, i.planner, i.seed, i.problem)
        if key in merged:
            first = merged[key]
            both = f"{first.reference} + {i.reference}"
            merged[key] = dataclasses.replace(first, reference=both)
        else:
            merged[key] = i
    return sorted(merged.values(), key=lambda i: (i.scene, i.planner, i.seed, i.reference))


def reference_check_line(issues: Sequence[ReferenceIssue], path: Path | str | None = None) -> str:
    """The one-line verdict of the reference check, naming its file when ``path`` is given."""
    scenes = len({i.scene for i in issues})
    where = f"; {path}" if path is not None else ""
    return (
        f"reference check: {scenes} scenes where a planner beats the reference "
        f"({len(issues)} rows{where})"
    )


@dataclass(frozen=True)
class ReferenceRuns:
    """How the reference planner's own runs of a sweep went.

    Attributes:
        runs: its runs.
        verdicts: how many ended each way ("path", or a failure status such as
            ``no_path_disconnected``), most first.
        median_ms: median planning time [ms].
        p90_ms: 90th percentile of the planning time [ms].
        max_ms: the longest planning time [ms].
    """

    runs: int
    verdicts: tuple[tuple[str, int], ...]
    median_ms: float
    p90_ms: float
    max_ms: float

    def line(self) -> str:
        """One line: the verdicts and the planning times."""
        told = ", ".join(f"{k} {n}" for k, n in self.verdicts)
        return (
            f"reference planning time: median {self.median_ms:.1f} ms, p90 {self.p90_ms:.1f} ms, "
            f"max {self.max_ms:.1f} ms over {self.runs} runs ({told})"
        )


def reference_runs(rows: Sequence[Mapping[str, Any]]) -> ReferenceRuns | None:
    """The reference planner's verdicts and planning times in a sweep's rows, or None."""
    mine = [r for r in rows if r.get("planner_kind") == REFERENCE_KIND or (
        not r.get("planner_kind") and r["planner"] == REFERENCE_KIND
    )]  # fmt: skip
    if not mine:
        return None
    counts = Counter("path" if r["success"] else str(r["failure_reason"]) for r in mine)
    times = np.array([float(r["planning_time_s"]) for r in mine], dtype=float)
    times = times[np.isfinite(times)] * 1e3
    if not times.size:
        times = np.array([math.nan])
    return ReferenceRuns(
        len(mine),
        tuple(counts.most_common()),
        float(np.median(times)),
        float(np.percentile(times, 90)),
        float(times.max()),
    )


def reference_check_markdown(
    issues: Sequence[ReferenceIssue],
    tolerance_cm: float = REFERENCE_TOLERANCE_CM,
    runs: ReferenceRuns | None = None,
) -> str:
    """The reference check as a Markdown table, with its verdict line first (and, given the
    reference's own runs, their verdicts and planning times)."""
    buf = io.StringIO()
    buf.write("# Reference check\n\n")
    buf.write(reference_check_line(issues) + "\n\n")
    if runs is not None:
        buf.write(runs.line() + "\n\n")
    buf.write(
        f"Every successful run where the reference planner ({REFERENCE_KIND}) has no path, or "
        f"whose tip path is shorter than the reference's by more than {tolerance_cm:g} cm. "
        "'scenario file' is the generator's verdict that every gap and success rate of the "
        "summary uses; 'shortest run' is this sweep's own run of the reference. Difference: "
        "reference length minus the planner's [cm].\n\n"
    )
    if not issues:
        buf.write("None: no planner beats the reference.\n")
        return buf.getvalue()
    header = (
        "scene", "family", "planner", "seed", "what is wrong", "reference", "length [cm]",
        "reference [cm]", "difference [cm]",
    )  # fmt: skip
    table = [
        (
            i.scene, i.family, i.planner, i.seed, i.problem, i.reference, f"{i.length_cm:.4f}",
            i.reference_reason if i.problem != "shorter" else f"{i.reference_length_cm:.4f}",
            _fmt(i.difference_cm, ".4f"),
        )
        for i in issues
    ]  # fmt: skip
    buf.write(_markdown_table(header, "lllrllrrr", table))
    return buf.getvalue()


def reference_check_csv(issues: Sequence[ReferenceIssue]) -> str:
    """The reference check as CSV: a line per issue, a column per field of
    :class:`ReferenceIssue` (floats round-trip)."""
    return _records_csv(ReferenceIssue, issues)


#: Points of the anytime convergence figure's log-spaced time grid.
CONVERGENCE_POINTS = 200


@dataclass(frozen=True)
class ConvergenceBands:
    """One anytime planner's gap to the reference against time, over a sweep's problems.

    Attributes:
        runs: its runs on problems with a path and a reference length (failed runs too).
        q25, median, q75: at each time of the grid, that quantile over those runs of the gap
            of the best path so far [%], shape (T,); +inf where it is not reached (a run with
            no solution yet counts as an infinite gap).
    """

    runs: int
    q25: NDArray[np.float64]
    median: NDArray[np.float64]
    q75: NDArray[np.float64]


def _convergence_runs(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    """The runs of each anytime planner (a successful run of it stored a history) on problems
    with a path and a finite positive reference length (failed runs too), by planner in the
    rows' order."""
    anytime = {str(r["planner"]) for r in rows if r["success"] and len(history_of(r)[0])}
    out: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        ref = _num(r.get("reference_length_cm"))
        if str(r["planner"]) in anytime and r.get("path_exists") and math.isfinite(ref) and ref > 0:
            out.setdefault(str(r["planner"]), []).append(r)
    return out


def convergence_times(
    rows: Sequence[Mapping[str, Any]], points: int = CONVERGENCE_POINTS
) -> NDArray[np.float64]:
    """The common time grid of the anytime convergence figure [s], shape (points,): log
    spaced from the earliest first solution of a successful anytime run to the largest
    planning time of the anytime runs; empty when no successful run stored a history."""
    runs = [r for some in _convergence_runs(rows).values() for r in some]
    firsts = [float(history_of(r)[0][0]) for r in runs if r["success"] and len(history_of(r)[0])]
    if not firsts:
        return np.zeros(0)
    lo = max(min(firsts), 1e-6)
    hi = max([lo, *(float(r["planning_time_s"]) for r in runs if _finite(r["planning_time_s"]))])
    return np.geomspace(lo, max(hi, lo * 1.001), points)


def _quantile_or_inf(sorted_gaps: NDArray[np.float64], q: float) -> NDArray[np.float64]:
    """numpy's linear quantile ``q`` along axis 0 of gaps sorted along it, +inf where the
    order statistic above the quantile's place is infinite."""
    h = (sorted_gaps.shape[0] - 1) * q
    lo, hi = math.floor(h), math.ceil(h)
    a, b = sorted_gaps[lo], sorted_gaps[hi]
    with np.errstate(invalid="ignore"):
        value = a + (h - lo) * (b - a)
    return np.where(np.isfinite(b), value, np.inf)


def convergence_quantiles(
    rows: Sequence[Mapping[str, Any]], times: NDArray[np.float64]
) -> dict[str, ConvergenceBands]:
    """Each anytime planner's quartiles of the gap to the reference of its best path so far.

    Args:
        rows: a sweep's rows; a planner is anytime when a successful run of it stored a
            history.
        times: when to measure [s], shape (T,), on the planners' own clock (since the
            budget started, as ``history_time_s`` and ``planning_time_s``).

    Returns:
        By planner, over its runs on problems with a path: at each time, the gap of a run is
        ``100 * (L / reference_length_cm - 1)`` [%] with ``L`` the length of its last
        history entry at or before that time, +inf before its first one (and for a failed
        run throughout); its 25th, 50th and 75th percentiles (numpy's linear quantile), +inf
        where they fall on or beside an infinite gap, so a median is finite only where more
        than half of the runs have a solution.
    """
    times = np.asarray(times, dtype=float)
    out: dict[str, ConvergenceBands] = {}
    for name, runs in _convergence_runs(rows).items():
        gaps = np.full((len(runs), times.size), np.inf)
        for i, r in enumerate(runs):
            t, lengths = history_of(r)
            if not r["success"] or not t.size:
                continue
            at = np.searchsorted(t, times, side="right") - 1
            known = at >= 0
            ref = float(r["reference_length_cm"])
            gaps[i, known] = 100.0 * (lengths[at[known]] / ref - 1.0)
        ordered = np.sort(gaps, axis=0)
        out[name] = ConvergenceBands(
            len(runs), *(_quantile_or_inf(ordered, q) for q in (0.25, 0.5, 0.75))
        )
    return out


def anytime_convergence_figure(rows: Sequence[dict[str, Any]]) -> Figure:
    """The anytime planners' convergence over the sweep, a panel per planner: its median gap
    to the reference of the best path so far against planning time [s] (log), with the
    interquartile band, where they are reached (:func:`convergence_quantiles`)."""
    times = convergence_times(rows)
    bands = convergence_quantiles(rows, times)
    colours = row_colours(rows)
    if not bands:
        fig, ax = plt.subplots(figsize=(8, 3))
        ax.text(
            0.5, 0.5, "no run of this sweep stored an anytime history\n(no anytime planner "
            "solved a problem with a path)", ha="center", va="center", transform=ax.transAxes,
        )  # fmt: skip
        ax.set_axis_off()
        ax.set_title("Anytime planners' convergence")
        return fig
    cols = min(2, len(bands))
    grid = math.ceil(len(bands) / cols)
    fig, axes = plt.subplots(
        grid, cols, figsize=(5.5 * cols, 2.9 * grid + 0.8), sharex=True, sharey=True, squeeze=False
    )
    top = max(
        [1.0, *(float(np.max(v[np.isfinite(v)])) for b in bands.values() for v in (b.q75, b.median)
                if np.isfinite(v).any())]
    )  # fmt: skip
    for ax, (name, b) in zip(axes.flat, bands.items(), strict=False):
        colour = colours[name]
        both = np.isfinite(b.q25) & np.isfinite(b.q75)
        ax.fill_between(
            times, np.where(both, b.q25, np.nan), np.where(both, b.q75, np.nan),
            where=both, color=colour, alpha=0.25, lw=0, label="quartiles",
        )  # fmt: skip
        median = np.where(np.isfinite(b.median), b.median, np.nan)
        ax.axhline(0.0, color="0.4", lw=0.8, ls="--", zorder=1)  # the reference itself
        ax.plot(times, median, color=colour, lw=2.0, label="median", zorder=3)
        ax.set_title(f"{name} ({b.runs} runs)", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="upper right")
    for ax in axes.flat[len(bands) :]:
        ax.set_axis_off()
    first = axes[0, 0]
    first.set_xscale("log")
    # Linear below 0.1 %: gaps of 0 (the reference itself) and small negative ones show.
    first.set_yscale("symlog", linthresh=0.1, linscale=0.6)
    first.set_ylim(-0.03, 1.3 * top)
    for ax in axes[-1]:
        ax.set_xlabel("planning time since the budget started [s]")
    for ax in axes[:, 0]:
        ax.set_ylabel("gap, best path so far [%]")
    problems = len({r["scenario"] for some in _convergence_runs(rows).values() for r in some})
    fig.suptitle(
        f"Anytime planners' convergence over {problems} problems with a path: gap to the "
        "reference, median and quartiles\n(a run without a solution yet counts as an infinite "
        "gap; a line or band is drawn where it is finite)",
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def _no_path_reasons(sweep_dir: Path, rows: Sequence[Mapping[str, Any]]) -> dict[str, str | None]:
    """The scenario file's no-path reason of each scene whose rows say it has no path."""
    out: dict[str, str | None] = {}
    for scene in dict.fromkeys(r["scenario"] for r in rows if not r.get("path_exists")):
        try:
            text = (sweep_dir / "scenarios" / f"{scene}.toml").read_text(encoding="utf-8")
            g = tomllib.loads(text).get("generated", {})
        except (OSError, tomllib.TOMLDecodeError):
            continue
        if g.get("reference_planner") == "none":
            out[scene] = None  # generated without a reference: no verdict to check
        else:
            out[scene] = str(g.get("no_path_reason") or "path_exists = false")
    return out


@dataclass(frozen=True)
class SweepReport:
    """What :func:`write_report` wrote.

    Attributes:
        written: every file written.
        reference_issues: the rows of the reference check.
        reference_check: the reference check's Markdown file.
    """

    written: list[Path]
    reference_issues: list[ReferenceIssue]
    reference_check: Path
    reference_runs: ReferenceRuns | None = None

    def reference_line(self) -> str:
        """The reference check's verdict in one line (see :func:`reference_check_line`)."""
        return reference_check_line(self.reference_issues, self.reference_check)


#: The figures the findings point to, in the order they are named: (file, caption).
FINDINGS_FIGURES = (
    ("gap_vs_clutter.png", "gap against clutter"),
    ("success_vs_clutter.png", "success against clutter"),
    ("performance_profiles_dolan_more.png", "performance profiles"),
    ("anytime_convergence.png", "anytime convergence"),
    ("worst_cases.png", "hardest scenes"),
)


def write_report(
    sweep_dir: Path, out_dir: Path, *, screenshots: bool = False, readme: Path | None = None
) -> SweepReport:
    """Write the summary table, the reference check, the figures, the findings in words
    (``findings.md``) and ``index.html`` of a sweep to ``out_dir``; with ``screenshots``,
    also headless Chromium's pictures of the HTML report's front page and of the scene of
    the first worst run (``report_front.png``, ``report_scene.png``); with ``readme``, also
    put the findings between that Markdown file's marker lines
    (:func:`harness.sweep.findings.replace_section`), its figure links relative to it.

    Raises:
        SweepError: ``sweep_dir`` holds no sweep.
        BrowserError: ``screenshots`` without a headless Chromium.
        ValueError: ``readme`` lacks the marker lines (checked before anything is written).
    """
    if readme is not None:
        replace_section(readme, "")  # its markers, before anything is written
    rows = read_runs(sweep_dir).to_pylist()
    summaries = summarise(rows)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = str(rows[0]["suite"]) if rows else sweep_dir.name
    written = [
        write_text(
            output_path(out_dir, "summary.md"), summary_markdown(summaries, name, len(rows))
        ),
        write_text(output_path(out_dir, "summary.csv"), summary_csv(summaries)),
    ]
    issues = reference_check(rows, reasons=_no_path_reasons(sweep_dir, rows))
    ref_runs = reference_runs(rows)
    check_md = write_text(
        output_path(out_dir, "reference_check.md"),
        reference_check_markdown(issues, runs=ref_runs),
    )
    written += [
        check_md,
        write_text(output_path(out_dir, "reference_check.csv"), reference_check_csv(issues)),
    ]
    comparisons = paired_comparisons(rows, "gap_pct")
    written += [
        write_text(output_path(out_dir, "pairwise_gap.md"), pairwise_markdown(comparisons)),
        write_text(output_path(out_dir, "pairwise_gap.csv"), pairwise_csv(comparisons)),
    ]
    figures = []
    for fname, caption, fig in (
        (
            "success_vs_clutter.png",
            "Success against clutter, 95% Wilson intervals",
            success_vs_clutter_figure(rows),
        ),
        (
            "gap_vs_clutter.png",
            "Gap to the reference against clutter: median and interquartile band",
            gap_vs_clutter_figure(rows),
        ),
        ("gap_boxplot.png", "Gap to the reference, successful runs", gap_boxplot_figure(rows)),
        (
            "performance_profile.png",
            "Share of problems solved within a planning time",
            performance_profile_figure(rows),
        ),
        (
            "performance_profiles_dolan_more.png",
            "Dolan-More performance profiles: time, length, checks",
            dolan_more_figure(rows),
        ),
        (
            "anytime_convergence.png",
            "Anytime planners' convergence: median gap against time, quartile bands",
            anytime_convergence_figure(rows),
        ),
        (
            "worst_cases.png",
            "Each planner's worst runs, stored paths",
            worst_cases_figure(sweep_dir, rows),
        ),
    ):
        written.append(save_figure(fig, output_path(out_dir, fname)))
        figures.append((caption, written[-1].read_bytes()))
    names, cells = pairwise_cells(comparisons)
    page = html_report(
        sweep_dir,
        rows,
        title=f"Sweep {name}",
        ranking=lambda some: summary_cells(summarise(some)),
        pairwise=(names, cells),
        figures=figures,
    )
    index = write_text(output_path(out_dir, "index.html"), page)
    written.append(index)
    shown = [(f, c) for f, c in FINDINGS_FIGURES if (out_dir / f) in written]
    written.append(
        write_text(output_path(out_dir, "findings.md"), findings_markdown(rows, figures=[
            (c, f) for f, c in shown
        ], heading=f"# Which planner wins where: sweep {name}"))
    )  # fmt: skip
    if readme is not None:
        base = Path(os.path.relpath(out_dir.resolve(), readme.resolve().parent))
        section = findings_markdown(
            rows,
            figures=[(c, (base / f).as_posix()) for f, c in shown],
            heading="### Which planner wins where",
        )
        written.append(write_text(readme, replace_section(readme, section)))
    if screenshots and rows:
        from harness.sweep.browser import load_page

        worst = worst_runs(rows)
        scene = str((worst or rows)[0]["scenario"])
        for fname, fragment in (("report_front.png", ""), ("report_scene.png", f"scene-{scene}")):

            def shoot(tmp: str, at: str = fragment) -> None:
                load_page(index, fragment=at, screenshot=Path(tmp))

            written.append(write_atomic(output_path(out_dir, fname), shoot))
    return SweepReport(written, issues, check_md, ref_runs)
