"""Hardware: streaming trajectories to an Arduino UNO with two stepper drivers (to come)."""
