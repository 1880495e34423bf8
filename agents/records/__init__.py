"""What runs write: atomic files, CSV logs, checkpoints, the progress line, and the CPU they
ran on."""
