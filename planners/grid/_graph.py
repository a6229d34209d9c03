"""Graphs on a grid of free nodes and A* over them: the search half of the grid planners."""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = ["GridGraph", "SearchResult", "astar", "grid_graph"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

# Neighbour offsets (dx, dy) of one half of the stencil, each with the nodes it passes
# between: a move is allowed only when those are free too, so it never cuts a forbidden
# corner of the grid.
_STENCIL_8: tuple[tuple[tuple[int, int], tuple[tuple[int, int], ...]], ...] = (
    ((1, 0), ()),
    ((0, 1), ()),
    ((1, 1), ((1, 0), (0, 1))),
    ((1, -1), ((1, 0), (0, -1))),
)
_STENCIL_16 = (
    *_STENCIL_8,
    ((2, 1), ((1, 0), (1, 1))),
    ((1, 2), ((0, 1), (1, 1))),
    ((2, -1), ((1, 0), (1, -1))),
    ((1, -2), ((0, -1), (1, -1))),
)


@dataclass(frozen=True)
class GridGraph:
    """An undirected graph on the free nodes of a 2-D grid, weighted by Euclidean length.

    Attributes:
        n_nodes: number of nodes (grid nodes, flat row-major, then any extra nodes).
        i: first end of each edge, shape (E,).
        j: second end of each edge, shape (E,).
        w: length of each edge (grid units times the spacing), shape (E,).
    """

    n_nodes: int
    i: IntArray
    j: IntArray
    w: FloatArray

    def matrix(self) -> sp.csr_matrix:
        """The symmetric sparse adjacency matrix, shape (n_nodes, n_nodes)."""
        m = sp.coo_matrix((self.w, (self.i, self.j)), shape=(self.n_nodes, self.n_nodes))
        return (m + m.T).tocsr()

    def with_edges(
        self, i: IntArray, j: IntArray, w: FloatArray, extra_nodes: int = 0
    ) -> GridGraph:
        """A copy with more edges (and ``extra_nodes`` more nodes at the end)."""
        return GridGraph(
            self.n_nodes + extra_nodes,
            np.concatenate([self.i, i]).astype(np.intp),
            np.concatenate([self.j, j]).astype(np.intp),
            np.concatenate([self.w, w]),
        )

    def without_edges(self, drop: NDArray[np.bool_]) -> GridGraph:
        """A copy without the edges flagged in ``drop``, shape (E,)."""
        keep = ~drop
        return GridGraph(self.n_nodes, self.i[keep], self.j[keep], self.w[keep])


def grid_graph(
    free: NDArray[np.bool_],
    spacing: tuple[float, float],
    *,
    connectivity: int = 8,
    wrap: tuple[bool, bool] = (False, False),
) -> GridGraph:
    """The graph of moves between free nodes of a grid.

    Args:
        free: free flag of each node, shape (ny, nx).
        spacing: (dx, dy), the grid spacing along each axis (any unit; edge weights use it).
        connectivity: 8 (king moves) or 16 (king and knight moves).
        wrap: whether the x or y axis is periodic (a joint with a full turn of range).

    Returns:
        The graph; node k is row k // nx, column k % nx.
    """
    if connectivity not in (8, 16):
        raise ValueError(f"connectivity must be 8 or 16 (got {connectivity})")
    ny, nx = free.shape
    stencil = _STENCIL_8 if connectivity == 8 else _STENCIL_16
    parts_i, parts_j, parts_w = [], [], []

    def shifted(ddx: int, ddy: int) -> NDArray[np.bool_]:
        """out[y, x] = free[y + ddy, x + ddx], False beyond an edge that does not wrap."""
        out = np.roll(free, (-ddy, -ddx), axis=(0, 1))
        if not wrap[0]:
            if ddx > 0:
                out[:, nx - ddx :] = False
            elif ddx < 0:
                out[:, :-ddx] = False
        if not wrap[1]:
            if ddy > 0:
                out[ny - ddy :, :] = False
            elif ddy < 0:
                out[:-ddy, :] = False
        return out

    for (dx, dy), between in stencil:
        ok = free & shifted(dx, dy)
        for bx, by in between:
            ok &= shifted(bx, by)
        src = np.flatnonzero(ok)
        sy, sx = np.divmod(src, nx)
        parts_i.append(src)
        parts_j.append(((sy + dy) % ny) * nx + (sx + dx) % nx)
        parts_w.append(np.full(src.size, math.hypot(dx * spacing[0], dy * spacing[1])))
    return GridGraph(
        ny * nx,
        np.concatenate(parts_i).astype(np.intp),
        np.concatenate(parts_j).astype(np.intp),
        np.concatenate(parts_w),
    )


@dataclass(frozen=True)
class SearchResult:
    """What a graph search found.

    Attributes:
        nodes: the path's node indices from source to target, shape (K,); empty when none.
        cost: its total weight (inf when there is none).
        expanded: nodes taken off the open list.
        generated: nodes put on it (with repeats).
    """

    nodes: IntArray
    cost: float
    expanded: int
    generated: int


def astar(
    matrix: sp.csr_matrix,
    source: int,
    target: int,
    heuristic: Callable[[int], float],
) -> SearchResult:
    """A* from ``source`` to ``target`` on a non-negative sparse graph.

    The open list is ranked by g + h (cost so far plus the heuristic), not by h alone; with
    an admissible, consistent ``heuristic`` the first time ``target`` is expanded its cost is
    the shortest-path cost.

    Args:
        matrix: adjacency with edge weights, shape (n, n) (CSR).
        source: start node.
        target: goal node.
        heuristic: a lower bound of the remaining cost from a node to ``target``.

    Returns:
        The path, its cost and the search's counters.
    """
    indptr = matrix.indptr.tolist()
    indices = matrix.indices.tolist()
    weights = matrix.data.tolist()
    g: dict[int, float] = {source: 0.0}
    parent: dict[int, int] = {source: -1}
    closed: set[int] = set()
    h_cache: dict[int, float] = {}
    open_list: list[tuple[float, float, int]] = [(heuristic(source), 0.0, source)]
    expanded = generated = 0
    while open_list:
        _, cost, node = heapq.heappop(open_list)
        if node in closed:
            continue
        closed.add(node)
        expanded += 1
        if node == target:
            path = [node]
            while parent[path[-1]] >= 0:
                path.append(parent[path[-1]])
            return SearchResult(np.asarray(path[::-1], dtype=np.intp), cost, expanded, generated)
        for k in range(indptr[node], indptr[node + 1]):
            nxt = indices[k]
            if nxt in closed:
                continue
            new = cost + weights[k]
            if new < g.get(nxt, math.inf):
                g[nxt] = new
                parent[nxt] = node
                h = h_cache.get(nxt)
                if h is None:
                    h = h_cache[nxt] = heuristic(nxt)
                heapq.heappush(open_list, (new + h, new, nxt))
                generated += 1
    return SearchResult(np.zeros(0, dtype=np.intp), math.inf, expanded, generated)
