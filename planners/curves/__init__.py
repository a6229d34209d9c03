"""Curve planners: the paper's rational Bezier and NURBS, and the straight line."""
