"""Hostile inputs: each is refused with one line naming the file, the field and the value,
a non-zero exit, no traceback, and nothing written; what is written is what was checked."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.core.errors import FieldError, ScenarioError, TrajectoryFileError
from harness.core.geometry import ConvexPolygon
from harness.core.scenario_file import load_scenario
from harness.core.trajectory import load_trajectory
from planners import build_planner
from tests.conftest import ROOT, SCENARIOS

#: A disc of radius 0.5 cm on Case 2's Bezier: all 25 planned samples are clear of it, the
#: joint-spline trajectory through them dips 0.5 cm into it (found by a search over discs).
SMALL_DISC = """
[[obstacles]]
shape = "circle"
center = [39.02, 4.98]
radius = 0.5
"""


def _files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file())


def _refused(capsys: pytest.CaptureFixture[str], code: int) -> str:
    """The one error line of a refused command."""
    err = capsys.readouterr().err
    assert code != 0
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture
def coarse_bezier_by_a_small_disc(edited_case) -> Path:
    return edited_case(
        ('[planners.bezier]\nkind = "bezier"', '[planners.bezier]\nkind = "bezier"\nsamples = 25'),
        ("[paper]", SMALL_DISC + "\n[paper]"),
    )


def test_a_trajectory_that_dips_into_an_obstacle_between_planned_samples_is_not_written(
    coarse_bezier_by_a_small_disc, tmp_path, capsys
) -> None:
    from harness.core.timelaw import trajectory_from_path
    from harness.sim.model import build_model, mujoco_link_distance

    sc = load_scenario(coarse_bezier_by_a_small_disc)
    planned = build_planner(sc, "bezier").plan(sc)
    trajectory = trajectory_from_path(sc.arm, planned.check.q, planned.path.xy, {})
    # MuJoCo, an independent collision engine, sees the planned samples clear and the
    # re-timed trajectory inside the disc.
    model = build_model(sc)
    assert mujoco_link_distance(model, planned.check.q).min() > 0.0
    assert mujoco_link_distance(model, trajectory.q_rad).min() < -0.4

    out = tmp_path / "out"
    code = main(
        ["plan", str(coarse_bezier_by_a_small_disc), "--planner", "bezier", "--out", str(out)]
    )
    line = _refused(capsys, code)
    assert "re-timed trajectory is not collision-free" in line and "'bezier'" in line
    assert not out.exists() or _files(out) == []


def test_the_reported_clearance_is_the_trajectorys_own(edited_case, tmp_path, capsys) -> None:
    from harness.core.trajectory import load_trajectory
    from harness.sim.model import build_model, mujoco_link_distance

    path = edited_case(
        ('[planners.bezier]\nkind = "bezier"', '[planners.bezier]\nkind = "bezier"\nsamples = 25')
    )
    assert main(["plan", str(path), "--planner", "bezier", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    reported = float(out.split("min clearance ")[1].split(" cm")[0])
    written = load_trajectory(tmp_path / "case2_bezier.npz")
    sc = load_scenario(path)
    # Dense joint-linear resampling of what was written, measured by MuJoCo.
    q = written.q_rad
    s = np.linspace(0.0, 1.0, 65)[:, None, None]
    dense = (q[:-1][None] + s * np.diff(q, axis=0)[None]).reshape(-1, 2)
    truth = mujoco_link_distance(build_model(sc), dense).min()
    planned_samples = build_planner(sc, "bezier").plan(sc).check.min_clearance_cm
    assert reported <= truth + 1e-3
    assert truth - reported < 5e-3
    assert abs(planned_samples - truth) > 0.05  # the planned samples' figure would be wrong


@pytest.mark.parametrize("command", ["plan", "benchmark"])
def test_a_planner_name_cannot_lead_outside_the_output_folder(
    command, edited_case, tmp_path, capsys
) -> None:
    path = edited_case(("[planners.bezier]", '[planners."x/../../../escaped"]'))
    out = tmp_path / "a" / "b" / "out"
    before = _files(tmp_path)
    argv = (
        ["plan", str(path), "--planner", "x/../../../escaped"]
        if command == "plan"
        else [
            "benchmark",
            str(path),
            "--repeats",
            "1",
            "--no-video",
            "--quiet",
        ]
    )
    code = main([*argv, "--out", str(out)])
    line = _refused(capsys, code)
    assert str(path) in line and "planners.x/../../../escaped" in line
    assert "'x/../../../escaped'" in line
    assert _files(tmp_path) == before


def test_output_paths_stay_inside_their_folder(tmp_path) -> None:
    from harness.core.atomic import output_path

    assert output_path(tmp_path, "case1_bezier.npz") == tmp_path / "case1_bezier.npz"
    for bad in ("../x.npz", "a/b.npz", "..", "", "/etc/passwd"):
        with pytest.raises(ValueError):
            output_path(tmp_path, bad)


def _star(n: int = 5, step: int = 2) -> list[tuple[float, float]]:
    angles = 2 * np.pi * (np.arange(n) * step % n) / n
    return [(float(10 + 3 * np.cos(a)), float(40 + 3 * np.sin(a))) for a in angles]


def test_a_star_whose_turns_all_have_one_sign_is_not_a_convex_polygon() -> None:
    with pytest.raises(FieldError, match="wind 2 times"):
        ConvexPolygon(tuple(_star()))


@pytest.mark.parametrize("seed", range(40))
def test_a_polygon_is_accepted_exactly_when_scipys_hull_has_its_vertices_in_order(seed) -> None:
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(seed)
    pts = rng.uniform(-5, 5, (int(rng.integers(3, 9)), 2))
    if seed % 3:  # hull points in a random order: convex only when that order is cyclic
        pts = pts[ConvexHull(pts).vertices]
        pts = pts[rng.permutation(len(pts))]
    hull = list(ConvexHull(pts).vertices)
    n = len(pts)
    cyclic = len(hull) == n and any(
        hull == [(k + d * i) % n for i in range(n)] for k in range(n) for d in (1, -1)
    )
    try:
        ConvexPolygon(tuple(map(tuple, pts)))
        accepted = True
    except FieldError:
        accepted = False
    assert accepted == cyclic


@pytest.mark.parametrize(
    ("replacements", "field", "shown"),
    [
        (
            (
                "weights = [1.0, 1.5, 1.0, 1.0, 1.0]",
                "weights = [1.0, 1.5, 1.0, 1.0, 1.0]\nsamples = 1000000000000",
            ),
            "planners.bezier.samples",
            "1000000000000",
        ),
        (
            (
                "weights = [1.0, 1.5, 1.0, 1.0, 1.0]",
                "weights = [1.0, 1.5, 1.0, 1.0, 1.0]\nsamples = 2",
            ),
            "planners.bezier.samples",
            "(got 2)",
        ),
        (
            ("[paper]", "[paper.results.stray]\nlength_cm = 1.0\ntime_s = 1.0\n\n[paper]"),
            "paper.results.stray:",
            "names no planner",
        ),
        (("start = [49.0, 2.0]", "start = [49.0, 49.0]"), "task.start", "[49.0, 49.0]"),
    ],
    ids=["samples-huge", "samples-two", "stray-paper-result", "plain-numbers"],
)
def test_bad_sizes_and_values_are_named_with_plain_values(
    replacements, field, shown, edited_case, tmp_path, capsys
) -> None:
    path = edited_case(replacements)
    for command in (["analyse", str(path)], ["plan", str(path), "--planner", "bezier"]):
        code = main([*command, "--out", str(tmp_path / "out")])
        line = _refused(capsys, code)
        assert str(path) in line and field in line and shown in line
        assert "np.float64" not in line and "paper.results.stray." not in line
    assert not (tmp_path / "out").exists()


def test_a_huge_or_deeply_nested_scenario_is_refused_before_it_is_parsed(tmp_path) -> None:
    text = (SCENARIOS / "case2.toml").read_text(encoding="utf-8")
    big = tmp_path / "big.toml"
    big.write_text(text + "\n# " + "x" * (16 * 1024 * 1024) + "\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"big.toml: is larger than"):
        load_scenario(big)
    nested = tmp_path / "nested.toml"
    nested.write_text(text.replace("[arm]", "deep = " + "[" * 5000 + "]" * 5000 + "\n\n[arm]", 1))
    with pytest.raises(ScenarioError, match=r"nested.toml: nests arrays or tables 5000 deep"):
        load_scenario(nested)


def test_analyse_refuses_a_grid_too_fine_to_analyse(tmp_path, capsys) -> None:
    code = main(
        ["analyse", str(SCENARIOS / "case1.toml"), "--resolution", "0.001", "--out", str(tmp_path)]
    )
    line = _refused(capsys, code)
    assert "resolution 0.001 cm" in line and "grid points" in line
    assert _files(tmp_path) == []


# ---- trajectory files -------------------------------------------------------------------


def _npy(array: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, array, allow_pickle=array.dtype.hasobject)
    return buf.getvalue()


def _write_npz(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(f"{name}.npy", data)
    return path


def _valid_members(meta: dict[str, object] | None = None) -> dict[str, bytes]:
    t = np.linspace(0.0, 1.0, 11)
    q = np.stack([np.linspace(0.5, 0.6, 11), np.linspace(-0.5, -0.6, 11)], axis=1)
    return {
        "format": _npy(np.array("planar2r-trajectory")),
        "format_version": _npy(np.array(1)),
        "time_s": _npy(t),
        "q_rad": _npy(q),
        "xy_cm": _npy(q * 10.0),
        "meta_json": _npy(np.array(json.dumps(meta or {"planner": "x"}))),
    }


def test_a_valid_hand_made_trajectory_file_reads(tmp_path) -> None:
    traj = load_trajectory(_write_npz(tmp_path / "ok.npz", _valid_members()))
    assert traj.time_s.shape == (11,) and traj.meta == {"planner": "x"}


def _huge_header(shape: tuple[int, ...]) -> bytes:
    header = {"descr": "<f8", "fortran_order": False, "shape": shape}
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, header)
    return buf.getvalue() + b"\0" * 64


@pytest.mark.parametrize(
    ("member", "data", "field", "message"),
    [
        ("q_rad", _huge_header((10**12, 2)), "q_rad", "declares shape (1000000000000, 2)"),
        ("time_s", _huge_header((2**40,)), "time_s", "declares shape"),
        # Empty, so within every byte limit, but no array can have the shape.
        ("q_rad", _huge_header((0, 2**62, 2**62))[:-64], "q_rad", "which no array can have"),
        ("format_version", _npy(np.array(1.5)), "format_version", "must be a whole number"),
        ("format_version", _npy(np.array([1])), "format_version", "of shape (1,)"),
        ("format_version", _npy(np.array("1")), "format_version", "must be a whole number"),
        ("meta_json", _npy(np.array("[" * 100000 + "]" * 100000)), "meta_json", "nested deeper"),
        ("meta_json", _npy(np.array('{"a": ' * 50 + "1" + "}" * 50)), "meta_json", "nested deeper"),
        ("meta_json", _npy(np.array("{not json")), "meta_json", "not valid JSON"),
        ("time_s", _npy(np.array([0.0, 1.0], dtype=object)), "time_s", "Python objects"),
    ],
    ids=[
        "huge-q",
        "huge-t",
        "impossible-empty-q",
        "version-1.5",
        "version-array",
        "version-string",
        "deep-list",
        "deep-object",
        "bad-json",
        "pickle",
    ],
)
def test_a_hostile_trajectory_file_is_refused_by_name_and_field(
    member, data, field, message, tmp_path
) -> None:
    members = _valid_members()
    members[member] = data
    path = _write_npz(tmp_path / "bad.npz", members)
    with pytest.raises(TrajectoryFileError) as info:
        load_trajectory(path)
    text = str(info.value)
    assert text.startswith(f"{path}: {field}: ") and message in text


def test_both_trajectory_readers_refuse_without_a_traceback(tmp_path, capsys) -> None:
    members = _valid_members()
    members["q_rad"] = _huge_header((10**12, 2))
    path = _write_npz(tmp_path / "huge.npz", members)
    from hw import replay as hw_replay

    for run in (
        lambda: main(["replay", str(path), "--no-video"]),
        lambda: hw_replay.main([str(path), "--dry-run"]),
    ):
        line = _refused(capsys, run())
        assert str(path) in line and "q_rad" in line


def _planned(tmp_path: Path, scenario: Path) -> Path:
    assert main(["plan", str(scenario), "--planner", "bezier", "--out", str(tmp_path)]) == 0
    return tmp_path / f"{load_scenario(scenario).name}_bezier.npz"


def _edited_and_planned(edited_case, tmp_path: Path, capsys) -> tuple[Path, Path]:
    """A fresh copy of Case 1 and its Bezier trajectory, with the planning output read away."""
    scenario = edited_case()
    npz = _planned(tmp_path, scenario)
    capsys.readouterr()
    return scenario, npz


def test_hw_replay_refuses_a_trajectory_whose_scenario_changed(
    edited_case, tmp_path, capsys
) -> None:
    from hw import replay as hw_replay

    scenario, npz = _edited_and_planned(edited_case, tmp_path, capsys)
    assert hw_replay.main([str(npz), "--dry-run"]) == 0
    capsys.readouterr()
    scenario.write_text(scenario.read_text().replace("radius = 5.0", "radius = 5.5", 1))
    line = _refused(capsys, hw_replay.main([str(npz), "--dry-run"]))
    assert str(npz) in line and "meta_json.scenario_sha256" in line and "has changed" in line


def test_an_invalid_scenario_behind_a_trajectory_names_the_npz_and_the_field(
    edited_case, tmp_path, capsys
) -> None:
    from hw import replay as hw_replay

    scenario, npz = _edited_and_planned(edited_case, tmp_path, capsys)
    scenario.write_text(scenario.read_text().replace("radius = 5.0", "radius = -1.0", 1))
    for run in (
        lambda: main(["replay", str(npz), "--no-video"]),
        lambda: hw_replay.main([str(npz), "--dry-run"]),
    ):
        line = _refused(capsys, run())
        assert line.startswith(f"error: {npz}: meta_json.scenario_file: ")
        assert str(scenario) in line and "obstacles[0].radius" in line


def test_the_entry_point_prints_one_line_and_no_traceback(edited_case, tmp_path) -> None:
    path = edited_case(("[planners.bezier]", '[planners."../x"]'))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness",
            "plan",
            str(path),
            "--planner",
            "../x",
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 1
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert "planners.../x" in proc.stderr


def test_the_scenarios_clearance_margin_holds_for_what_is_written(edited_case, tmp_path, capsys):
    # Case 2's Bezier keeps 0.69 cm (certified): under a 0.8 cm margin its trajectory is refused,
    # under 0.5 cm it is written.
    strict = edited_case(("min_clearance_cm = 0.0", "min_clearance_cm = 0.8"))
    code = main(["plan", str(strict), "--planner", "bezier", "--out", str(tmp_path / "a")])
    line = _refused(capsys, code)
    assert "does not keep the scenario's min_clearance_cm = 0.8" in line
    assert "(margin 0.8 cm)" in line
    assert not (tmp_path / "a").exists() or _files(tmp_path / "a") == []
    loose = edited_case(("min_clearance_cm = 0.0", "min_clearance_cm = 0.5"), name="loose.toml")
    assert main(["plan", str(loose), "--planner", "bezier", "--out", str(tmp_path / "b")]) == 0
