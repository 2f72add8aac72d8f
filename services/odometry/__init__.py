"""Wheel odometry: differential-drive integration of encoder ticks."""
