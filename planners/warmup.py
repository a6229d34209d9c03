"""Compile (or load from numba's disk cache) the planners' kernels before any budget starts.

numba compiles a kernel on its first call, one specialisation per argument type signature,
and ``cache=True`` only saves the compilation, not the loading: the first call in every
process still pays for it (about 3 s cold, 0.3 to 1 s from the cache on a busy 2-core
machine). Inside a 1 s planning budget that is the difference between a path and
``no path: budget``. :func:`warm_kernels` calls each kernel once, on a tiny scene, through the
same wrappers the planners call, so that the specialisations made are exactly the
production ones (``tests/planners/test_warmup.py`` checks that a real plan after the warm-up
compiles nothing more).

Every collision kernel is :mod:`harness.core.checker`'s; they come in groups, warmed on
demand:

- ``"grid"``: the checker's serial tip tests (points, segments, rays) behind
  ``planners.grid``'s free space, the serial link-clearance batch its proof of disconnection
  uses, and the taut-string kernel (the grid planners, and the optimised curves, which start
  from the ``shortest`` path);
- ``"pose"``: the checker's per-pose validity kernels (the OMPL callbacks);
- ``"batch"``: the other batch methods of :class:`harness.core.checker.FastChecker`
  (benchmarks and tests; no planner calls them). Two of them run in parallel threads, so a
  process that forks afterwards (a sweep worker) should not warm this group.

A curve planner needs no group, and warming for it imports no kernel module. (The planner
registry imports every planner module, numba among them, as soon as any planner is built.)
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from harness.core.checker import FastChecker
    from harness.core.scenario import Scenario

__all__ = ["GROUPS", "WarmUp", "kernel_groups", "warm_kernels"]

#: Every kernel group, in the order they are warmed.
GROUPS = ("grid", "pose", "batch")
#: The groups the planners of a package call; a package not listed gets every planning group.
_GROUPS_BY_PACKAGE: dict[str, tuple[str, ...]] = {
    "planners.curves": (),
    "planners.grid": ("grid",),
    "planners.optimised": ("grid",),
    "planners.sampling": ("pose",),
}
_PLANNING_GROUPS = ("grid", "pose")

_lock = threading.Lock()
_warm: set[str] = set()


@dataclass(frozen=True)
class WarmUp:
    """What one :func:`warm_kernels` call did.

    Attributes:
        groups: the groups it compiled or loaded now (already warm ones are left out).
        time_s: its wall-clock time [s].
    """

    groups: tuple[str, ...]
    time_s: float


def kernel_groups(kinds: Iterable[str]) -> tuple[str, ...]:
    """The kernel groups that planners of the given kinds call, in :data:`GROUPS` order.

    Args:
        kinds: planner kinds (``"shortest"``, ``"bezier"``, ...); an unknown kind is skipped
            (building its planner reports it).
    """
    from planners import planner_class

    found: set[str] = set()
    for kind in kinds:
        try:
            module = planner_class(kind).__module__
        except KeyError:
            continue
        package = module.rsplit(".", 1)[0]
        found.update(_GROUPS_BY_PACKAGE.get(package, _PLANNING_GROUPS))
    return tuple(g for g in GROUPS if g in found)


def warm_kernels(kinds: Iterable[str] | None = None) -> WarmUp:
    """Compile or load every numba kernel that planners of ``kinds`` call; idempotent.

    A group already warm in this process costs nothing (a set lookup), so calling this before
    every budgeted solve is cheap. Thread-safe.

    Args:
        kinds: planner kinds; None warms every group in :data:`GROUPS`.

    Returns:
        The groups warmed by this call and the time it took [s].
    """
    t0 = time.perf_counter()
    wanted = GROUPS if kinds is None else kernel_groups(kinds)
    done: list[str] = []
    if any(g not in _warm for g in wanted):
        with _lock:
            for group in wanted:
                if group not in _warm:
                    _WARMERS[group]()
                    _warm.add(group)
                    done.append(group)
    return WarmUp(tuple(done), time.perf_counter() - t0)


def _tiny_scene() -> Scenario:
    """A scenario with one disc and one triangle: every obstacle branch of the kernels."""
    from harness.core.geometry import Circle, ConvexPolygon
    from harness.core.kinematics import Arm
    from harness.core.scenario import Scenario, WorkspaceBounds

    return Scenario(
        name="warm-up",
        description="a tiny scene that compiles the kernels",
        arm=Arm(link_radius=0.5),
        workspace=WorkspaceBounds(),
        start=(45.0, 5.0),
        goal=(5.0, 45.0),
        obstacles=(
            Circle((30.0, 30.0), 3.0),
            ConvexPolygon(((-20.0, 30.0), (-15.0, 30.0), (-17.0, 35.0))),
        ),
    )


def _warm_grid() -> None:
    from planners.grid.warmup import warm_grid

    warm_grid(_tiny_scene())
    # The proof of disconnection (planners.grid._proof) measures link clearances in batches
    # (a serial kernel: safe before a fork).
    _checker().link_clearance(np.array([[0.5, -0.5]]))


def _checker() -> FastChecker:
    from harness.core.checker import FastChecker

    return FastChecker.from_scenario(_tiny_scene(), min_clearance_cm=0.0)


def _warm_pose() -> None:
    from harness.core.checker import joint_valid, tip_valid

    c = _checker()
    # Python floats, as an OMPL state's coordinates arrive in the validity callback.
    joint_valid(0.5, -0.5, c.arm_row, c.obstacle_table)
    tip_valid(40.0, 10.0, c.arm_row, c.obstacle_table)


def _warm_batch() -> None:
    c = _checker()
    q = np.array([[0.5, -0.5]])
    xy = np.array([[40.0, 10.0]])
    c.joint_valid(q)
    c.tip_valid(xy)
    c.joint_clearance(q)
    c.link_clearance(q)
    c.classify_tips(xy)


_WARMERS: dict[str, Callable[[], None]] = {
    "grid": _warm_grid,
    "pose": _warm_pose,
    "batch": _warm_batch,
}
