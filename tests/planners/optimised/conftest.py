"""A collision-free seed polyline for the optimised curves, made without the planners' code.

Dijkstra (scipy.sparse.csgraph) on the 16-connected acceptable grid of the workspace map,
then greedy shortcuts whose segments are re-checked every 0.02 cm with harness.core.workspace.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from harness.core.scenario import Scenario
from harness.core.workspace import PointClass, analyse_workspace, classify_points

GRID_CM = 0.5
CHECK_STEP_CM = 0.02
SLACK_CM = 0.05


def _segment_ok(scenario: Scenario, a: np.ndarray, b: np.ndarray) -> bool:
    n = max(2, int(np.ceil(np.hypot(*(b - a)) / CHECK_STEP_CM)) + 1)
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    found = classify_points(scenario, pts)
    return bool(
        np.all(found.classes == PointClass.ACCEPTABLE) and np.all(found.min_clearance > SLACK_CM)
    )


def _grid_path(scenario: Scenario) -> np.ndarray:
    wsmap = analyse_workspace(scenario, resolution=GRID_CM)
    ny, nx = wsmap.classes.shape
    xy = np.stack(np.meshgrid(wsmap.x, wsmap.y), axis=-1).reshape(-1, 2)
    found = classify_points(scenario, xy)
    free = (
        (found.classes == PointClass.ACCEPTABLE) & (found.min_clearance > 2.0 * SLACK_CM)
    ).reshape(ny, nx)
    index = np.arange(nx * ny).reshape(ny, nx)
    rows, cols, costs = [], [], []
    moves = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)]
    for dx, dy in moves:
        x0, x1 = max(0, -dx), nx - max(0, dx)
        y0, y1 = max(0, -dy), ny - max(0, dy)
        ok = free[y0:y1, x0:x1] & free[y0 + dy : y1 + dy, x0 + dx : x1 + dx]
        # The midpoint must be free too, so a long move does not jump a thin wall.
        mx, my = (x0 * 2 + dx) // 2, (y0 * 2 + dy) // 2
        ok &= free[my : my + (y1 - y0), mx : mx + (x1 - x0)]
        a = index[y0:y1, x0:x1][ok]
        b = index[y0 + dy : y1 + dy, x0 + dx : x1 + dx][ok]
        rows += [a, b]
        cols += [b, a]
        costs += [np.full(a.size, GRID_CM * np.hypot(dx, dy))] * 2
    graph = coo_matrix(
        (np.concatenate(costs), (np.concatenate(rows), np.concatenate(cols))),
        shape=(nx * ny, nx * ny),
    ).tocsr()
    start = np.asarray(scenario.start)
    goal = np.asarray(scenario.goal)
    cand = np.flatnonzero(free.ravel())
    s = cand[np.argmin(np.hypot(*(xy[cand] - start).T))]
    g = cand[np.argmin(np.hypot(*(xy[cand] - goal).T))]
    _, pred = dijkstra(graph, indices=s, return_predecessors=True)
    chain = [g]
    while chain[-1] != s:
        chain.append(pred[chain[-1]])
    return np.vstack([start, xy[chain[::-1]], goal])


def _shortcut(scenario: Scenario, pts: np.ndarray) -> np.ndarray:
    out = [pts[0]]
    i = 0
    while i < len(pts) - 1:
        j = i + 1
        while j + 1 < len(pts) and _segment_ok(scenario, pts[i], pts[j + 1]):
            j += 1
        out.append(pts[j])
        i = j
    return np.asarray(out)


@cache
def _reference(name: str) -> np.ndarray:
    from harness.core.scenario_file import load_scenario
    from tests.conftest import SCENARIOS

    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    return _shortcut(scenario, _shortcut(scenario, _grid_path(scenario)))


@pytest.fixture(scope="session")
def seed_polyline():
    """``seed_polyline(name)``: the seed polyline of a shipped case, shape (N, 2) [cm]."""
    return _reference
