"""Hardware: streaming planar2r trajectories to an Arduino UNO with two stepper drivers."""
