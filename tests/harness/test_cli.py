"""The command line: help, one plan, the benchmark, and clean failures on bad input."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness.cli import main
from harness.core.trajectory import load_trajectory
from tests.conftest import ROOT, SCENARIOS
from tests.oracles import scenario_arc_length


def test_help_lists_the_commands() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "harness", "--help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for command in ("analyse", "plan", "replay", "view", "benchmark"):
        assert command in out


#: What a curve plan must not load: numba and its compiler, OMPL, the optimisers, Dask,
#: MuJoCo and pyplot (its figures are drawn with matplotlib's object API).
HEAVY = ("numba", "llvmlite", "ompl", "mealpy", "opytimizer", "dask", "distributed", "mujoco")


def test_a_curve_plan_loads_no_compiler_ompl_optimiser_dask_or_pyplot(tmp_path: Path) -> None:
    # `python -m harness plan` itself, in a fresh process, on Case 1: its scenario names
    # grid, OMPL and optimised planners too, whose libraries a Bezier plan must not load.
    code = (
        "import runpy, sys\n"
        "sys.argv = ['harness', 'plan', 'scenarios/case1.toml', '--planner', 'bezier', "
        f"'--out', {str(tmp_path)!r}]\n"
        "try:\n"
        "    runpy.run_module('harness', run_name='__main__', alter_sys=True)\n"
        "except SystemExit as e:\n"
        "    assert not e.code, e.code\n"
        f"heavy = {HEAVY!r}\n"
        "found = [m for m in sys.modules if m.split('.')[0] in heavy or m == 'matplotlib.pyplot']\n"
        "print('loaded:', ','.join(sorted(found)))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert "case1/bezier: arc length" in done.stdout
    assert done.stdout.splitlines()[-1] == "loaded: "
    assert (tmp_path / "case1_bezier_path.png").is_file()
    assert load_trajectory(tmp_path / "case1_bezier.npz").meta["planner"] == "bezier"


def test_plan_writes_a_loadable_trajectory(tmp_path: Path, capsys) -> None:
    assert (
        main(["plan", str(SCENARIOS / "case2.toml"), "--planner", "bezier", "--out", str(tmp_path)])
        == 0
    )
    traj = load_trajectory(tmp_path / "case2_bezier.npz")
    assert traj.meta["planner"] == "bezier"
    printed = re.search(r"arc length (\d+\.\d{4}) cm", capsys.readouterr().out)
    assert printed is not None
    want = scenario_arc_length(SCENARIOS / "case2.toml", "bezier")
    assert float(printed.group(1)) == pytest.approx(want, abs=5.1e-5)  # printed to 4 decimals


def test_unknown_planner_lists_the_known_ones(tmp_path: Path, capsys) -> None:
    code = main(
        ["plan", str(SCENARIOS / "case2.toml"), "--planner", "dstar", "--out", str(tmp_path)]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "this scenario has: bezier, nurbs, nurbs_uniform, shortest, astar" in err
    available = err.split("planner kinds available: ")[1]
    assert {"astar", "astar_joint", "bezier", "line", "nurbs", "shortest"} <= set(
        available.strip(" )\n").split(", ")
    )
    assert list(tmp_path.iterdir()) == []


def test_analyse_prints_the_classes_and_saves_the_map(tmp_path: Path, capsys) -> None:
    code = main(
        ["analyse", str(SCENARIOS / "case1.toml"), "--resolution", "1", "--out", str(tmp_path)]
    )
    assert code == 0
    assert "acceptable" in capsys.readouterr().out
    with np.load(tmp_path / "case1_workspace.npz") as npz:
        assert npz["classes"].shape == (51, 101)


def test_benchmark_writes_table_3_and_every_trajectory(tmp_path: Path) -> None:
    code = main(
        [
            "benchmark",
            str(SCENARIOS / "case2.toml"),
            "--repeats",
            "1",
            "--quiet",
            "--no-video",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    names = {p.name for p in tmp_path.iterdir()}
    # The videos are tests/harness/sim/test_video.py's; here they are only left out.
    assert not [n for n in names if n.endswith(".gif")]
    assert {
        "table3.csv",
        "table3.md",
        "case2_bezier.npz",
        "case2_nurbs.npz",
        "case2_nurbs_uniform.npz",
    } <= names
    assert "fig4_basis_functions.png" in names and "case2_workspace.png" in names
    assert not [n for n in names if n.startswith(".")], "no temporary file is left behind"
    assert "Table 2 reproduces Case 2" in (tmp_path / "table3.md").read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("old", "new"),
    [("radius = 5.0", "radius = -5.0"), ("[arm]", "[arm")],
)
def test_benchmark_on_a_bad_scenario_fails_and_writes_nothing(
    edited_case, tmp_path: Path, capsys, old: str, new: str
) -> None:
    bad = edited_case((old, new))
    out = tmp_path / "out"
    code = main(
        ["benchmark", str(SCENARIOS / "case1.toml"), str(bad), "--quiet", "--out", str(out)]
    )
    assert code == 1
    assert str(bad) in capsys.readouterr().err
    assert not out.exists()


def test_a_path_that_collides_exits_non_zero(edited_case, tmp_path: Path, capsys) -> None:
    bad = edited_case(("[23.0, 23.0], [3.0, 31.0]", "[23.0, 23.0], [22.0, 35.0]"))
    code = main(["plan", str(bad), "--planner", "bezier", "--out", str(tmp_path)])
    assert code == 1
    assert "leaves the acceptable area" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.npz"))


def test_replay_reports_contacts_and_physics(planned, capsys) -> None:
    code = main(["replay", str(planned["case2_nurbs"]), "--no-video"])
    assert code == 0
    out = capsys.readouterr().out
    assert "0 disagreements" in out
    assert "followable" in out and "NOT followable" not in out


def test_replay_of_a_trajectory_without_its_scenario_fails_cleanly(
    tmp_path: Path, planned, capsys
) -> None:
    import shutil

    moved = tmp_path / "t.npz"
    shutil.copy(planned["case2_nurbs"], moved)
    assert main(["replay", str(moved), "--no-video"]) == 1
    err = capsys.readouterr().err
    assert str(moved) in err and "does not exist" in err


def test_view_without_a_display_says_so(planned, monkeypatch, capsys) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(planned["case2_nurbs"])]) == 2
    assert "needs a display" in capsys.readouterr().err


def test_view_plays_a_trajectory_in_the_viewer_on_a_virtual_display(planned) -> None:
    import os
    import shutil
    import time

    if shutil.which("xvfb-run") is None:
        pytest.skip(
            "xvfb-run is missing, so the viewer has no virtual display: install the Debian "
            "package xvfb (`make system-packages` does, or `sudo apt-get install xvfb xauth`)"
        )
    traj = planned["case2_bezier"]
    # The viewer opens a window through GLFW: a caller's offscreen MUJOCO_GL must not reach it.
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    start = time.monotonic()
    done = subprocess.run(
        [
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 1024x768x24",
            sys.executable,
            "-m",
            "harness",
            "view",
            str(traj),
            "--loops",
            "1",
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    # It played in real time: at least the trajectory's motion time went by.
    assert time.monotonic() - start >= load_trajectory(traj).duration_s


def test_the_sweep_memory_default_is_the_one_the_sweep_uses() -> None:
    from harness import cli
    from harness.sweep.runs import DEFAULT_MEMORY_MB

    assert cli.DEFAULT_MEMORY_MB == DEFAULT_MEMORY_MB
