"""Device emulators on pseudo-terminals: RPLIDAR, YDLIDAR and a ROSArduinoBridge motor controller."""
