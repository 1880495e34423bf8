"""Many trainings on Ray: the sweeps' tables and runner (`ray_sweep`) and their summary."""
