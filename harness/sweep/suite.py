"""Scenario families: a seeded, deterministic generator of ordinary scenario files, and suites.

A suite is a small TOML file naming families, a count for each, a seed and the planner tables
every generated scenario carries::

    format = 1
    name = "default"
    seed = 20261214
    [families.sparse]
    count = 40
    [planners.line]
    kind = "line"

Scenario ``i`` of family ``F`` is drawn from its own random stream, seeded by (suite seed,
family name, i), so the same suite gives byte-identical files on every run and machine, and
adding a family leaves the others unchanged. Each file is a plain scenario (``python -m
harness plan FILE`` replays it alone) with a ``[generated]`` table: the family and its
parameters, whether a path exists and the reference length from the reference planner.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from harness.core.errors import InputFileError, ScenarioError
from harness.core.fields import Fields, is_plain_name
from harness.core.geometry import Circle, ConvexPolygon, Obstacle, Rectangle
from harness.core.kinematics import Arm
from harness.core.scenario import Scenario, WorkspaceBounds
from harness.core.scenario_file import parse_scenario, read_toml_file
from harness.core.workspace import PointClass, analyse_workspace, classify_points

__all__ = [
    "FAMILIES",
    "Family",
    "GeneratedScenario",
    "Reference",
    "Suite",
    "SuiteError",
    "check_suite_planners",
    "generate_scenario",
    "load_suite",
    "reference_path",
    "scenario_toml",
]

SUITE_FORMAT = 1
#: Most scenarios one suite may generate.
MAX_SUITE_SCENARIOS = 100_000
#: The arm of the paper, as in ``scenarios/case1.toml``: l1 = 30 cm, l2 = 20 cm, the elbow
#: limited to |theta2| <= acos(-0.75) so that the inner forbidden zone is 20 cm.
ELBOW_LIMIT_RAD = math.acos(-0.75)
REACH_CM = 50.0
INNER_CM = 20.0
#: Reachable area inside the workspace rectangle (upper half annulus) [cm^2]: the clutter
#: level is the obstacles' total area over this.
REACHABLE_AREA_CM2 = 0.5 * math.pi * (REACH_CM**2 - INNER_CM**2)
#: Start and goal lie at least this far apart [cm].
MIN_START_GOAL_CM = 25.0
#: Start and goal keep at least this clearance from every obstacle [cm].
ENDPOINT_CLEARANCE_CM = 0.5
MAX_ATTEMPTS = 200
#: The reference planner's budget [s]: generous, so that "no path" means none exists (the
#: first call in a process also compiles its kernel).
REFERENCE_BUDGET_S = 60.0


class SuiteError(InputFileError):
    """A suite file is unreadable or one of its fields is invalid."""


@dataclass(frozen=True)
class Family:
    """How one family draws its scenarios; every range is inclusive and drawn uniformly.

    Attributes:
        name: the family's name in suite files.
        description: one sentence.
        obstacles: (min, max) number of obstacles.
        size_cm: (min, max) obstacle size: a circle's radius, half a rectangle's longer side,
            a polygon's circumradius [cm].
        shapes: obstacle shapes drawn from, each equally likely.
        link_radius_cm: (min, max) link radius [cm].
        elbows: IK branches drawn from.
    """

    name: str
    description: str
    obstacles: tuple[int, int]
    size_cm: tuple[float, float]
    shapes: tuple[str, ...] = ("circle",)
    link_radius_cm: tuple[float, float] = (0.0, 0.0)
    elbows: tuple[str, ...] = ("elbow-up",)


_MIXED = ("circle", "rectangle", "polygon")
FAMILIES: Mapping[str, Family] = {
    f.name: f
    for f in (
        Family("open", "one to three small discs, line links", (1, 3), (2.0, 5.0)),
        Family("sparse", "three to six mixed shapes", (3, 6), (2.0, 5.0), _MIXED, (0.0, 0.5),
               ("elbow-up", "elbow-down")),
        Family("cluttered", "seven to twelve mixed shapes", (7, 12), (1.5, 4.0), _MIXED,
               (0.0, 1.0), ("elbow-up", "elbow-down")),
        Family("dense", "twelve to twenty small mixed shapes", (12, 20), (1.0, 3.0), _MIXED,
               (0.0, 0.5), ("elbow-up", "elbow-down")),
        Family("rectangles", "three to eight rotated rectangles", (3, 8), (2.0, 6.0),
               ("rectangle",), (0.0, 0.5), ("elbow-up", "elbow-down")),
        Family("polygons", "three to eight convex polygons", (3, 8), (2.0, 6.0), ("polygon",),
               (0.0, 0.5), ("elbow-up", "elbow-down")),
        Family("thick_links", "three to six discs, links 1 to 2.5 cm in radius", (3, 6),
               (2.0, 4.0), ("circle",), (1.0, 2.5), ("elbow-up", "elbow-down")),
    )
}  # fmt: skip


@dataclass(frozen=True)
class Suite:
    """A suite file: which families, how many scenarios of each, the seed, the planners.

    Attributes:
        name: the suite's name (a plain word).
        description: one sentence.
        seed: the suite seed, 0 <= seed < 2**63.
        counts: (family name, count) pairs in file order.
        planners: the ``[planners.NAME]`` tables every scenario carries, as TOML gave them.
        source: the file it was read from.
        digest: SHA-256 of the file's bytes.
    """

    name: str
    description: str
    seed: int
    counts: tuple[tuple[str, int], ...]
    planners: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    source: Path | None = None
    digest: str = ""

    @property
    def total(self) -> int:
        """Number of scenarios the suite generates."""
        return sum(n for _, n in self.counts)

    def members(self) -> list[tuple[str, int]]:
        """(family, index) of every scenario, in suite order."""
        return [(fam, i) for fam, n in self.counts for i in range(n)]


def load_suite(path: str | Path) -> Suite:
    """Read and check a suite file.

    The suite is checked whole, before anything is generated: the file keeps the limits of
    a scenario file (size, nesting), and every planner table is built as a generated
    scenario will carry it (:func:`check_suite_planners`).

    Raises:
        SuiteError: naming the file, the field and the value: unreadable, too large, nested
            too deeply or not TOML, an unknown family (the known ones are listed), a count
            <= 0, a seed that is not a whole number from 0 to 2**63 - 1, a planner name that
            is not a plain word, an unknown planner kind, or any bad planner option.
    """
    path = Path(path)
    raw, data = read_toml_file(path, error=SuiteError, what="a suite is a few lines of TOML")
    from planners import planner_class

    top = Fields(data, file=path, error=SuiteError)
    if top.integer("format") != SUITE_FORMAT:
        top.fail("format", f"this planar2r reads suite format {SUITE_FORMAT}", data["format"])
    name = top.string("name")
    if not is_plain_name(name):
        top.fail("name", "must be a word of 1 to 64 ASCII letters, digits, '-' or '_'", name)
    description = top.string("description", "")
    seed = top.raw("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        top.fail("seed", "must be a whole number from 0 to 2**63 - 1", seed)
    fam_f = top.table("families")
    counts = []
    for fam in fam_f.data:
        if fam not in FAMILIES:
            fam_f.fail(fam, f"unknown family; known families: {', '.join(FAMILIES)}", fam)
        f = fam_f.table(fam)
        counts.append((fam, f.integer("count", minimum=1, maximum=MAX_SUITE_SCENARIOS)))
        f.finish()
    if not counts:
        top.fail("families", "at least one [families.NAME] table is needed")
    total = sum(n for _, n in counts)
    if total > MAX_SUITE_SCENARIOS:
        fam_f.fail("", f"asks for {total:,} scenarios; at most {MAX_SUITE_SCENARIOS:,}")
    plan_f = top.table("planners")
    planners = {}
    for pname in plan_f.data:
        if not is_plain_name(pname):
            plan_f.fail(pname, "a planner name must be a plain word", pname)
        pf = plan_f.table(pname)
        kind = pf.data.get("kind", pname)
        try:
            planner_class(str(kind))
        except KeyError as e:
            pf.fail("kind", str(e.args[0]), kind)
        planners[pname] = dict(pf.data)
    if not planners:
        top.fail("planners", "at least one [planners.NAME] table is needed")
    top.finish()
    suite = Suite(
        name=name,
        description=description,
        seed=int(seed),
        counts=tuple(counts),
        planners=planners,
        source=path,
        digest=hashlib.sha256(raw).hexdigest(),
    )
    check_suite_planners(suite)
    return suite


def check_suite_planners(suite: Suite) -> None:
    """Build every planner table of the suite against a probe: its first family's first
    scenario, drawn as the sweep will draw it but without the reference planner.

    A bad option (an unknown key, a value out of bounds) is then found before any scenario
    is generated, and named in the suite file: the ``planners.NAME.KEY`` of a scenario is
    the same path in the suite.

    Raises:
        SuiteError: naming the suite file, the planner's field and the value.
    """
    from planners import build_planner

    family = suite.counts[0][0]
    probe = generate_scenario(suite, family, 0, reference=False)
    scenario = parse_scenario(tomllib.loads(probe.toml), file=suite.source)
    for name in suite.planners:
        try:
            build_planner(scenario, name)
        except ScenarioError as e:
            raise SuiteError(suite.source, e.field, e.message, value=e.value) from None


@dataclass(frozen=True)
class Reference:
    """What the reference planner says about a scenario.

    Attributes:
        exists: whether a collision-free path exists.
        length_cm: the reference (shortest) tip path length [cm]; NaN when no path exists or
            the reference planner is not available.
        planner: which reference answered: ``"shortest"``, or ``"grid-connectivity"`` (the
            acceptable region's connected components at 1 cm, existence only).
        reason: the no-path reason, why the reference planner failed, or "".
    """

    exists: bool
    length_cm: float
    planner: str
    reason: str = ""


def _free_components(scenario: Scenario) -> tuple[Any, Callable[[np.ndarray], np.ndarray]]:
    """Labels of the acceptable grid's 8-connected components at 1 cm, and a point labeller.

    The labeller maps tip points of shape (N, 2) [cm] to the label of the nearest grid
    node, 0 where that node is not acceptable.
    """
    from scipy import ndimage

    wsmap = analyse_workspace(scenario, resolution=1.0)
    free = wsmap.classes == PointClass.ACCEPTABLE
    labels, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=int))
    x0, y0, res = wsmap.x[0], wsmap.y[0], wsmap.resolution_cm

    def label_of(xy: np.ndarray) -> np.ndarray:
        ix = np.clip(np.rint((xy[:, 0] - x0) / res).astype(int), 0, wsmap.x.size - 1)
        iy = np.clip(np.rint((xy[:, 1] - y0) / res).astype(int), 0, wsmap.y.size - 1)
        return np.asarray(labels[iy, ix])

    return labels, label_of


def _grid_connected(scenario: Scenario) -> bool:
    """Whether start and goal lie in one component of the acceptable grid (1 cm)."""
    _, label_of = _free_components(scenario)
    lab = label_of(np.array([scenario.start, scenario.goal]))
    return bool(lab[0] and lab[0] == lab[1])


def reference_path(scenario: Scenario) -> Reference:
    """The reference planner's verdict: does a path exist, and how long is the shortest one.

    The one place the generator calls the reference planner ``shortest`` (issue 8); where
    that planner is not installed, existence comes from the acceptable grid's connectivity
    and the length is NaN.
    """
    from planners import NoPath, PlanningError, planner_class
    from planners.warmup import warm_kernels

    try:
        cls = planner_class("shortest")
    except KeyError:
        exists = _grid_connected(scenario)
        return Reference(exists, math.nan, "grid-connectivity", "" if exists else "disconnected")
    planner = cls.from_fields("reference", Fields({}, file=scenario.source, path="reference"))
    warm_kernels([planner.kind])  # numba's compilation stays out of the reference's budget
    try:
        solution = planner.solve(scenario, budget_s=REFERENCE_BUDGET_S, seed=0)
    except NoPath as e:
        return Reference(False, math.nan, "shortest", e.reason)
    except PlanningError as e:
        # The reference failed on its own terms: existence from the grid, no length.
        exists = _grid_connected(scenario)
        return Reference(exists, math.nan, "grid-connectivity", f"shortest failed: {e}"[:200])
    xy = solution.path.xy
    return Reference(True, float(np.hypot(*np.diff(xy, axis=0).T).sum()), "shortest")


def _rng(seed: int, family: str, index: int) -> np.random.Generator:
    # crc32, not hash(): Python salts str hashes per process.
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(family.encode()), index]))


def _draw_obstacle(rng: np.random.Generator, family: Family) -> dict[str, Any]:
    shape = str(family.shapes[int(rng.integers(len(family.shapes)))])
    r = math.sqrt(rng.uniform((INNER_CM - 5.0) ** 2, (REACH_CM + 2.0) ** 2))
    phi = rng.uniform(0.0, math.pi)
    c = [round(r * math.cos(phi), 3), round(r * math.sin(phi), 3)]
    size = round(float(rng.uniform(*family.size_cm)), 3)
    if shape == "circle":
        return {"shape": "circle", "center": c, "radius": size}
    if shape == "rectangle":
        aspect = rng.uniform(0.3, 1.0)
        return {
            "shape": "rectangle",
            "center": c,
            "size": [round(2.0 * size, 3), round(2.0 * size * aspect, 3)],
            "angle": round(float(rng.uniform(0.0, math.pi)), 4),
        }
    n = int(rng.integers(4, 8))
    # Points on a circle in angular order, at least 0.4 rad apart, make a convex polygon.
    gaps = 0.4 + rng.dirichlet(np.ones(n)) * (2.0 * math.pi - 0.4 * n)
    angles = rng.uniform(0.0, 2.0 * math.pi) + np.cumsum(gaps)
    verts = [
        [round(c[0] + size * math.cos(a), 3), round(c[1] + size * math.sin(a), 3)] for a in angles
    ]
    return {"shape": "polygon", "vertices": verts}


def _area(ob: Mapping[str, Any]) -> float:
    if ob["shape"] == "circle":
        return math.pi * ob["radius"] ** 2
    if ob["shape"] == "rectangle":
        return float(ob["size"][0] * ob["size"][1])
    v = np.asarray(ob["vertices"])
    return 0.5 * abs(
        float(np.dot(v[:, 0], np.roll(v[:, 1], -1)) - np.dot(v[:, 1], np.roll(v[:, 0], -1)))
    )


def _endpoints(
    scenario: Scenario, rng: np.random.Generator
) -> tuple[list[float], list[float]] | None:
    """A start and a goal drawn from the acceptable region, far enough apart, or None."""
    n = 256
    r = np.sqrt(rng.uniform((INNER_CM + 0.5) ** 2, (REACH_CM - 0.5) ** 2, n))
    phi = rng.uniform(0.02, math.pi - 0.02, n)
    xy = np.round(np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1), 3)
    found = classify_points(scenario, xy)
    ok = (found.classes == PointClass.ACCEPTABLE) & (found.min_clearance > ENDPOINT_CLEARANCE_CM)
    # The goal is drawn from the start's component of the free grid: most problems have a
    # path, and the reference planner still has the last word on whether one exists.
    _, label_of = _free_components(scenario)
    lab = label_of(xy)
    ok &= lab > 0
    cands, lab = xy[ok], lab[ok]
    if len(cands) < 2:
        return None
    start = cands[0]
    far = (np.hypot(*(cands - start).T) >= MIN_START_GOAL_CM) & (lab == lab[0])
    if not far.any():
        return None
    goal = cands[int(np.argmax(far))]
    return [float(v) for v in start], [float(v) for v in goal]


def _scenario_data(
    name: str,
    family: Family,
    rng: np.random.Generator,
    planners: Mapping[str, Mapping[str, Any]],
) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """One draw of a scenario's data and its family parameters, or None if no endpoints fit."""
    count = int(rng.integers(family.obstacles[0], family.obstacles[1] + 1))
    obstacles = [_draw_obstacle(rng, family) for _ in range(count)]
    link_radius = round(float(rng.uniform(*family.link_radius_cm)), 3)
    elbow = str(family.elbows[int(rng.integers(len(family.elbows)))])
    data: dict[str, Any] = {
        "format": 1,
        "name": name,
        "description": f"Generated: family {family.name} ({family.description}).",
        "arm": {
            "link_lengths": [30.0, 20.0],
            "link_radius": link_radius,
            "configuration": elbow,
            "shoulder_limits": [0.0, math.pi],
            "elbow_limits": [-ELBOW_LIMIT_RAD, ELBOW_LIMIT_RAD],
            "max_velocity": [1.0, 1.5],
            "max_acceleration": [2.0, 3.0],
        },
        "workspace": {"x_range": [-50.0, 50.0], "y_range": [0.0, 50.0]},
        "task": {"start": [0.0, 0.0], "goal": [0.0, 0.0]},
        "obstacles": obstacles,
        "planners": {k: dict(v) for k, v in planners.items()},
    }
    probe = _probe(data)
    ends = _endpoints(probe, rng)
    if ends is None:
        return None
    data["task"] = {"start": ends[0], "goal": ends[1]}
    params = {
        "family": family.name,
        "obstacle_count": count,
        "clutter": round(sum(_area(o) for o in obstacles) / REACHABLE_AREA_CM2, 6),
        "shapes": ",".join(sorted({o["shape"] for o in obstacles})),
        "link_radius_cm": link_radius,
        "elbow": elbow,
    }
    return data, params


def _probe(data: Mapping[str, Any]) -> Scenario:
    """The scenario of ``data`` before its endpoints are known, to classify candidates."""
    a = data["arm"]
    arm = Arm(
        link_lengths=tuple(a["link_lengths"]),
        link_radius=a["link_radius"],
        shoulder_limits=tuple(a["shoulder_limits"]),
        elbow_limits=tuple(a["elbow_limits"]),
        elbow=a["configuration"],
        max_velocity=tuple(a["max_velocity"]),
        max_acceleration=tuple(a["max_acceleration"]),
    )
    obstacles: list[Obstacle] = []
    for o in data["obstacles"]:
        if o["shape"] == "circle":
            obstacles.append(Circle(tuple(o["center"]), o["radius"]))
        elif o["shape"] == "rectangle":
            obstacles.append(Rectangle(tuple(o["center"]), tuple(o["size"]), o["angle"]))
        else:
            obstacles.append(ConvexPolygon(tuple(tuple(v) for v in o["vertices"])))
    return Scenario("probe", "", arm, WorkspaceBounds(), (0.0, 35.0), (0.0, 35.0), tuple(obstacles))


@dataclass(frozen=True)
class GeneratedScenario:
    """One generated scenario file's contents.

    Attributes:
        name: the scenario name, ``FAMILY_INDEX``.
        family: its family.
        index: its index within the family.
        toml: the file's text.
        generated: its ``[generated]`` table.
    """

    name: str
    family: str
    index: int
    toml: str
    generated: Mapping[str, str | float | int | bool]


def generate_scenario(
    suite: Suite, family: str, index: int, *, reference: bool = True
) -> GeneratedScenario:
    """Draw scenario ``index`` of ``family`` for ``suite``, deterministically.

    Args:
        suite: the suite (its seed and planner tables are used).
        family: a name of :data:`FAMILIES`.
        index: 0-based index within the family.
        reference: run the reference planner (False records ``path_exists`` as unknown: for
            tests of the drawing alone).

    Raises:
        KeyError: unknown family.
        RuntimeError: no acceptable start and goal after many draws (a family too dense).
    """
    fam = FAMILIES[family]
    rng = _rng(suite.seed, family, index)
    name = f"{family}_{index:05d}"
    drawn = None
    draws = 0
    while drawn is None:
        if draws == MAX_ATTEMPTS:
            raise RuntimeError(
                f"family {family}: no acceptable start and goal in {MAX_ATTEMPTS} draws"
            )
        draws += 1
        drawn = _scenario_data(name, fam, rng, suite.planners)
    data, params = drawn
    scenario = parse_scenario(data, file=f"<{name}>")
    ref = reference_path(scenario) if reference else Reference(False, math.nan, "none", "unknown")
    generated: dict[str, str | float | int | bool] = {
        "suite": suite.name,
        "suite_seed": suite.seed,
        "index": index,
        "draws": draws,
        **params,
        "path_exists": ref.exists,
        "reference_length_cm": ref.length_cm,
        "reference_planner": ref.planner,
        "no_path_reason": ref.reason,
    }
    data["generated"] = generated
    return GeneratedScenario(name, family, index, scenario_toml(data), generated)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=True)
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, Sequence):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _toml_table(lines: list[str], header: str, table: Mapping[str, Any]) -> None:
    lines.append(f"\n[{header}]" if header else "")
    for k, v in table.items():
        lines.append(f"{k} = {_toml_value(v)}")


def scenario_toml(data: Mapping[str, Any]) -> str:
    """Scenario data as TOML text, in the order of ``scenarios/*.toml`` (floats round-trip)."""
    lines = ["# Generated by harness.sweep.suite; replay alone with `python -m harness plan`."]
    _toml_table(lines, "", {k: data[k] for k in ("format", "name", "description")})
    for key in ("arm", "workspace", "task"):
        _toml_table(lines, key, data[key])
    for ob in data["obstacles"]:
        lines.append("\n[[obstacles]]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in ob.items())
    for pname, table in data["planners"].items():
        _toml_table(lines, f"planners.{pname}", table)
    if "generated" in data:
        _toml_table(lines, "generated", data["generated"])
    return "\n".join(lines) + "\n"
