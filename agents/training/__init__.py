"""Training: the run's options, the loop (updates beside each environment step, the curriculum,
evaluations and the gate), and the collector that steps the environment."""
