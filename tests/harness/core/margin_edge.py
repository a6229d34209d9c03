"""A scene at the margin rule's boundary, exactly: obstacles at a clearance of 2.5 or 0 cm.

At q = (0, 0) the arm lies stretched on the x axis, link 1 from (0, 0) to (30, 0), the tip at
(50, 0); an obstacle over link 1's middle, 3 or 0.5 cm above it, leaves the 0.5 cm capsule a
clearance of exactly 2.5 or 0 cm. Every number is a binary fraction, so numpy and the
compiled checker both compute the clearance exactly.
"""

from __future__ import annotations

import math

from harness.core.geometry import Circle, ConvexPolygon, Obstacle
from harness.core.kinematics import Arm
from harness.core.scenario import Scenario, WorkspaceBounds

EDGE_ARM = Arm(
    link_lengths=(30.0, 20.0),
    link_radius=0.5,
    shoulder_limits=(0.0, math.pi),
    elbow_limits=(-2.4, 2.4),
)
#: The stretched pose [rad] and its tip [cm].
EDGE_POSE = (0.0, 0.0)
EDGE_TIP = (50.0, 0.0)
#: Obstacle, and the arm's exact clearance to it at the stretched pose [cm].
EDGE_OBSTACLES: dict[str, tuple[Obstacle, float]] = {
    "disc at 2.5": (Circle((15.0, 5.0), 2.0), 2.5),
    "disc touching": (Circle((15.0, 2.5), 2.0), 0.0),
    "polygon at 2.5": (ConvexPolygon(((15.0, 3.0), (20.0, 8.0), (10.0, 8.0))), 2.5),
    "polygon touching": (ConvexPolygon(((15.0, 0.5), (20.0, 5.0), (10.0, 5.0))), 0.0),
}


def edge_scenario(obstacle: Obstacle) -> Scenario:
    """The edge arm in the default workspace with one obstacle."""
    return Scenario(
        name="edge",
        description="an obstacle at an exact clearance from the stretched arm",
        arm=EDGE_ARM,
        workspace=WorkspaceBounds(),
        start=(0.0, 40.0),
        goal=(-40.0, 20.0),
        obstacles=(obstacle,),
    )
