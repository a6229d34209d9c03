"""Grid planners on the workspace map and the joint grid, and the exact shortest tip path."""
