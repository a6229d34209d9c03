"""The HTML report: self-contained, every link and figure resolving, and tested in a real
browser (Debian's headless Chromium): no console message, the pages shown by the fragment,
the tables sorted by the page's own script, screenshots of the front page and a scene."""

from __future__ import annotations

import base64
import html.parser
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.sweep.browser import load_page
from harness.sweep.generator import generate_scenario
from harness.sweep.storage import SWEEP_FORMAT, path_of, stored_path, write_part
from harness.sweep.suite import load_suite
from tests.harness.sweep.suites import LINE, write_suite

PLANNERS = LINE + 'samples = 51\n[planners.other]\nkind = "line"\nsamples = 31\n'
SCENES = 6


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> tuple[Path, list[dict], Path]:
    """A sweep folder of 6 real scenario files and made-up rows, and its report."""
    tmp = tmp_path_factory.mktemp("html")
    suite = load_suite(write_suite(tmp / "rep.toml", "rep", 5, {"open": 3, "dense": 3}, PLANNERS))
    sweep = tmp / "sweep"
    (sweep / "scenarios").mkdir(parents=True)
    rng = np.random.default_rng(1)
    rows = []
    for family in ("open", "dense"):
        for i in range(SCENES // 2):
            g = generate_scenario(suite, family, i, reference=False)
            (sweep / "scenarios" / f"{g.name}.toml").write_text(g.toml, encoding="utf-8")
            clutter = float(rng.uniform(0, 0.2))  # a scene's, in each of its rows
            for planner in ("line", "other"):
                for seed in range(2):
                    ok = bool(rng.random() < 0.75)
                    steps = rng.uniform(-4, 4, size=(5, 2))
                    path = np.cumsum(steps, axis=0) + np.array([0.0, 25.0])
                    rows.append(
                        {
                            "run_id": f"{g.name}/{planner}/{seed}", "suite": "rep",
                            "scenario": g.name, "family": family, "planner": planner,
                            "seed": seed, "clutter": clutter,
                            "path_exists": True, "success": ok,
                            "failure_reason": "" if ok else "path_rejected",
                            "gap_pct": float(rng.uniform(0, 3)) if ok else float("nan"),
                            "planning_time_s": float(rng.uniform(1e-3, 0.1)),
                            "collision_checks": int(rng.integers(1, 1000)),
                            "path_xy_cm": stored_path(path) if ok else [],
                        }
                    )  # fmt: skip
    (sweep / "sweep.json").write_text(
        json.dumps({"suite": "rep", "format": SWEEP_FORMAT}), encoding="utf-8"
    )
    write_part(sweep / "runs", "part-0.parquet", rows)
    out = tmp / "report"
    assert main(["report", str(sweep), "--out", str(out), "--screenshots"]) == 0
    return sweep, rows, out


class _Links(html.parser.HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.ids: set[str] = set()
        self.hrefs: list[str] = []
        self.images: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(str(a["id"]))
        if tag == "a" and a.get("href"):
            self.hrefs.append(str(a["href"]))
        if tag == "img":
            self.images.append(str(a.get("src")))


def test_every_link_and_figure_of_the_report_resolves_inside_the_one_file(report) -> None:
    sweep, rows, out = report
    page = (out / "index.html").read_text(encoding="utf-8")
    links = _Links()
    links.feed(page)
    assert "http://" not in page.replace("http://www.w3.org/2000/svg", "")
    assert "https://" not in page  # nothing from a network
    fragments = [h[1:] for h in links.hrefs if h.startswith("#")]
    assert {f"scene-{r['scenario']}" for r in rows} <= set(fragments)
    assert all(f in links.ids for f in fragments)
    downloads = [h for h in links.hrefs if h.startswith("data:text/plain;base64,")]
    assert len(downloads) == SCENES
    texts = {base64.b64decode(h.split(",", 1)[1]).decode() for h in downloads}
    assert texts == {p.read_text(encoding="utf-8") for p in (sweep / "scenarios").iterdir()}
    assert not [h for h in links.hrefs if not h.startswith(("#", "data:"))]
    # Every figure the report wrote, inline (not the screenshots of the page itself).
    figures = [p for p in out.glob("*.png") if not p.name.startswith("report_")]
    assert {"anytime_convergence.png", "gap_vs_clutter.png"} <= {p.name for p in figures}
    assert len(links.images) == len(figures) == 7
    for src in links.images:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"


def test_each_scene_map_draws_every_stored_path_of_the_scene(report) -> None:
    _, rows, out = report
    page = (out / "index.html").read_text(encoding="utf-8")
    for scene in {r["scenario"] for r in rows}:
        section = page.split(f"id='scene-{scene}'")[1].split("</section>")[0]
        svg = ET.fromstring(re.search(r"<svg.*?</svg>", section, re.S).group(0))  # well-formed
        drawn = svg.findall("{http://www.w3.org/2000/svg}polyline")
        stored = [path_of(r) for r in rows if r["scenario"] == scene and r["success"]]
        assert len(drawn) == len(stored)
        for line, xy in zip(drawn, stored, strict=True):
            assert len(line.get("points").split()) == len(xy)


def test_the_report_loads_in_chromium_without_a_console_message(report, tmp_path) -> None:
    _, _, out = report
    bad = tmp_path / "bad.html"
    bad.write_text("<script>console.error('boom'); throw new Error('bang');</script>")
    # The check can fail: a page that logs and throws is caught.
    assert len(load_page(bad, dump_dom=True).console) == 2
    front = load_page(out / "index.html", dump_dom=True)
    assert front.console == ()
    assert "Sweep rep" in front.dom


def test_the_fragment_shows_one_page_and_a_table_sorts_by_the_pages_script(report) -> None:
    _, rows, out = report
    scene = rows[0]["scenario"]
    dom = load_page(out / "index.html", fragment=f"scene-{scene}", dump_dom=True).dom
    shown = re.findall(r'<section class="page" id="([^"]+)"(?! hidden)>', dom)
    assert shown == [f"scene-{scene}"]
    # The family's scene table, sorted by clutter by the page itself; as written, it is not.
    family = "dense"

    def clutter_column(fragment: str) -> list[float]:
        dom = load_page(out / "index.html", fragment=fragment, dump_dom=True).dom
        section = dom.split(f'id="family-{family}"')[1].split("</section>")[0]
        scenes_table = section.split("<h2>Scenes</h2>")[1]
        return [float(x) for x in re.findall(r"</a></td><td>([0-9.]+)</td>", scenes_table)]

    as_written = clutter_column(f"family-{family}")
    assert as_written != sorted(as_written)
    clutter = clutter_column(f"family-{family}?sort=clutter")
    assert len(clutter) == SCENES // 2 and clutter == sorted(clutter)
    first = {r["scenario"]: 100 * r["clutter"] for r in rows if r["family"] == family}
    assert sorted(round(v, 1) for v in first.values()) == clutter


def test_the_screenshots_of_the_front_page_and_a_scene_are_written(report) -> None:
    _, _, out = report
    from PIL import Image

    for name in ("report_front.png", "report_scene.png"):
        with Image.open(out / name) as image:
            assert image.size == (1280, 1000)
            # Not blank: a page drawn, with text and a map.
            assert len(image.convert("L").getcolors(maxcolors=1 << 16) or range(99)) > 10


def test_a_planner_has_one_colour_in_the_figures_the_pages_and_the_planner_table(report) -> None:
    from matplotlib.colors import to_hex

    from harness.bench.colours import planner_colour
    from harness.sweep.facets import row_colours
    from harness.sweep.report import dolan_more_figure, performance_profile_figure

    _, rows, out = report
    colours = row_colours(rows)
    assert len(set(colours.values())) == len(colours) == 2
    page = (out / "index.html").read_text(encoding="utf-8")
    for fig in (dolan_more_figure(rows), performance_profile_figure(rows)):
        lines = [line for ax in fig.axes for line in ax.get_lines() if line.get_label()[0] != "_"]
        assert {line.get_label() for line in lines} == set(colours)
        for line in lines:
            name = line.get_label()
            # What the planner table's figure would give it: its kind and options alone.
            assert to_hex(line.get_color()) == colours[name] == planner_colour(name, name)
            assert f"<span style='color:{colours[name]}'>&#9632; {name}</span>" in page
            assert f'stroke="{colours[name]}"' in page
