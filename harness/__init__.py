"""planar2r harness: scenarios, kinematics, workspace analysis, trajectories and benchmarks."""

__version__ = "0.1.0"
