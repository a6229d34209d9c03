"""The paper's figures redrawn from our code (matplotlib's object API, Agg canvas, PNG).

Figures are drawn on a :class:`~matplotlib.figure.Figure` with an Agg canvas of its own
rather than through ``pyplot``, which loads a backend, the figure manager and every
colormap; the pixels are the same.
"""

from __future__ import annotations

from collections.abc import Iterable

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

from harness.bench.colours import REFERENCE_COLOUR, PlannerIdentity, by_family, planner_colours
from harness.bench.run import RunResult
from harness.core.kinematics import forward_kinematics
from harness.core.polyline import polyline_length
from harness.core.scenario import Scenario
from harness.core.workspace import PointClass, WorkspaceMap
from harness.sim.draw import CLASS_COLOURS, draw_obstacles
from planners.family import family_label

__all__ = [
    "basis_functions",
    "basis_functions_figure",
    "bezier_weight_figure",
    "convergence_figure",
    "joints_figure",
    "nurbs_weight_figure",
    "path_figure",
    "planner_identities",
    "planners_figure",
    "workspace_figure",
]

WEIGHTS = (0.0, 0.5, 1.0, 2.0, 5.0)
TABLE2_POINTS = np.array([[49.0, 2.0], [29.0, 6.0], [23.0, 23.0], [3.0, 31.0], [1.0, 45.0]])


def _figure(figsize: tuple[float, float]) -> Figure:
    """An empty figure of ``figsize`` [inch] on an Agg canvas, as pyplot would make it."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _draw_class_map(ax: Axes, wsmap: WorkspaceMap, alpha: float | None = None) -> None:
    """The workspace map's point classes as an image, one colour a class."""
    cmap = ListedColormap([CLASS_COLOURS[c] for c in PointClass])
    half = wsmap.resolution_cm / 2.0
    extent = (wsmap.x[0] - half, wsmap.x[-1] + half, wsmap.y[0] - half, wsmap.y[-1] + half)
    ax.imshow(
        wsmap.classes,
        origin="lower",
        extent=extent,
        cmap=cmap,
        vmin=-0.5,
        vmax=len(PointClass) - 0.5,
        interpolation="nearest",
        alpha=alpha,
    )


def _weight_curves(
    ax: Axes, points: np.ndarray, index: int, degree: int, knots: np.ndarray
) -> None:
    from planners.curves import RationalCurve

    ax.plot(*points.T, "o--", color="grey", lw=1, label="control polygon")
    for w in WEIGHTS:
        weights = np.ones(len(points))
        weights[index] = w
        curve = RationalCurve(points, weights, degree, knots)
        lo, hi = curve.domain
        ax.plot(*curve.evaluate(np.linspace(lo, hi, 400)).T, label=f"$w_{index}$ = {w:g}")
    ax.annotate(f"$P_{index}$", points[index], textcoords="offset points", xytext=(6, 6))
    ax.set_aspect("equal")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    ax.legend(fontsize=8)


def bezier_weight_figure() -> Figure:
    """Figure 3: the weight w1 of a quadratic rational Bezier curve from 0 to 5."""
    from planners.curves import bezier_knots

    fig = _figure((6, 4.5))
    ax = fig.subplots()
    points = np.array([[0.0, 0.0], [5.0, 10.0], [10.0, 0.0]])
    _weight_curves(ax, points, 1, 2, np.array(bezier_knots(2)))
    ax.set_title("Weight effect on a 2nd degree rational Bezier curve (cf. paper Fig. 3)")
    fig.tight_layout()
    return fig


def nurbs_weight_figure() -> Figure:
    """Figure 5: the weight w2 of a quadratic NURBS (5 points, k = 3) from 0 to 5."""
    from planners.curves import open_uniform_knots

    fig = _figure((6, 5))
    ax = fig.subplots()
    _weight_curves(ax, TABLE2_POINTS, 2, 2, np.array(open_uniform_knots(5, 3)))
    ax.set_title("Weight effect on a NURBS curve, n+1 = 5, k = 3 (cf. paper Fig. 5)")
    fig.tight_layout()
    return fig


FIGURE4_KNOTS = {
    "(a) open uniform": (0, 0, 0, 1, 2, 3, 3, 3),
    "(b) open non-uniform": (0, 0, 0, 1, 1, 3, 3, 3),
    "(c) periodic uniform": (0, 1, 2, 3, 4, 5, 6),
    "(d) periodic non-uniform": (0, 1, 1, 2, 3, 4, 4),
}


def basis_functions(knots: np.ndarray, order: int, u: np.ndarray) -> np.ndarray:
    """Every B-spline basis function N_ik of ``knots`` at ``u``, by the Cox-de Boor recursion.

    Each N_i1 is 1 on its half-open knot span [t_i, t_(i+1)) and 0 elsewhere; a term whose
    knot span is empty (a repeated knot) is 0.

    Args:
        knots: the knot vector t, non-decreasing, shape (m,).
        order: the order k (degree k - 1), at least 1.
        u: parameter values, shape (P,).

    Returns:
        Shape (m - k, P): row i is N_ik(u).
    """
    t = np.asarray(knots, dtype=float)
    u = np.asarray(u, dtype=float)
    n = ((t[:-1, None] <= u) & (u < t[1:, None])).astype(float)
    for k in range(2, order + 1):
        left = t[k - 1 : -1] - t[:-k]
        right = t[k:] - t[1 : -k + 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.where(left[:, None] > 0, (u - t[:-k, None]) / left[:, None], 0.0)
            b = np.where(right[:, None] > 0, (t[k:, None] - u) / right[:, None], 0.0)
        n = a * n[:-1] + b * n[1:]
    return n


def basis_functions_figure(order: int = 3) -> Figure:
    """Figure 4: B-spline basis functions N_ik of the paper's four knot vectors.

    The paper's captions say n + 1 = 5, but its periodic vectors (c) and (d) have 7 knots,
    which carry 7 - k = 4 basis functions for k = 3; each panel draws what its knots carry.
    """
    fig = _figure((10, 6.5))
    axes = fig.subplots(2, 2, sharey=True)
    for ax, (title, knots) in zip(axes.ravel(), FIGURE4_KNOTS.items(), strict=True):
        t = np.asarray(knots, dtype=float)
        n = t.size - order
        u = np.linspace(t[0], t[-1] - 1e-9 * (t[-1] - t[0]), 600)  # basis elements are half-open
        for i, y in enumerate(basis_functions(t, order, u)):
            ax.plot(u, y, label=f"$N_{{{i},{order}}}$")
        ax.set_title(f"{title}: T = [{' '.join(f'{k:g}' for k in knots)}]", fontsize=9)
        ax.set_xlabel("t")
        ax.legend(fontsize=7, ncol=n)
    axes[0, 0].set_ylabel("N")
    axes[1, 0].set_ylabel("N")
    fig.suptitle(f"B-spline basis functions, order k = {order} (cf. paper Fig. 4)")
    fig.tight_layout()
    return fig


def workspace_figure(scenario: Scenario, wsmap: WorkspaceMap) -> Figure:
    """Figure 8: the classified workspace with the obstacles, start and goal."""
    fig = _figure((9, 5))
    ax = fig.subplots()
    _draw_class_map(ax, wsmap)
    draw_obstacles(ax, scenario.obstacles)
    ax.plot(*scenario.start, "g^", ms=9, label="start")
    ax.plot(*scenario.goal, "rs", ms=8, label="goal")
    counts = wsmap.counts()
    total = wsmap.classes.size
    for c in PointClass:
        share = 100.0 * counts[c.name.lower()] / total
        ax.fill([], [], color=CLASS_COLOURS[c], ec="black", label=f"{c.describe()} ({share:.1f}%)")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    ax.set_aspect("equal")
    ax.set_title(
        f"{scenario.name}: workspace analysis, {scenario.arm.elbow.value}, "
        f"grid {wsmap.resolution_cm:g} cm (cf. paper Fig. 8)"
    )
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    return fig


def path_figure(run: RunResult, wsmap: WorkspaceMap | None = None, poses: int = 5) -> Figure:
    """Figures 9 and 11: a planned path with obstacles, control polygon and arm poses."""
    scenario, plan = run.scenario, run.plan
    fig = _figure((8, 5))
    ax = fig.subplots()
    if wsmap is not None:
        forbidden = (wsmap.classes != PointClass.ACCEPTABLE).astype(float)
        half = wsmap.resolution_cm / 2.0
        extent = (wsmap.x[0] - half, wsmap.x[-1] + half, wsmap.y[0] - half, wsmap.y[-1] + half)
        ax.imshow(
            forbidden, origin="lower", extent=extent, cmap="Greys", alpha=0.15, vmin=0, vmax=1
        )
    draw_obstacles(ax, scenario.obstacles)
    curve = getattr(run.planner, "curve", None)
    if curve is not None:
        ax.plot(*curve.control_points.T, "o--", color="tab:orange", lw=1, label="control polygon")
    ax.plot(*plan.path.xy.T, color="tab:blue", lw=2, label=f"{plan.planner} path")
    idx = np.linspace(0, len(run.trajectory.time_s) - 1, poses).round().astype(int)
    elbow, tip = forward_kinematics(scenario.arm, run.trajectory.q_rad[idx])
    for k, (e, p) in enumerate(zip(elbow, tip, strict=True)):
        ax.plot(
            [0, e[0], p[0]],
            [0, e[1], p[1]],
            "-o",
            color="black",
            lw=1.5,
            ms=3,
            alpha=0.35 + 0.65 * k / max(poses - 1, 1),
        )
    ax.plot(*scenario.start, "g^", ms=9, label="start")
    ax.plot(*scenario.goal, "rs", ms=8, label="goal")
    (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    ax.set_title(
        f"{scenario.name} / {plan.planner}: length {run.arc_length_cm:.4f} cm, "
        f"min clearance {run.min_clearance_cm:.3f} cm"
    )
    ax.legend(fontsize=8, loc="lower left")
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.1, top=0.93)
    return fig


def joints_figure(run: RunResult) -> Figure:
    """Figures 10 and 12: both joint angles against time."""
    traj = run.trajectory
    fig = _figure((7, 5))
    axes = fig.subplots(2, 1, sharex=True)
    for j, (ax, name) in enumerate(zip(axes, ("θ₁", "θ₂"), strict=True)):
        ax.plot(traj.time_s, np.degrees(traj.q_rad[:, j]))
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(
        f"{run.scenario.name} / {run.plan.planner}: joint angles, motion time "
        f"{traj.duration_s:.3f} s"
    )
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.1, top=0.93, hspace=0.12)
    return fig


def planner_identities(scenario: Scenario, names: Iterable[str]) -> list[PlannerIdentity]:
    """What decides the family and colour of each named planner of a scenario: its kind and
    table; a name the scenario lacks counts as its own kind."""
    out = []
    for name in names:
        spec = scenario.planners.get(name)
        if spec is None:
            out.append(PlannerIdentity(name, name, {}))
        else:
            out.append(PlannerIdentity(name, spec.kind, spec.table))
    return out


#: Small multiples: panels a row, and each panel's width [inch].
PANEL_COLUMNS = 2
PANEL_WIDTH_IN = 6.4


def planners_figure(
    scenario: Scenario,
    wsmap: WorkspaceMap,
    paths: dict[str, np.ndarray],
    reference_cm: float,
    reference: str | None = None,
) -> Figure:
    """Every planner's tip path on the workspace map, a panel per planner family.

    Each panel (shared axes, families in display order) draws the class map, the obstacles,
    start and goal, its family's paths in their colours (:mod:`harness.bench.colours`) and,
    thin, dashed and black, the reference's path for comparison; its legend gives each
    path's length [cm] and gap to the reference [%].

    Args:
        scenario: the scenario.
        wsmap: its workspace map.
        paths: tip paths by planner name, each shape (N, 2) [cm].
        reference_cm: the reference (shortest) length [cm].
        reference: the name of the reference planner (a key of ``paths``), drawn dashed in
            every panel; None draws no reference path.
    """
    ids = planner_identities(scenario, paths)
    colours = planner_colours(planner_identities(scenario, [*scenario.planners, *paths]))
    groups = by_family(ids)
    n = max(len(groups), 1)
    cols = min(PANEL_COLUMNS, n)
    rows = -(-n // cols)
    (x0, x1), (y0, y1) = scenario.workspace.x_range, scenario.workspace.y_range
    panel_h = PANEL_WIDTH_IN * (y1 - y0) / (x1 - x0) + 0.45
    fig = _figure((PANEL_WIDTH_IN * cols + 0.6, panel_h * rows + 0.9))
    axes = fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False).ravel()
    ref_xy = np.asarray(paths[reference]) if reference in paths else None
    for ax, (family, members) in zip(axes, groups.items(), strict=False):
        _draw_class_map(ax, wsmap, alpha=0.6)
        draw_obstacles(ax, scenario.obstacles)
        for p in members:
            length = polyline_length(paths[p.name])
            gap = 100.0 * (length - reference_cm) / reference_cm
            ax.plot(
                *np.asarray(paths[p.name]).T,
                lw=1.6,
                color=colours[p.name],
                label=f"{p.name}: {length:.3f} cm ({gap:+.2f}%)",
            )
        if ref_xy is not None:
            ax.plot(
                *ref_xy.T, "--", lw=0.9, color=REFERENCE_COLOUR, zorder=4,
                label=f"reference ({reference}): {reference_cm:.3f} cm",
            )  # fmt: skip
        ax.plot(*scenario.start, "g^", ms=7, zorder=5)
        ax.plot(*scenario.goal, "rs", ms=6, zorder=5)
        ax.set_title(family_label(family), fontsize=9)
        # Lower left: the paths of the shipped cases run through the upper right half.
        ax.legend(fontsize=6.5, loc="lower left", framealpha=0.85, handlelength=1.6)
        ax.set_aspect("equal")
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.tick_params(labelsize=7)
    for ax in axes[len(groups) :]:
        ax.axis("off")
    if len(groups) < len(axes):  # a free panel holds the key to the map
        key = axes[len(groups)]
        for c in PointClass:
            key.fill([], [], color=CLASS_COLOURS[c], ec="black", label=c.describe())
        key.fill([], [], color="#7f7f7f", alpha=0.8, ec="black", label="obstacle")
        key.plot([], [], "g^", ms=7, label="start")
        key.plot([], [], "rs", ms=6, label="goal")
        key.legend(loc="center", fontsize=8, title="workspace map", title_fontsize=8)
    for ax in axes.reshape(rows, cols)[:, 0]:
        ax.set_ylabel("y [cm]", fontsize=8)
    for ax in axes.reshape(rows, cols)[-1, :]:
        ax.set_xlabel("x [cm]", fontsize=8)
    fig.suptitle(
        f"{scenario.name}: every planner's tip path, by family, on the workspace map "
        "(start ▲, goal ■; the reference dashed in every panel)",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def convergence_figure(
    scenario: Scenario,
    histories: dict[str, list[tuple[tuple[float, float], ...]]],
    reference_cm: float,
) -> Figure:
    """Best length found against time for the anytime planners, one line per seed.

    Args:
        scenario: the scenario.
        histories: per planner, each run's (time [s], best length [cm]) pairs.
        reference_cm: the reference length [cm], drawn as a line.
    """
    fig = _figure((8, 5))
    ax = fig.subplots()
    colours = matplotlib.colormaps["tab10"]
    for k, (name, runs) in enumerate(histories.items()):
        for j, run in enumerate(runs):
            t, length = np.asarray(run, dtype=float).T
            # A run that reports one point (a planner that is done at once) is a marker.
            ax.step(
                t,
                length,
                where="post",
                color=colours(k % 10),
                lw=1,
                alpha=0.5,
                marker="o" if t.size == 1 else None,
                label=f"{name} ({len(runs)} {'seed' if len(runs) == 1 else 'seeds'})"
                if j == 0
                else None,
            )
    ax.axhline(reference_cm, color="black", ls="--", lw=1, label=f"shortest {reference_cm:.3f} cm")
    ax.set_xscale("log")
    ax.set_xlabel("planning time [s]")
    ax.set_ylabel("best tip length [cm]")
    ax.set_title(f"{scenario.name}: anytime planners converging on the reference")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
