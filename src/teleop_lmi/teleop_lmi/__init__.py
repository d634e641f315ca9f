"""Offline delay certificate for the teleoperation loop."""
