"""What runs write: atomic files, CSV logs, checkpoints, and the progress line."""
