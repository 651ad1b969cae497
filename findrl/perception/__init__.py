"""Perception: what the robot makes of a person's speech and gestures (paper §5.1)."""
