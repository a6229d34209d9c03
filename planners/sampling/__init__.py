"""Sampling planners: OMPL's RRT-Connect, RRT*, Informed RRT*, BIT* and PRM* on our checker."""
