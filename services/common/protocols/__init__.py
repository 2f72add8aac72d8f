"""Device wire protocols, shared by the drivers (lidar, motor) and the emulators the simulator hosts."""
