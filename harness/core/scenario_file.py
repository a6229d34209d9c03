"""The scenario file: a TOML file read, checked and turned into a :class:`Scenario`.

See ``scenarios/`` for examples. Each ``[planners.NAME]`` table stays data (a
:class:`~harness.core.scenario.PlannerSpec`); ``planners.build_planner`` builds the planner from
it, so this module imports no planner.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from harness.core.drive import DEFAULT_HARDWARE, Drive, load_drive
from harness.core.errors import FieldError
from harness.core.fields import (
    MAX_FILE_BYTES,
    MAX_NESTING,
    MAX_TABLES,
    Fields,
    is_plain_name,
    read_toml_file,
)
from harness.core.geometry import Circle, ConvexPolygon, Obstacle, Rectangle
from harness.core.kinematics import Arm
from harness.core.scenario import (
    SCENARIO_FORMAT,
    PaperResult,
    PlannerSpec,
    Scenario,
    WorkspaceBounds,
)
from harness.core.workspace import PointClass, classify_points

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_NESTING",
    "load_scenario",
    "parse_scenario",
    "read_toml_file",
]


#: Every obstacle shape a scenario may name, by its ``shape``: a new shape is a class that
#: follows :class:`~harness.core.geometry.Obstacle` and one entry here.
OBSTACLE_SHAPES: dict[str, type[Obstacle]] = {
    cls.shape: cls for cls in (Circle, Rectangle, ConvexPolygon)
}


def _obstacle(f: Fields) -> Obstacle:
    shape = f.string("shape")
    if shape not in OBSTACLE_SHAPES:
        known = ", ".join(OBSTACLE_SHAPES)
        f.fail("shape", f"unknown obstacle shape; known shapes: {known}", shape)
    try:
        return OBSTACLE_SHAPES[shape].from_fields(f)
    except FieldError as e:
        f.rethrow(e)


def _arm(f: Fields) -> Arm:
    try:
        return Arm(
            link_lengths=f.pair("link_lengths"),
            link_radius=f.number("link_radius", 0.0),
            shoulder_limits=f.pair("shoulder_limits"),
            elbow_limits=f.pair("elbow_limits"),
            elbow=f.string("configuration", "elbow-up"),  # type: ignore[arg-type]
            max_velocity=f.pair("max_velocity"),
            max_acceleration=f.pair("max_acceleration"),
        )
    except FieldError as e:
        f.rethrow(e)


#: The time laws a scenario can choose (``[arm] time_law``).
TIME_LAWS = ("constant", "torque")


def _drive(f: Fields, file: str | Path | None) -> Drive:
    """The hardware record of ``[arm] hardware`` (relative to the scenario's folder), or the
    shipped one."""
    if not f.has("hardware"):
        return load_drive(DEFAULT_HARDWARE)
    name = f.string("hardware")
    path = Path(name)
    if not path.is_absolute() and file is not None:
        path = Path(file).parent / path
    if not path.is_file():
        f.fail("hardware", f"no such hardware record ({path})", name)
    return load_drive(path)


def parse_scenario(data: Mapping[str, object], *, file: str | Path | None = None) -> Scenario:
    """Build a :class:`Scenario` from an already parsed TOML mapping.

    Raises:
        ScenarioError: naming the file, the field and the value of the first problem.
    """
    top = Fields(data, file=file)
    version = top.integer("format")
    if version != SCENARIO_FORMAT:
        top.fail("format", f"this planar2r reads scenario format {SCENARIO_FORMAT}", version)
    name = top.string("name")
    if not is_plain_name(name):
        top.fail("name", "must be a word of 1 to 64 ASCII letters, digits, '-' or '_'", name)
    description = top.string("description", "")

    arm_f = top.table("arm")
    arm = _arm(arm_f)
    time_law = arm_f.string("time_law", "constant")
    if time_law not in TIME_LAWS:
        arm_f.fail("time_law", f"must be one of {', '.join(TIME_LAWS)}", time_law)
    drive = _drive(arm_f, file)
    arm_f.finish()

    ws_f = top.table("workspace")
    try:
        workspace = WorkspaceBounds(ws_f.pair("x_range"), ws_f.pair("y_range"))
    except FieldError as e:
        ws_f.rethrow(e)
    ws_f.finish()

    task = top.table("task")
    start, goal = task.pair("start"), task.pair("goal")
    min_clearance = task.number("min_clearance_cm", 0.0)
    if min_clearance < 0.0:
        task.fail("min_clearance_cm", "must be >= 0 [cm]", min_clearance)
    task.finish()
    for key, p in (("start", start), ("goal", goal)):
        if not workspace.contains(*p):
            task.fail(key, "lies outside the workspace rectangle", list(p))

    obstacles = []
    for f in top.tables("obstacles"):
        obstacles.append(_obstacle(f))
        f.finish()

    planners: dict[str, PlannerSpec] = {}
    plan_f = top.table("planners")
    if len(plan_f.data) > MAX_TABLES:
        plan_f.fail("", f"holds {len(plan_f.data):,} planners; at most {MAX_TABLES} are accepted")
    for pname in plan_f.data:
        if not is_plain_name(pname):
            # The name becomes part of output file names: nothing that could leave --out.
            plan_f.fail(
                pname,
                "a planner name must be a word of 1 to 64 ASCII letters, digits, '-' or '_'",
                pname,
            )
        pf = plan_f.table(pname)
        planners[pname] = PlannerSpec(pname, pf.string("kind", pname), pf.data)
    if not planners:
        top.fail("planners", "at least one [planners.NAME] table is needed")

    paper_case, paper_note, paper_results = "", "", {}
    if top.has("paper"):
        pp = top.table("paper")
        paper_case = pp.string("case")
        paper_note = pp.string("note", "")
        res = pp.table("results", {})
        for pname in res.data:
            rf = res.table(pname)
            if pname not in planners:
                rf.fail("", f"names no planner of this scenario; it has: {', '.join(planners)}")
            paper_results[pname] = PaperResult(
                rf.number("length_cm", positive=True), rf.number("time_s", positive=True)
            )
            rf.finish()
        res.finish()
        pp.finish()
    generated = _generated(top.table("generated")) if top.has("generated") else {}
    top.finish()

    scenario = Scenario(
        name=name,
        description=description,
        arm=arm,
        workspace=workspace,
        start=start,
        goal=goal,
        obstacles=tuple(obstacles),
        planners=planners,
        min_clearance_cm=min_clearance,
        paper_case=paper_case,
        paper_note=paper_note,
        paper_results=paper_results,
        source=Path(file) if file is not None else None,
        generated=generated,
        time_law=time_law,
        drive=drive,
    )
    _check_endpoints(scenario, task)
    return scenario


def _generated(f: Fields) -> dict[str, str | float | int | bool]:
    """The generator's ``[generated]`` table: at most 64 plain scalar values."""
    if len(f.data) > 64:
        f.fail("", f"holds {len(f.data)} keys; at most 64 are accepted")
    out: dict[str, str | float | int | bool] = {}
    for key in f.data:
        value = f.raw(key)
        if not isinstance(value, str | float | int | bool) or (
            isinstance(value, str) and len(value) > 256
        ):
            f.fail(key, "must be a string (at most 256 characters), a number or a boolean", value)
        out[key] = value
    return out


def _check_endpoints(scenario: Scenario, task: Fields) -> None:
    pts = np.array([scenario.start, scenario.goal])
    found = classify_points(scenario, pts)
    for i, key in enumerate(("start", "goal")):
        if found.classes[i] != PointClass.ACCEPTABLE:
            why = PointClass(int(found.classes[i])).describe(int(found.obstacle[i]))
            task.fail(key, f"is not an acceptable pose: {why}", list(pts[i]))
    margin = scenario.min_clearance_cm
    for i, key in enumerate(("start", "goal")):
        room = float(found.min_clearance[i])
        if margin > room:
            task.fail(
                "min_clearance_cm",
                f"is larger than the free space around the {key}: the arm there is "
                f"{room:.4g} cm from the nearest obstacle",
                margin,
            )


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario TOML file.

    Args:
        path: the file.

    Returns:
        The scenario, with ``source`` and ``digest`` set.

    Raises:
        ScenarioError: the file is missing, not valid TOML, or a field is invalid.
    """
    path = Path(path)
    raw, data = read_toml_file(path)
    scenario = parse_scenario(data, file=path)
    return dataclasses.replace(scenario, digest=hashlib.sha256(raw).hexdigest())
