"""Motor controller bridge: the ROSArduinoBridge protocol, its backend and the safety stop."""
