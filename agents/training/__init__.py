"""Training: the run's options, the loop (one update per environment step, the curriculum,
evaluations and the gate), and the collector that steps the environment."""
