"""The sweep report as one self-contained HTML file, ``index.html``, that opens from disk.

Its pages are sections of the one file, shown one at a time by the address's fragment
(``#summary``, ``#family-dense``, ``#scene-dense_00003``); without JavaScript they all show,
one after the other. Nothing is fetched: the figures are inline PNGs, each scene's map is
inline SVG drawn from the scenario file and the paths the sweep stored, each scene's TOML is
inline too (shown, and as a download), and the tables sort by a click on a column's header
(or by ``#summary?sort=COLUMN``) with a few lines of inline script.

- *summary*: the sweep's ranking (:func:`harness.sweep.report.summary_cells`), the paired
  comparisons, the figures, and the families;
- a page per family: its ranking and its scenes, each with its reference length and each
  planner's outcome;
- a page per scene: the map with every planner's stored path, the rows' values, the TOML.
"""

from __future__ import annotations

import base64
import html
import math
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from harness.core.geometry import Circle
from harness.core.scenario import Scenario
from harness.core.scenario_file import load_scenario
from harness.sweep.facets import row_colours
from harness.sweep.storage import path_of

__all__ = ["html_report", "scene_svg"]

_STYLE = """
body { font: 14px/1.45 system-ui, sans-serif; margin: 0 auto; max-width: 1200px; padding: 1em; }
nav a { margin-right: 1em; } h1 { font-size: 1.5em; } h2 { font-size: 1.2em; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: right; }
th { background: #f0f0f0; cursor: pointer; } td:first-child, th:first-child { text-align: left; }
img { max-width: 100%; } .ok { color: #2a7d2a; } .fail { color: #b22; }
pre { background: #f7f7f7; padding: 0.5em; overflow-x: auto; font-size: 12px; }
svg { background: #fff; border: 1px solid #ccc; max-width: 100%; height: auto; }
"""

# Show the section the fragment names (the summary by default); sort a table by a column
# when its header is clicked, or at load by "?sort=COLUMN" after the fragment.
_SCRIPT = """
function show() {
  var h = location.hash.slice(1), q = h.split("?"), id = q[0] || "summary";
  var secs = document.querySelectorAll("section.page");
  if (!document.getElementById(id)) id = "summary";
  for (var i = 0; i < secs.length; i++) secs[i].hidden = secs[i].id !== id;
  var m = /sort=([A-Za-z0-9_-]+)/.exec(q[1] || "");
  if (m) {
    var th = document.querySelector("#" + id + " th[data-col='" + m[1] + "']");
    if (th) sortBy(th, false);
  }
  window.scrollTo(0, 0);
}
function key(td) {
  var v = td.getAttribute("data-v"), t = v === null ? td.textContent : v;
  var x = parseFloat(t.replace(/,/g, ""));
  return isNaN(x) ? t : x;
}
function sortBy(th, toggle) {
  var table = th.closest("table"), body = table.tBodies[0], k = th.cellIndex;
  var down = toggle && th.getAttribute("data-dir") === "up";
  th.setAttribute("data-dir", down ? "down" : "up");
  var rows = Array.prototype.slice.call(body.rows);
  rows.sort(function (a, b) {
    var x = key(a.cells[k]), y = key(b.cells[k]);
    var c = typeof x === typeof y ? (x < y ? -1 : x > y ? 1 : 0) : (typeof x === "number" ? -1 : 1);
    return down ? -c : c;
  });
  rows.forEach(function (r) { body.appendChild(r); });
}
document.addEventListener("click", function (e) {
  if (e.target.tagName === "TH" && e.target.closest("table.sortable")) sortBy(e.target, true);
});
window.addEventListener("hashchange", show);
document.addEventListener("DOMContentLoaded", show);
"""


def _e(x: object) -> str:
    return html.escape(str(x), quote=True)


def _num(x: Any, spec: str) -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return _e(x)
    return "n/a" if not math.isfinite(v) else format(v, spec)


def _table(
    header: Sequence[str],
    rows: Sequence[Sequence[object]],
    *,
    keys: Sequence[str] | None = None,
    raw: bool = False,
) -> str:
    """A sortable table; ``keys`` names the columns (``data-col``, for ``?sort=``); cells are
    escaped unless ``raw`` (then they are HTML already)."""
    keys = keys or [re.sub(r"[^A-Za-z0-9_-]+", "_", h).strip("_") for h in header]
    cols = zip(header, keys, strict=True)
    head = "".join(f'<th data-col="{_e(k)}">{_e(h)}</th>' for h, k in cols)
    body = "".join(
        "<tr>" + "".join(f"<td>{c if raw else _e(c)}</td>" for c in row) + "</tr>" for row in rows
    )
    return f'<table class="sortable"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def scene_svg(
    scenario: Scenario, paths: Mapping[str, Any], colour: Callable[[str], str], size: int = 560
) -> str:
    """The scene from above as SVG: the arm's reach, the obstacles, start (triangle) and goal
    (square), and each planner's tip path (N, 2) [cm] in its colour."""
    (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    scale = size / (x1 - x0)
    height = round((y1 - y0) * scale)

    def pt(x: float, y: float) -> str:  # cm to SVG pixels, y up
        return f"{(x - x0) * scale:.1f},{(y1 - y) * scale:.1f}"

    reach = sum(scenario.arm.link_lengths) * scale
    base = pt(0.0, 0.0).split(",")
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{height}" '
        f'viewBox="0 0 {size} {height}" role="img" aria-label="{_e(scenario.name)}">',
        f'<circle cx="{base[0]}" cy="{base[1]}" r="{reach:.1f}" fill="#eef4ff" stroke="#99b"/>',
    ]
    for ob in scenario.obstacles:
        prim = ob.primitive
        if isinstance(prim, Circle):
            c = pt(*prim.center).split(",")
            parts.append(
                f'<circle cx="{c[0]}" cy="{c[1]}" r="{prim.radius * scale:.1f}" fill="#888"/>'
            )
        else:
            points = " ".join(pt(x, y) for x, y in prim.vertices)
            parts.append(f'<polygon points="{points}" fill="#888"/>')
    for name, xy in paths.items():
        if len(xy) < 2:
            continue
        points = " ".join(pt(float(x), float(y)) for x, y in xy)
        parts.append(
            f'<polyline points="{points}" fill="none" stroke="{colour(name)}" '
            f'stroke-width="2" stroke-opacity="0.85"><title>{_e(name)}</title></polyline>'
        )
    s, g = pt(*scenario.start).split(","), pt(*scenario.goal).split(",")
    sx, sy = float(s[0]), float(s[1])
    parts.append(
        f'<polygon points="{sx:.1f},{sy - 7:.1f} {sx - 6:.1f},{sy + 5:.1f} {sx + 6:.1f},'
        f'{sy + 5:.1f}" fill="#2a2"><title>start</title></polygon>'
    )
    parts.append(
        f'<rect x="{float(g[0]) - 5:.1f}" y="{float(g[1]) - 5:.1f}" width="10" height="10" '
        'fill="#c22"><title>goal</title></rect>'
    )
    parts.append("</svg>")
    return "".join(parts)


def _outcome(r: Mapping[str, Any]) -> str:
    if r["success"]:
        return f'<span class="ok">{_num(r["gap_pct"], ".2f")}%</span>'
    return f'<span class="fail">{_e(r["failure_reason"] or "failed")}</span>'


def html_report(
    sweep_dir: Path,
    rows: Sequence[dict[str, Any]],
    *,
    title: str,
    ranking: Callable[[Sequence[dict[str, Any]]], tuple[Sequence[str], Sequence[Sequence[str]]]],
    pairwise: tuple[Sequence[str], Mapping[tuple[str, str], str]],
    figures: Sequence[tuple[str, bytes]],
) -> str:
    """The report's HTML: ``rows`` (the sweep's), its scenario files under
    ``sweep_dir/scenarios``, ``ranking`` (the summary's columns and formatted rows of some
    rows, :func:`harness.sweep.report.summary_cells`), ``pairwise`` (the paired
    comparisons' planners and (row, column) cells) and ``figures`` ((caption, PNG bytes),
    inline)."""
    names = list(dict.fromkeys(str(r["planner"]) for r in rows))
    pair_names, pair_cells = pairwise
    pairwise_table = _table(
        ["", *pair_names],
        [
            (r, *["-" if r == c else pair_cells.get((r, c), "") for c in pair_names])
            for r in pair_names
        ],
    )

    colours = row_colours(rows)

    def colour(name: str) -> str:
        return colours.get(name, "#000000")

    families = list(dict.fromkeys(str(r["family"]) for r in rows))
    scenes = list(dict.fromkeys(str(r["scenario"]) for r in rows))
    by_scene: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_scene.setdefault(str(r["scenario"]), []).append(r)

    out = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{_e(title)}</title><style>{_STYLE}</style><script>{_SCRIPT}</script></head>",
        "<body><nav><a href='#summary'>summary</a>",
        *[f"<a href='#family-{_e(f)}'>{_e(f)}</a>" for f in families],
        "</nav>",
        # The summary.
        f"<section class='page' id='summary'><h1>{_e(title)}</h1>",
        f"<p>{len(rows):,} runs: {len(names)} planners on {len(scenes)} scenes of "
        f"{len(families)} families. Click a column's header to sort by it.</p>",
        "<h2>Ranking</h2>",
        "<p>Success over the problems where the reference found a path (95% Wilson "
        "interval); the gap to the reference over successful runs (95% bootstrap interval "
        "of the median); planning time and checks over every run.</p>",
        _table(*ranking(rows)),
        "<h2>Paired comparisons of the gap</h2>",
        "<p>Row against column on the problems both solved: the median of row minus column "
        "[%] (lower is better), <em>better</em> or <em>worse</em> where the Wilcoxon "
        "signed-rank test after Holm's correction over every pair gives p &lt; 0.05.</p>",
        pairwise_table,
        "<h2>Figures</h2>",
        *[
            f"<figure><img alt='{_e(cap)}' src='data:image/png;base64,"
            f"{base64.b64encode(png).decode()}'><figcaption>{_e(cap)}</figcaption></figure>"
            for cap, png in figures
        ],
        "<h2>Families</h2><ul>",
        *[f"<li><a href='#family-{_e(f)}'>{_e(f)}</a></li>" for f in families],
        "</ul></section>",
    ]
    for f in families:
        mine = [r for r in rows if r["family"] == f]
        fscenes = list(dict.fromkeys(str(r["scenario"]) for r in mine))
        table: list[list[str]] = []
        for sc in fscenes:
            srows = by_scene[sc]
            first = srows[0]
            cells = [
                f"<a href='#scene-{_e(sc)}'>{_e(sc)}</a>",
                _num(first["clutter"] * 100, ".1f"),
                _e(first.get("obstacle_count", "")),
                "yes" if first["path_exists"] else "no",
                _num(first.get("reference_length_cm", math.nan), ".3f"),
            ]
            for p in names:
                runs = [r for r in srows if r["planner"] == p]
                cells.append(" ".join(_outcome(r) for r in runs) or "-")
            table.append(cells)
        header = ["scene", "clutter [%]", "obstacles", "path", "reference [cm]", *names]
        keys = ["scene", "clutter", "obstacles", "path", "reference", *names]
        out += [
            f"<section class='page' id='family-{_e(f)}'><h1>Family {_e(f)}</h1>",
            f"<p>{len(mine):,} runs on {len(fscenes)} scenes.</p>",
            _table(*ranking(mine)),
            "<h2>Scenes</h2><p>Each planner's gap to the reference [%] per seed, or why it "
            "failed.</p>",
            _table(header, table, keys=keys, raw=True),
            "</section>",
        ]
    for sc in scenes:
        toml_path = sweep_dir / "scenarios" / f"{sc}.toml"
        text = toml_path.read_text(encoding="utf-8")
        scenario = load_scenario(toml_path)
        srows = by_scene[sc]
        paths = {f"{r['planner']} seed {r['seed']}": xy for r in srows if len(xy := path_of(r)) > 1}
        svg = scene_svg(scenario, paths, lambda label: colour(label.split(" seed ")[0]))
        legend = "".join(f"<span style='color:{colour(p)}'>&#9632; {_e(p)}</span> " for p in names)
        header = [
            "planner", "seed", "outcome", "length [cm]", "gap [%]", "clearance [cm]",
            "time [ms]", "checks", "motion [s]", "torque margin",
        ]  # fmt: skip
        scene_table = [
            (
                f"<span style='color:{colour(str(r['planner']))}'>{_e(r['planner'])}</span>",
                _e(r["seed"]),
                _outcome(r),
                _num(r.get("length_cm"), ".3f"),
                _num(r.get("gap_pct"), ".3f"),
                _num(r.get("min_clearance_cm"), ".3f"),
                _num(1e3 * float(r.get("planning_time_s", math.nan)), ".2f"),
                _e(r.get("collision_checks", "")),
                _num(r.get("motion_time_s"), ".3f"),
                _num(r.get("torque_margin"), ".2f"),
            )
            for r in srows
        ]
        first = srows[0]
        toml_b64 = base64.b64encode(text.encode("utf-8")).decode()
        out += [
            f"<section class='page' id='scene-{_e(sc)}'><h1>Scene {_e(sc)}</h1>",
            f"<p><a href='#family-{_e(first['family'])}'>family {_e(first['family'])}</a>: "
            f"clutter {_num(first['clutter'] * 100, '.1f')}%, reference "
            f"{_num(first.get('reference_length_cm', math.nan), '.3f')} cm. "
            f"<a download='{_e(sc)}.toml' href='data:text/plain;base64,{toml_b64}'>"
            f"{_e(sc)}.toml</a></p>",
            svg,
            f"<p>{legend}</p>",
            _table(header, scene_table, raw=True),
            f"<details><summary>{_e(sc)}.toml</summary><pre>{_e(text)}</pre></details>",
            "</section>",
        ]
    out.append("</body></html>")
    return "\n".join(out)
