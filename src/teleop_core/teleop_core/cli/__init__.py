"""Command-line entry points of teleop_core."""
