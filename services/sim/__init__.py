"""The simulated world: scenarios, differential-drive kinematics, collisions, moving obstacles and a ray-cast LiDAR.

The modules here are pure (numpy/numba); ``service.py`` wires the world to Zenoh.
"""
