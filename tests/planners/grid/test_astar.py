"""A* against scipy's Dijkstra on the same graphs, and the two grid planners end to end."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from harness.core.kinematics import forward_kinematics
from harness.core.workspace import PointClass, classify_points
from planners import check_path
from planners.grid._freespace import FreeSpace, Grid
from planners.grid._graph import astar, grid_graph
from planners.grid.astar import AStarPlanner
from planners.grid.astar_joint import JointAStarPlanner
from planners.grid.shortest import grid_route, shortest_path


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("connectivity", [8, 16])
def test_astar_cost_equals_dijkstra_on_random_grids(seed: int, connectivity: int) -> None:
    rng = np.random.default_rng(seed)
    free = rng.random((30, 40)) > 0.3
    spacing = (0.7, 1.3)
    graph = grid_graph(free, spacing, connectivity=connectivity)
    m = graph.matrix()
    nodes = np.flatnonzero(free.ravel())
    src, dst = (int(v) for v in rng.choice(nodes, 2, replace=False))
    ix, iy = np.arange(free.size) % 40, np.arange(free.size) // 40

    def h(k: int) -> float:  # straight-line distance: admissible on this grid
        return math.hypot((ix[k] - ix[dst]) * spacing[0], (iy[k] - iy[dst]) * spacing[1])

    found = astar(m, src, dst, h)
    want = dijkstra(m, directed=False, indices=src)[dst]
    if math.isinf(want):
        assert found.nodes.size == 0 and math.isinf(found.cost)
        return
    assert found.cost == pytest.approx(want, rel=1e-12)
    # The path is a chain of graph edges from src to dst whose weights add up to its cost.
    assert found.nodes[0] == src and found.nodes[-1] == dst
    steps = zip(found.nodes[:-1], found.nodes[1:], strict=True)
    assert sum(m[a, b] for a, b in steps) == pytest.approx(want)


def test_astar_with_zero_heuristic_is_dijkstra_and_expands_more(case2) -> None:
    space = FreeSpace(case2, 0.01)
    grid = Grid.build(space, 1.0)
    m = grid_graph(grid.free, (1.0, 1.0)).matrix()
    src = int(grid.nearest_nodes(case2.start, 2.0)[0])
    dst = int(grid.nearest_nodes(case2.goal, 2.0)[0])
    pts = grid.point(np.arange(grid.free.size))
    euclid = astar(m, src, dst, lambda k: float(np.hypot(*(pts[k] - pts[dst]))))
    blind = astar(m, src, dst, lambda k: 0.0)
    assert math.isfinite(euclid.cost)
    assert euclid.cost == pytest.approx(blind.cost, rel=1e-12)
    assert euclid.expanded < blind.expanded


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_astar_planner_finds_the_dijkstra_route_and_it_is_free(request, case: str) -> None:
    sc = request.getfixturevalue(case)
    sol = AStarPlanner("astar").solve(sc, budget_s=10.0, seed=0)
    space = FreeSpace(sc, sc.min_clearance_cm + 0.01)
    ref = grid_route(sc, space, Grid.build(space, 0.5), planner="d", connectivity=8)
    assert sol.stats.extra["graph_cost_cm"] == pytest.approx(ref.length_cm, rel=1e-12)
    check = check_path(sc, "astar", sol.path)
    assert check.min_clearance_cm > 0.0
    assert np.all(classify_points(sc, sol.path.xy).classes == PointClass.ACCEPTABLE)
    assert ref.length_cm > shortest_path(sc).length_cm


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_joint_astar_returns_its_joint_path_and_both_lengths(request, case: str) -> None:
    sc = request.getfixturevalue(case)
    sol = JointAStarPlanner("astar_joint").solve(sc, budget_s=10.0, seed=0)
    q = sol.path.q
    assert q is not None
    _, tip = forward_kinematics(sc.arm, q)
    np.testing.assert_allclose(tip, sol.path.xy, atol=1e-9)
    check = check_path(sc, "astar_joint", sol.path)  # on its own joint angles
    np.testing.assert_array_equal(check.q, q)
    assert sol.stats.extra["joint_length_rad"] == pytest.approx(
        float(np.hypot(*np.diff(q, axis=0).T).sum())
    )
    assert sol.stats.extra["joint_length_rad"] == pytest.approx(
        sol.stats.extra["graph_cost_rad"], rel=1e-9
    )
    # The joint-space route is no shorter in tip space than the tip-space reference.
    assert float(np.hypot(*np.diff(sol.path.xy, axis=0).T).sum()) > shortest_path(sc).length_cm


@pytest.mark.parametrize("wrap", [(False, False), (True, False), (False, True), (True, True)])
@pytest.mark.parametrize("connectivity", [8, 16])
def test_grid_graph_edges_equal_a_plain_loop(wrap, connectivity: int) -> None:
    rng = np.random.default_rng(7)
    free = rng.random((9, 11)) > 0.25
    ny, nx = free.shape
    graph = grid_graph(free, (1.0, 2.0), connectivity=connectivity, wrap=wrap)
    moves = [((1, 0), []), ((0, 1), []), ((1, 1), [(1, 0), (0, 1)]), ((1, -1), [(1, 0), (0, -1)])]
    if connectivity == 16:
        moves += [
            ((2, 1), [(1, 0), (1, 1)]),
            ((1, 2), [(0, 1), (1, 1)]),
            ((2, -1), [(1, 0), (1, -1)]),
            ((1, -2), [(0, -1), (1, -1)]),
        ]

    def at(x: int, y: int) -> int | None:
        if wrap[0]:
            x %= nx
        if wrap[1]:
            y %= ny
        return y * nx + x if 0 <= x < nx and 0 <= y < ny and free[y, x] else None

    want = set()
    for y in range(ny):
        for x in range(nx):
            if not free[y, x]:
                continue
            for (dx, dy), between in moves:
                j = at(x + dx, y + dy)
                if j is not None and all(at(x + bx, y + by) is not None for bx, by in between):
                    want.add((y * nx + x, j, round(math.hypot(dx * 1.0, dy * 2.0), 12)))
    got = {
        (int(a), int(b), round(float(w), 12))
        for a, b, w in zip(graph.i, graph.j, graph.w, strict=True)
    }
    assert got == want
