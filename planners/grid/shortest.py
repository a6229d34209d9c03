"""The reference: the shortest collision-free tip path with the scenario's IK branch fixed.

With the branch fixed the free space is the acceptable region of the workspace map (less the
clearance margin), and the tip path length has a true minimum: straight segments and arcs
along the forbidden boundary. Three steps find it: a Dijkstra search on a 16-connected grid
of that region (which picks the way round the obstacles), string pulling, and the exact
taut refinement of :mod:`planners.grid._taut`, whose result does not depend on the grid.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from harness.core.fields import Fields
from harness.core.polyline import polyline_length
from harness.core.scenario import Scenario
from harness.core.workspace import MAX_GRID_POINTS
from planners import BudgetTracker, Found, NoPath, Planner, PlanningError, SampledPath
from planners.grid._freespace import FreeSpace, Grid
from planners.grid._graph import astar, grid_graph
from planners.grid._proof import prove_disconnected
from planners.grid._taut import TautSettings, string_pull, tighten

if TYPE_CHECKING:
    from typing import Self

__all__ = ["PLANNER", "GridRoute", "ShortestPlanner", "grid_route", "resample", "shortest_path"]

FloatArray = NDArray[np.float64]
DEFAULT_RESOLUTION_CM = 1.0
DEFAULT_SAFETY_CM = 0.01
DEFAULT_SAMPLE_STEP_CM = 0.1
VERIFY_STEP_CM = 0.02
MAX_LAZY_ROUNDS = 20
#: Lazy rounds of a search that may give up (``exhaustive=False``): its caller has proofs
#: and an exhaustive search to fall back on.
QUICK_LAZY_ROUNDS = 4
REFINE_AGAIN = 4
#: Each retried grid search is this many times finer than the one before.
REFINE_GRID = 2
#: The finest grid searched [cm].
MIN_RESOLUTION_CM = 0.125
#: Grid searches that fail before the proofs are tried (a narrow passage is usually found
#: by the second grid, which costs less than the proofs).
PROVE_AFTER = 2
#: Most grid nodes one search builds (the bound of ``harness analyse``).
MAX_GRID_NODES = MAX_GRID_POINTS


@dataclass(frozen=True)
class GridRoute:
    """A free path found on the grid, from the exact start to the exact goal.

    Attributes:
        xy: its vertices, shape (K, 2) [cm].
        length_cm: its length [cm].
        nodes: free grid nodes [count].
        edges: graph edges [count].
        expanded: nodes the search expanded (all reached nodes for Dijkstra), summed over
            the lazy-validation rounds.
        rounds: searches run (1 + rounds that removed a failing edge; MAX_LAZY_ROUNDS + 1
            when the last search ran on the fully tested graph).
        resolution_cm: spacing of the grid searched [cm].
    """

    xy: FloatArray
    length_cm: float
    nodes: int
    edges: int
    expanded: int = 0
    rounds: int = 1
    resolution_cm: float = math.nan


def _attach(
    space: FreeSpace, grid: Grid, point: tuple[float, float], node: int, step: float
) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
    """Edges from an off-grid point (graph node ``node``) to nearby free nodes it sees."""
    near = grid.nearest_nodes(point, 2.5 * grid.resolution_cm)
    pts = grid.point(near)
    ok = space.segments_free(np.repeat(np.asarray(point)[None], near.size, 0), pts, step)
    near, pts = near[ok], pts[ok]
    w = np.hypot(*(pts - np.asarray(point)).T)
    return np.full(near.size, node, dtype=np.intp), near.astype(np.intp), w


def _dijkstra_route(matrix: Any, start: int, goal: int) -> tuple[list[int], float, int]:
    """Dijkstra from ``start``: (the nodes to ``goal``, empty when unreached; its cost [cm],
    inf when unreached; the number of nodes reached)."""
    dist, pred = dijkstra(matrix, directed=False, indices=start, return_predecessors=True)
    cost = float(dist[goal])
    nodes = [goal] if math.isfinite(cost) else []
    while nodes and nodes[-1] != start:
        nodes.append(int(pred[nodes[-1]]))
    nodes.reverse()
    return nodes, cost, int(np.isfinite(dist).sum())


def grid_route(
    scenario: Scenario,
    space: FreeSpace,
    grid: Grid,
    *,
    planner: str,
    connectivity: int = 16,
    step_cm: float = 0.05,
    search: str = "dijkstra",
    exhaustive: bool = True,
) -> GridRoute:
    """Dijkstra (or A*) on the grid graph, the start and goal joined to the free nodes they see.

    A grid edge joins two free nodes (and the nodes it passes between), which does not prove
    the segment free; the edges of the path found are therefore tested exactly, and any that
    fail are removed and the search rerun (lazy validation). After ``MAX_LAZY_ROUNDS`` such
    rounds every remaining edge is tested and Dijkstra run once more on the free ones.

    Args:
        scenario: the problem.
        space: the free region.
        grid: its classified grid.
        planner: name for messages.
        connectivity: 8 or 16.
        step_cm: sample spacing of the exact segment tests [cm].
        search: "dijkstra" (scipy) or "astar" (:func:`planners.grid._graph.astar` with the
            Euclidean distance to the goal as heuristic, admissible and consistent).
        exhaustive: once the lazy rounds are spent, test every edge left and search again
            (True), or give up with ``unresolved`` (False: the caller has a cheaper way on).

    Raises:
        NoPath: the start or goal sees no free node, no route joins them, or
            ``unresolved`` when the lazy rounds are spent and ``exhaustive`` is False.
    """
    res = grid.resolution_cm
    graph = grid_graph(grid.free, (res, res), connectivity=connectivity)
    n = graph.n_nodes
    start, goal = n, n + 1
    si, sj, sw = _attach(space, grid, scenario.start, start, step_cm)
    gi, gj, gw = _attach(space, grid, scenario.goal, goal, step_cm)
    if not si.size:
        raise NoPath(planner, "start_enclosed", f"no free grid node within {2.5 * res:g} cm")
    if not gi.size:
        raise NoPath(planner, "goal_enclosed", f"no free grid node within {2.5 * res:g} cm")
    direct = space.segments_free(np.asarray([scenario.start]), np.asarray([scenario.goal]), step_cm)
    extra_i, extra_j = np.concatenate([si, gi]), np.concatenate([sj, gj])
    extra_w = np.concatenate([sw, gw])
    if direct[0]:
        d = math.dist(scenario.start, scenario.goal)
        extra_i, extra_j = np.append(extra_i, start), np.append(extra_j, goal)
        extra_w = np.append(extra_w, d)
    graph = graph.with_edges(extra_i, extra_j, extra_w, extra_nodes=2)
    points = np.concatenate([grid.point(np.arange(n)), [scenario.start, scenario.goal]])
    gx, gy = scenario.goal
    px, py = points[:, 0].tolist(), points[:, 1].tolist()
    expanded = 0
    for rounds in range(1, (MAX_LAZY_ROUNDS if exhaustive else QUICK_LAZY_ROUNDS) + 1):
        matrix = graph.matrix()
        if search == "astar":
            found = astar(matrix, start, goal, lambda k: math.hypot(px[k] - gx, py[k] - gy))
            nodes, cost = found.nodes.tolist(), found.cost
            expanded += found.expanded
        else:
            nodes, cost, reached = _dijkstra_route(matrix, start, goal)
            expanded += reached
        if not math.isfinite(cost):
            raise NoPath(planner, "disconnected", "no route joins the start and the goal")
        xy = points[nodes]
        ok = space.segments_free(xy[:-1], xy[1:], step_cm)
        if ok.all():
            return GridRoute(xy, cost, int(grid.free.sum()), len(graph.w), expanded, rounds, res)
        route = np.asarray(nodes, dtype=np.int64)
        fail = np.flatnonzero(~ok)
        a, b = route[fail], route[fail + 1]
        keys = np.concatenate([a * graph.n_nodes + b, b * graph.n_nodes + a])
        graph = graph.without_edges(
            np.isin(graph.i.astype(np.int64) * graph.n_nodes + graph.j, keys)
        )
    if not exhaustive:
        raise NoPath(planner, "unresolved", f"{QUICK_LAZY_ROUNDS} lazy rounds found no free route")
    # Clutter can hide more failing edges than lazy rounds are worth: test every edge left
    # once, so that the last search sees only free edges and its answer stands.
    ok = space.segments_free(points[graph.i], points[graph.j], step_cm)
    graph = graph.without_edges(~ok)
    nodes, cost, reached = _dijkstra_route(graph.matrix(), start, goal)
    if not math.isfinite(cost):
        raise NoPath(planner, "disconnected", "no route joins the start and the goal")
    return GridRoute(
        points[nodes],
        cost,
        int(grid.free.sum()),
        len(graph.w),
        expanded + reached,
        MAX_LAZY_ROUNDS + 1,
        res,
    )


def resample(xy: FloatArray, step_cm: float) -> tuple[FloatArray, FloatArray]:
    """A polyline's vertices plus points every ``step_cm`` or less along each segment.

    Returns:
        (u, points): arc length of each point, shape (M,) [cm], and the points, (M, 2) [cm].
    """
    seg = np.diff(xy, axis=0)
    lengths = np.hypot(*seg.T)
    keep = lengths > 1e-12
    xy = np.concatenate([xy[:1], xy[1:][keep]])
    seg, lengths = seg[keep], lengths[keep]
    n = np.maximum(np.ceil(lengths / step_cm).astype(int), 1)
    owner = np.repeat(np.arange(len(seg)), n)
    first = np.concatenate([[0], np.cumsum(n)[:-1]])
    frac = (np.arange(owner.size) - first[owner]) / n[owner]
    pts = np.concatenate([xy[owner] + frac[:, None] * seg[owner], xy[-1:]])
    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    return u, pts


@dataclass(frozen=True)
class ShortestPath:
    """The shortest path and how it was found.

    Attributes:
        xy: the taut polyline, shape (K, 2) [cm].
        length_cm: its length [cm].
        grid_length_cm: length of the grid route it started from [cm].
        pulled_length_cm: length after string pulling [cm].
        sweeps: refinement sweeps run.
        nodes: free grid nodes.
        checks: tip points tested.
        margin_cm: the clearance it keeps [cm].
        stuck: corners the refinement could not pull taut (0 when it is taut everywhere).
    """

    xy: FloatArray
    length_cm: float
    grid_length_cm: float
    pulled_length_cm: float
    sweeps: int
    nodes: int
    checks: int
    margin_cm: float
    stuck: int = 0


def _finer(s: TautSettings) -> TautSettings:
    """The refinement's settings with its segment and profile spacings REFINE_AGAIN times finer."""
    return replace(
        s,
        check_step_cm=s.check_step_cm / REFINE_AGAIN,
        profile_step_cm=s.profile_step_cm / REFINE_AGAIN,
    )


@dataclass(frozen=True)
class _Search:
    """The reference's search for a route: the problem, its free region, the grid settings.

    Attributes:
        scenario: the problem.
        space: the free region searched (the scenario's clearance plus the safety).
        resolution_cm: the first grid's spacing [cm].
        connectivity: 8 or 16.
        step_cm: sample spacing of the exact segment tests [cm].
        planner: name for messages.
    """

    scenario: Scenario
    space: FreeSpace
    resolution_cm: float
    connectivity: int
    step_cm: float
    planner: str

    def grid(
        self, resolution_cm: float, *, exhaustive: bool, space: FreeSpace | None = None
    ) -> GridRoute:
        """:func:`grid_route` on a grid of this spacing [cm] over ``space`` (default: ours)."""
        space = self.space if space is None else space
        return grid_route(
            self.scenario,
            space,
            Grid.build(space, resolution_cm),
            planner=self.planner,
            connectivity=self.connectivity,
            step_cm=self.step_cm,
            exhaustive=exhaustive,
        )

    def route(self) -> GridRoute:
        """The grid route, refined where the grid is too coarse; "no path" only with a proof.

        A grid search that finds no route proves nothing: a passage narrower than the grid
        has no free nodes. So the search is rerun on grids :data:`REFINE_GRID` times finer,
        down to :data:`MIN_RESOLUTION_CM`, and after :data:`PROVE_AFTER` grids the
        joint-space proof of :mod:`planners.grid._proof` runs (:meth:`prove`): at the
        scenario's own clearance, then at the margin searched with (the scenario's plus the
        safety). A proof ends the search; without one the finer grids are searched, then
        (where lazy rounds ran out) searched testing every edge, and only then is the answer
        ``unresolved``.

        Raises:
            NoPath: ``disconnected`` (with the proof), ``clearance`` (a proof, where a route
                exists without the scenario's margin or none is proved to keep the safety
                on top of it) or ``unresolved``.
        """
        ladder = [self.resolution_cm]
        while (finer := ladder[-1] / REFINE_GRID) >= MIN_RESOLUTION_CM * (1 - 1e-9) and math.prod(
            Grid.shape(self.scenario, finer)
        ) <= MAX_GRID_NODES:
            ladder.append(finer)
        tried: list[str] = []
        unsure: list[float] = []
        for k, res in enumerate(ladder):
            try:
                return self.grid(res, exhaustive=False)
            except NoPath as e:
                tried.append(f"{res:g} cm: {e.reason}")
                if e.reason == "unresolved":
                    unsure.append(res)
            if k + 1 == min(PROVE_AFTER, len(ladder)):
                self.prove()
        # An exhaustive search tests every edge of the grid, which costs more than the
        # proofs: it runs only where the lazy rounds ran out and nothing was proved.
        for res in unsure:
            try:
                return self.grid(res, exhaustive=True)
            except NoPath as e:
                tried.append(f"{res:g} cm with every edge tested: {e.reason}")
        raise NoPath(
            self.planner,
            "unresolved",
            f"no route on grids of {'; '.join(tried)}, and no proof that none exists",
        )

    def prove(self) -> None:
        """Try the proofs: at the scenario's clearance, then at the margin searched with.

        Raises:
            NoPath: ``disconnected`` when no path keeps the scenario's clearance
                (``clearance`` when a grid route exists without it); ``clearance`` when none
                keeps the safety on top of it, which is all a search of ``space`` can find.
        """
        sc, planner = self.scenario, self.planner
        proof = prove_disconnected(sc, sc.min_clearance_cm)
        if proof is not None:
            if sc.min_clearance_cm > 0.0 and self._route_without_margin():
                raise NoPath(
                    planner,
                    "clearance",
                    "a route exists, but not with min_clearance_cm = "
                    f"{sc.min_clearance_cm:g} ({proof.describe()})",
                )
            raise NoPath(planner, "disconnected", proof.describe())
        proof = prove_disconnected(sc, self.space.margin_cm)
        if proof is not None:
            raise NoPath(
                planner,
                "clearance",
                f"no path keeps {self.space.margin_cm:g} cm (the required clearance plus the "
                f"safety); {proof.describe()}; one with less clearance is not ruled out",
            )

    def _route_without_margin(self) -> bool:
        """Whether a grid route exists with the safety alone, without the scenario's margin."""
        bare = FreeSpace(self.scenario, self.space.margin_cm - self.scenario.min_clearance_cm)
        try:
            self.grid(self.resolution_cm, exhaustive=False, space=bare)
        except NoPath:
            return False
        return True


def shortest_path(
    scenario: Scenario,
    *,
    resolution_cm: float = DEFAULT_RESOLUTION_CM,
    safety_cm: float = DEFAULT_SAFETY_CM,
    connectivity: int = 16,
    settings: TautSettings | None = None,
    planner: str = "shortest",
) -> ShortestPath:
    """The shortest free tip path from the scenario's start to its goal.

    Args:
        scenario: the problem; ``min_clearance_cm`` is the margin kept.
        resolution_cm: spacing of the search grid [cm] (only which way round the obstacles
            the path goes depends on it).
        safety_cm: kept on top of the margin, so that the timed trajectory, which leaves the
            path samples by far less than this, stays clear [cm].
        connectivity: 8 or 16.
        settings: the refinement's resolutions.
        planner: name for messages.

    Raises:
        NoPath: ``disconnected`` with a proof that no path keeps the scenario's clearance;
            ``clearance`` with a proof that none keeps the safety on top of it;
            ``unresolved`` when no grid found a route and nothing was proved.
    """
    s = settings or TautSettings()
    margin = scenario.min_clearance_cm + safety_cm
    space = FreeSpace(scenario, margin)
    search = _Search(scenario, space, resolution_cm, connectivity, s.check_step_cm, planner)
    route = search.route()
    # The hull's chords are tested only at the profile samples: test them finely, at a
    # margin half the safety below the one searched with.
    check = FreeSpace(scenario, scenario.min_clearance_cm + 0.5 * safety_cm)
    found = _taut_route(space, check, route, s)
    if found is None:
        # No refinement of this route is free at the verification resolution (a sliver the
        # exact tests missed): start again from the route a finer grid finds.
        finer = route.resolution_cm / REFINE_GRID
        if math.prod(Grid.shape(scenario, finer)) <= MAX_GRID_NODES:
            other: GridRoute | None
            try:
                other = search.grid(finer, exhaustive=True)
            except NoPath:
                other = None
            again = _taut_route(space, check, other, s) if other is not None else None
            if other is not None and again is not None:
                found, route = again, other
    if found is None:
        raise PlanningError(
            f"planner {planner!r}: no taut path is free at the verification resolution"
        )
    return ShortestPath(
        xy=found.xy,
        length_cm=found.length_cm,
        grid_length_cm=route.length_cm,
        pulled_length_cm=found.pulled_length_cm,
        sweeps=found.sweeps,
        nodes=route.nodes,
        checks=space.checks + check.checks,
        margin_cm=margin,
        stuck=found.stuck,
    )


@dataclass(frozen=True)
class _Pulled:
    """One route pulled taut and verified."""

    xy: FloatArray
    length_cm: float
    pulled_length_cm: float
    sweeps: int
    stuck: int


def _taut_route(
    space: FreeSpace, check: FreeSpace, route: GridRoute, s: TautSettings
) -> _Pulled | None:
    """String-pull and tighten a grid route; the result, verified at ``check``'s margin at
    :data:`VERIFY_STEP_CM`, or None. A refinement that fails is rerun REFINE_AGAIN times
    finer."""
    pulled = string_pull(space, route.xy, 2.0 * s.check_step_cm)
    sweeps = 0
    for tries in (s, _finer(s)):
        taut = tighten(space, pulled, tries)
        sweeps += taut.sweeps
        if check.segments_free(taut.xy[:-1], taut.xy[1:], VERIFY_STEP_CM).all():
            return _Pulled(
                taut.xy, polyline_length(taut.xy), polyline_length(pulled), sweeps, taut.stuck
            )
    return None


class TipGridPlanner(Planner):
    """Shared options of the planners that search the tip-space grid (``shortest``,
    ``astar``, ``theta_star``), and the sampling of their paths.

    Subclasses set ``default_resolution_cm`` and ``default_connectivity``, and
    ``connectivities`` where they search fewer grids than 8- and 16-connected ones (with
    only one, the table has no ``connectivity`` to read).
    """

    default_resolution_cm: ClassVar[float]
    default_connectivity: ClassVar[int]
    connectivities: ClassVar[tuple[int, ...]] = (8, 16)
    input_names: ClassVar[tuple[str, ...]] = (
        "resolution_cm",
        "connectivity",
        "safety_cm",
        "sample_step_cm",
    )

    def __init__(
        self,
        name: str,
        *,
        resolution_cm: float | None = None,
        connectivity: int | None = None,
        safety_cm: float = DEFAULT_SAFETY_CM,
        sample_step_cm: float = DEFAULT_SAMPLE_STEP_CM,
    ) -> None:
        super().__init__(name)
        self.resolution_cm = self.default_resolution_cm if resolution_cm is None else resolution_cm
        self.connectivity = self.default_connectivity if connectivity is None else connectivity
        if self.connectivity not in self.connectivities:
            raise ValueError(
                f"connectivity must be {_choices(self.connectivities)} (got {connectivity!r})"
            )
        self.safety_cm = safety_cm
        self.sample_step_cm = sample_step_cm

    @classmethod
    def from_fields(cls, name: str, fields: Fields) -> Self:
        """Read ``resolution_cm``, ``connectivity`` (where there is a choice), ``safety_cm``
        and ``sample_step_cm``, each within the bounds of :mod:`planners.grid._bounds` (the
        grid over the workspace holds at most ``MAX_GRID_POINTS`` nodes)."""
        from planners.grid._bounds import read_safety, read_sample_step_cm, read_tip_resolution

        res = read_tip_resolution(fields, "resolution_cm", cls.default_resolution_cm)
        conn = cls.default_connectivity
        if len(cls.connectivities) > 1:
            conn = fields.integer("connectivity", conn)
            if conn not in cls.connectivities:
                fields.fail("connectivity", f"must be {_choices(cls.connectivities)}", conn)
        safety = read_safety(fields, DEFAULT_SAFETY_CM)
        step = read_sample_step_cm(fields, DEFAULT_SAMPLE_STEP_CM)
        return cls(
            name, resolution_cm=res, connectivity=conn, safety_cm=safety, sample_step_cm=step
        )

    def sampled(self, xy: FloatArray) -> SampledPath:
        """The path through the vertices ``xy`` (K, 2) [cm], sampled ``sample_step_cm`` apart
        at most, its parameter the arc length [cm]."""
        return SampledPath(*resample(xy, self.sample_step_cm))

    @abstractmethod
    def search(self, scenario: Scenario, tracker: BudgetTracker, *, seed: int) -> Found:
        """Search the grid (each subclass its own way)."""


def _choices(values: tuple[int, ...]) -> str:
    return " or ".join(str(v) for v in values)


class ShortestPlanner(TipGridPlanner):
    """The shortest collision-free tip path (the benchmark's reference), grid-independent.

    Scenario inputs (``[planners.NAME]`` with ``kind = "shortest"``), all optional:
    ``resolution_cm`` (search grid, default 1.0), ``connectivity`` (8 or 16, default 16),
    ``safety_cm`` (clearance kept on top of ``[task] min_clearance_cm``, default 0.01) and
    ``sample_step_cm`` (spacing of the output samples, default 0.1); work budgets
    ``budget_checks`` (tip points tested) and ``budget_iterations`` (refinement sweeps),
    judged on the counts at the end.
    """

    kind = "shortest"
    default_resolution_cm = DEFAULT_RESOLUTION_CM
    default_connectivity = 16
    work_units = ("checks", "iterations")

    def search(self, scenario: Scenario, tracker: BudgetTracker, *, seed: int) -> Found:
        """Find the shortest path; deterministic, so ``seed`` is unused.

        Raises:
            NoPath: no free path (see :func:`shortest_path`).
        """
        found = shortest_path(
            scenario,
            resolution_cm=self.resolution_cm,
            safety_cm=self.safety_cm,
            connectivity=self.connectivity,
            planner=self.name,
        )
        return Found(
            lambda: self.sampled(found.xy),
            checks=found.checks,
            iterations=found.sweeps,
            states=found.nodes,
            extra={
                "grid_length_cm": found.grid_length_cm,
                "pulled_length_cm": found.pulled_length_cm,
                "taut_length_cm": found.length_cm,
                "margin_cm": found.margin_cm,
                "resolution_cm": self.resolution_cm,
                "stuck_corners": float(found.stuck),
            },
        )


PLANNER = ShortestPlanner
