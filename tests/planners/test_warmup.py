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

# Warm up for one planner, then plan with it: print what the plan compiled on top.
_PLAN_AFTER_WARM_UP = (
    "import json, sys\n"
    + _SPECIALISATIONS
    + """
from harness.core.scenario_file import load_scenario
from planners.warmup import warm_kernels
from planners import build_planner
scenario = load_scenario(sys.argv[1])
planner = build_planner(scenario, sys.argv[2])
warmed = warm_kernels([planner.kind]).groups
before = specialisations()
planner.solve(scenario, budget_s=float(sys.argv[3]), seed=0)
after = specialisations()
new = {k: sorted(set(v) - set(before.get(k, ()))) for k, v in after.items()}
print(json.dumps({
    "warmed": warmed,
    "kernels": sum(1 for v in before.values() if v),
    "new": {k: v for k, v in new.items() if v},
}))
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


@pytest.mark.parametrize(("scenario", "planner", "budget_s"), _ONE_OF_EACH_KIND)
def test_a_plan_after_the_warm_up_compiles_nothing_more(
    scenario: Path, planner: str, budget_s: float
) -> None:
    # A fresh process, so that no other test's compilation hides a specialisation the
    # warm-up missed; a kernel loaded from the disk cache counts as one made by the plan.
    done = _python(["-c", _PLAN_AFTER_WARM_UP, str(scenario), planner, str(budget_s)])
    assert done.returncode == 0, done.stderr[-2000:]
    found = json.loads(done.stdout.strip().splitlines()[-1])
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
