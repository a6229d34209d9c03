"""Curves whose control points and weights are optimised for length under a clearance."""
