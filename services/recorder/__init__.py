"""The recorder: everything under a robot's prefix, written to MCAP."""
