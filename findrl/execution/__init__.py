"""Execution: what the robot says and does for a HEL move (paper §5.1)."""
