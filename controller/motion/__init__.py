"""The desired motion: contraction-wave trajectories and the live switches that never step them."""
