"""Which planner wins where, in words: the README's section, written from a sweep's rows.

Every sentence is computed from the rows it summarises, with the interval behind it, so that
``make benchmark`` rewrites the section with the run it commits:

- the problems (scenes where the reference found a path) split into *open* ones, where the
  paper's straight line is certified, and *blocked* ones, where it is not. On open problems
  the straight line is the shortest path, so the planners differ there only by the detours
  they take; the blocked ones are where planners are told apart;
- per planner on the blocked problems: success (95% Wilson interval), median gap to the
  reference (95% bootstrap interval) and median planning time;
- the paired verdicts of :func:`harness.sweep.stats.paired_comparisons` (Wilcoxon
  signed-rank, Holm-corrected) on those problems;
- the paper's curves, optimised (``bezier_opt`` and ``nurbs_opt``), against the sampling
  planners (kind ``ompl``).

:func:`replace_section` puts the text between two marker lines of a Markdown file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from harness.sweep.stats import PlannerSummary, paired_comparisons, summarise

__all__ = [
    "BEGIN_MARKER",
    "END_MARKER",
    "blocked_problems",
    "findings_markdown",
    "replace_section",
    "standings",
]

BEGIN_MARKER = "<!-- sweep findings: begin (written by `harness report --readme`) -->"
END_MARKER = "<!-- sweep findings: end -->"
#: The straight-line baseline's kind: a problem it solves is *open*.
LINE_KIND = "line"
#: The kinds of the paper's curves, optimised.
OPTIMISED_CURVE_KINDS = ("bezier_opt", "nurbs_opt")
#: The kind of the sampling planners.
SAMPLING_KIND = "ompl"


def blocked_problems(rows: Sequence[Mapping[str, Any]]) -> tuple[set[str], set[str]]:
    """The problems (scenes with a reference path) split as (open, blocked): open where a run
    of the straight-line planner succeeded. Without a straight-line planner in the rows every
    problem counts as blocked."""
    problems = {str(r["scenario"]) for r in rows if r["path_exists"]}
    line_rows = [r for r in rows if r.get("planner_kind") == LINE_KIND]
    if not line_rows:
        return set(), problems
    open_ = {str(r["scenario"]) for r in line_rows if r["path_exists"] and r["success"]}
    return open_, problems - open_


def standings(rows: Sequence[Mapping[str, Any]], problems: set[str]) -> list[PlannerSummary]:
    """Each planner's summary (:func:`harness.sweep.stats.summarise`) over its runs on
    ``problems``, in the order planners first appear; a planner without such runs is left
    out."""
    return summarise([dict(r) for r in rows if str(r["scenario"]) in problems])


def _kinds(rows: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """Each planner's kind, from its first row."""
    out: dict[str, str] = {}
    for r in rows:
        out.setdefault(str(r["planner"]), str(r.get("planner_kind", "")))
    return out


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:.0f}%"


def _gap(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.2f}%"


def _ms(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    return f"{1e3 * x:.1f} ms" if x < 1.0 else f"{x:.2f} s"


def _success(s: PlannerSummary) -> str:
    return (
        f"{s.successes}/{s.runs} ({_pct(s.ci_low)} to {_pct(s.ci_high)})" if s.runs else "no runs"
    )


def _gap_ci(s: PlannerSummary) -> str:
    if not math.isfinite(s.median_gap_pct):
        return "n/a"
    return f"{_gap(s.median_gap_pct)} ({_gap(s.gap_ci_low)} to {_gap(s.gap_ci_high)})"


def _names(items: Sequence[str]) -> str:
    quoted = [f"`{i}`" for i in items]
    if len(quoted) <= 2:
        return " and ".join(quoted)
    return ", ".join(quoted[:-1]) + " and " + quoted[-1]


def _ranked(group: Sequence[PlannerSummary]) -> list[PlannerSummary]:
    """Most successful first, then the shorter median gap, then the faster."""
    return sorted(
        group,
        key=lambda s: (
            -(s.success_rate if math.isfinite(s.success_rate) else -1.0),
            s.median_gap_pct if math.isfinite(s.median_gap_pct) else math.inf,
            s.median_time_s,
        ),
    )


def findings_markdown(
    rows: Sequence[Mapping[str, Any]],
    *,
    figures: Sequence[tuple[str, str]] = (),
    heading: str = "## Which planner wins where",
) -> str:
    """The section's Markdown, from a sweep's rows.

    Args:
        rows: the sweep's rows (:func:`harness.sweep.storage.read_runs`, as dicts).
        figures: (caption, relative link) of the figures that show the claims, in order.
        heading: the section's heading line.
    """
    suite = str(rows[0]["suite"]) if rows else "(empty)"
    scenes = {str(r["scenario"]) for r in rows}
    planners = list(dict.fromkeys(str(r["planner"]) for r in rows))
    open_, blocked = blocked_problems(rows)
    kinds = _kinds(rows)
    lines = [
        heading,
        "",
        f"*Written by `harness report` from the sweep `{suite}` ({len(rows):,} runs: "
        f"{len(planners)} planners on {len(scenes)} generated scenes), and rewritten by "
        "every report of it (`make benchmark`: the default suite; `make sweep`: the large "
        "one). Intervals are 95%: Wilson for success rates, "
        "percentile bootstrap for medians. Significantly shorter means the Wilcoxon "
        "signed-rank test on the per-scene gaps, Holm-corrected over every pair of planners, "
        "at p < 0.05.*",
        "",
    ]
    if not rows or not (open_ or blocked):
        lines += ["No scene of this sweep has a reference path: nothing to compare.", ""]
        return "\n".join(lines)
    if open_:
        on_open = standings(rows, open_)
        detours = [s for s in on_open if kinds[s.planner] != LINE_KIND and s.median_gap_pct > 0.01]
        text = (
            f"- **Open scenes: the straight line wins.** On {len(open_)} of "
            f"{len(open_) + len(blocked)} scenes with a path the paper's straight line is "
            "collision-free, so it is the shortest path and takes no planning"
        )
        if detours:
            text += "; there the planners that detour most are " + ", ".join(
                f"`{s.planner}` (median {_gap(s.median_gap_pct)} longer)"
                for s in sorted(detours, key=lambda s: -s.median_gap_pct)[:3]
            )
        lines += [text + ".", ""]
    if not blocked:
        lines += ["Every scene with a path is open: the planners are not told apart.", ""]
        return "\n".join(lines)
    hard = _ranked(standings(rows, blocked))
    everywhere = [s for s in hard if s.runs and s.successes == s.runs]
    lines += [
        f"- **Blocked scenes ({len(blocked)}), where the line is not certified**, ranked by "
        "success, then median gap, then median planning time:",
        "",
        "  | planner | success | median gap (95% CI) | median planning time |",
        "  | --- | --- | --- | ---: |",
        *[
            f"  | `{s.planner}` | {_success(s)} | {_gap_ci(s)} | {_ms(s.median_time_s)} |"
            for s in hard
        ],
        "",
    ]
    if everywhere:
        fastest = min(everywhere, key=lambda s: s.median_time_s)
        lines.append(
            f"- **Reliable:** {_names([s.planner for s in everywhere])} certified a path on "
            f"every run of a blocked scene. The fastest of them is `{fastest.planner}` "
            f"(median {_ms(fastest.median_time_s)})."
        )
    failing = [s for s in hard if s.successes < s.runs]
    if failing:
        lines.append(
            "- **Not always:** "
            + "; ".join(f"`{s.planner}` {_success(s)}" for s in failing[-4:])
            + "."
        )
    blocked_rows = [r for r in rows if str(r["scenario"]) in blocked]
    comparisons = paired_comparisons(blocked_rows, "gap_pct")
    wins: dict[str, int] = {}
    losses: dict[str, int] = {}
    for c in comparisons:
        if c.better:
            loser = c.b if c.better == c.a else c.a
            wins[c.better] = wins.get(c.better, 0) + 1
            losses[loser] = losses.get(loser, 0) + 1
    compared = dict.fromkeys([c.a for c in comparisons] + [c.b for c in comparisons])
    unbeaten = [p for p in compared if p not in losses]
    if comparisons and not losses:
        smallest = min(c.p_holm for c in comparisons)
        lines.append(
            f"- **Shortest:** no pair of planners differs significantly in gap on the "
            f"{len(blocked)} blocked scenes ({len(comparisons)} pairs; the smallest "
            f"Holm-adjusted p is {smallest:.2g}): more blocked scenes would tell them apart."
        )
    elif comparisons:
        most = sorted(losses.items(), key=lambda kv: (-kv[1], kv[0]))[:3]
        text = (
            f"- **Shortest:** on the blocked scenes no planner is significantly shorter than "
            f"{_names(unbeaten)}"
            if unbeaten
            else "- **Shortest:** every planner is significantly beaten by another somewhere"
        )
        text += "; the most often significantly longer are " + ", ".join(
            f"`{p}` (against {n} of {len(compared) - 1} others)" for p, n in most
        )
        lines.append(text + ".")
    curves = [s for s in hard if kinds[s.planner] in OPTIMISED_CURVE_KINDS]
    sampling = [s for s in hard if kinds[s.planner] == SAMPLING_KIND]
    if curves and sampling:
        best_curve, best_sampler = _ranked(curves)[0], _ranked(sampling)[0]
        lines.append(
            "- **The paper's curves, optimised, against the sampling planners:** the best "
            f"optimised curve, `{best_curve.planner}`, certified {_success(best_curve)} with "
            f"a median gap of {_gap_ci(best_curve)} in {_ms(best_curve.median_time_s)}; the "
            f"best sampling planner, `{best_sampler.planner}`, {_success(best_sampler)} with "
            f"{_gap_ci(best_sampler)} in {_ms(best_sampler.median_time_s)}."
            + _pair_sentence(comparisons, best_curve.planner, best_sampler.planner)
        )
    lines.append("")
    if figures:
        lines += [
            "The figures: " + " · ".join(f"[{caption}]({link})" for caption, link in figures),
            "",
        ]
    return "\n".join(lines)


def _pair_sentence(comparisons: Sequence[Any], a: str, b: str) -> str:
    for c in comparisons:
        if {c.a, c.b} == {a, b}:
            d = c.median_difference if c.a == a else -c.median_difference
            verdict = (
                f"`{c.better}` is significantly shorter"
                if c.better
                else "neither is significantly shorter"
            )
            return (
                f" On the {c.problems} blocked scenes both solved, `{a}` minus `{b}` is a "
                f"median {d:+.2f} points of gap: {verdict} (Holm p = {c.p_holm:.2g})."
            )
    return ""


def replace_section(path: Path, section: str) -> str:
    """The text of the Markdown file ``path`` with ``section`` between its marker lines.

    Raises:
        ValueError: the file lacks either marker line, or has them out of order (naming the
            file and the marker).
    """
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    stripped = [ln.strip() for ln in lines]
    for marker in (BEGIN_MARKER, END_MARKER):
        if stripped.count(marker) != 1:
            raise ValueError(
                f"{path}: needs the line {marker!r} exactly once (found "
                f"{stripped.count(marker)}), to mark where the sweep findings go"
            )
    begin, end = stripped.index(BEGIN_MARKER), stripped.index(END_MARKER)
    if end < begin:
        raise ValueError(f"{path}: {END_MARKER!r} comes before {BEGIN_MARKER!r}")
    body = section if section.endswith("\n") else section + "\n"
    return "".join(lines[: begin + 1]) + body + "".join(lines[end:])
