"""Device emulators on pseudo-terminals: an RPLIDAR and a ROSArduinoBridge motor controller."""
