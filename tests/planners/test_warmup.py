"""numba's compilation happens before the budget: the warm-up makes the production kernels."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from planners.warmup import GROUPS, kernel_groups, warm_kernels
from tests.conftest import DATA, ROOT, SCENARIOS

# Every specialisation of every numba kernel loaded in a process, by dotted name.
_SPECIALISATIONS = """
def specialisations():
    from numba.core.registry import CPUDispatcher
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.split(".")[0] not in ("harness", "planners"):
            continue
        for attr, v in vars(mod).items():
            if isinstance(v, CPUDispatcher):
                out[f"{name}.{attr}"] = sorted(str(s) for s in v.signatures)
    return out
"""

# For each (scenario, planner, budget) argument triple: fork a child of this process, which has
# imported every planner module and compiled nothing, warm up for that one planner, then plan
# with it; print, per triple, what the plan compiled on top of the warm-up.
_PLAN_AFTER_WARM_UP = (
    "import json, os, sys\n"
    + _SPECIALISATIONS
    + """
import importlib
from harness.core.scenario_file import load_scenario
from planners import build_planner
from planners.registry import KINDS
from planners.warmup import warm_kernels
for module in KINDS.values():
    importlib.import_module(module)
assert not any(specialisations().values()), "the parent compiled a kernel"

def child(path, name, budget_s):
    scenario = load_scenario(path)
    planner = build_planner(scenario, name)
    warmed = warm_kernels([planner.kind]).groups
    before = specialisations()
    planner.solve(scenario, budget_s=budget_s, seed=0)
    after = specialisations()
    new = {k: sorted(set(v) - set(before.get(k, ()))) for k, v in after.items()}
    return {
        "warmed": warmed,
        "kernels": sum(1 for v in before.values() if v),
        "new": {k: v for k, v in new.items() if v},
    }

args = sys.argv[1:]
for path, name, budget_s in zip(args[0::3], args[1::3], args[2::3]):
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read)
        try:
            found = child(path, name, float(budget_s))
        except BaseException as exc:
            found = {"error": repr(exc)}
        os.write(write, json.dumps(found).encode())
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as pipe:
        text = pipe.read()
    os.waitpid(pid, 0)
    print(json.dumps([path, name, json.loads(text) if text else {"error": "no answer"}]))
"""
)

# One planner of each kind, with the budget its test run gets [s]: case1 has every kind but
# the line; a generated scene has polygons.
_CASE1 = SCENARIOS / "case1.toml"
_POLYGONS = DATA / "default_polygons_00012.toml"
_ONE_OF_EACH_KIND = [
    (_CASE1, "bezier", 1.0),
    (_CASE1, "nurbs", 1.0),
    (_CASE1, "shortest", 30.0),
    (_CASE1, "astar", 30.0),
    (_CASE1, "astar_joint", 30.0),
    (_CASE1, "theta_star", 30.0),
    (_CASE1, "ompl_rrt_connect_tip", 0.5),
    (_CASE1, "ompl_rrt_connect_joint", 0.5),
    (_CASE1, "bezier_opt", 30.0),
    (_CASE1, "nurbs_opt", 30.0),
    (_POLYGONS, "line", 1.0),
    (_POLYGONS, "shortest", 30.0),
]


def _python(args: list[str], env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **(env or {})},
        check=False,
    )


def test_every_planner_kind_is_tried() -> None:
    from harness.core.scenario_file import load_scenario
    from planners import known_kinds

    tried = {load_scenario(f).planners[name].kind for f, name, _ in _ONE_OF_EACH_KIND}
    assert tried == set(known_kinds()), "add the new kind to _ONE_OF_EACH_KIND"


@pytest.fixture(scope="module")
def after_warm_up() -> dict[tuple[str, str], dict]:
    """What a plan compiled after its warm-up, per (scenario path, planner), for every entry of
    :data:`_ONE_OF_EACH_KIND`: one interpreter imports the planners, then forks one child per
    entry, so that no other test's (or entry's) compilation hides a specialisation the warm-up
    missed; a kernel loaded from the disk cache counts as one made by the plan."""
    args = [str(a) for entry in _ONE_OF_EACH_KIND for a in entry]
    done = _python(["-c", _PLAN_AFTER_WARM_UP, *args])
    assert done.returncode == 0, done.stderr[-2000:]
    found = {}
    for line in done.stdout.splitlines():
        if line.startswith("["):
            path, name, result = json.loads(line)
            found[(path, name)] = result
    return found


@pytest.mark.xdist_group("warm_up")  # one worker runs the fixture's interpreter, once
@pytest.mark.parametrize(("scenario", "planner", "budget_s"), _ONE_OF_EACH_KIND)
def test_a_plan_after_the_warm_up_compiles_nothing_more(
    after_warm_up: dict[tuple[str, str], dict], scenario: Path, planner: str, budget_s: float
) -> None:
    found = after_warm_up[(str(scenario), planner)]
    assert "error" not in found, found.get("error")
    assert found["new"] == {}
    if not found["warmed"]:
        assert found["kernels"] == 0  # a curve: no kernel loaded at all


def test_the_groups_follow_the_planners_that_call_them() -> None:
    assert kernel_groups(["bezier", "nurbs", "line"]) == ()
    assert kernel_groups(["shortest"]) == ("grid",)
    assert kernel_groups(["astar", "theta_star", "astar_joint"]) == ("grid",)
    assert kernel_groups(["bezier_opt"]) == ("grid",)  # seeded from the shortest path
    assert kernel_groups(["ompl"]) == ("pose",)
    assert kernel_groups(["ompl", "shortest", "bezier"]) == ("grid", "pose")
    assert kernel_groups(["no-such-kind"]) == ()


def test_the_warm_up_is_idempotent() -> None:
    # The planning groups only: the batch group starts numba's thread pool, and tests in
    # this process fork afterwards.
    warm_kernels(["shortest", "ompl"])
    again = warm_kernels(["ompl", "astar"])
    assert again.groups == ()
    assert set(kernel_groups(["shortest", "ompl"])) < set(GROUPS)


def test_the_first_plan_without_a_compiled_cache_succeeds(tmp_path: Path) -> None:
    # An empty cache folder: every kernel compiles in this run, on a machine that may be
    # busy with other tests; the default budget of 1 s must still see only planning.
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    out = tmp_path / "out"
    done = _python(
        ["-m", "harness", "plan", str(SCENARIOS / "case1.toml"), "--planner", "shortest",
         "--out", str(out)],
        env={"NUMBA_CACHE_DIR": str(cache), "MPLBACKEND": "Agg"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert (out / "case1_shortest.npz").is_file()
    assert any(cache.rglob("*.nbi")), "the run compiled nothing, so it tested nothing"


_SWEEP_BATCH = """
import json, sys
from pathlib import Path
from harness.sweep.isolation import run_batch
from harness.sweep.runs import Limits, RunSpec

def probe(scenario, planner, seed):
    from harness.core.checker import _segments_free
    return {"success": True, "states": len(_segments_free.signatures)}

text = Path(sys.argv[1]).read_text()
specs = [RunSpec("x", name, 0) for name in sys.argv[2:]]
rows = run_batch(specs, {"x": text}, Limits(), run_fn=probe)
print(json.dumps([r["states"] for r in rows]))
"""


@pytest.mark.parametrize(
    ("planners", "compiled"), [(["line", "shortest"], [1, 1]), (["line"], [0])]
)
def test_a_sweep_batch_forks_its_runs_with_the_kernels_it_needs(planners, compiled) -> None:
    # Each run sees how many specialisations of a grid kernel its forked child holds on
    # entry: the worker warmed them before the fork, and only for a batch that needs them.
    done = _python(["-c", _SWEEP_BATCH, str(_POLYGONS), *planners])
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout.strip().splitlines()[-1]) == compiled
