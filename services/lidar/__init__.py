"""LiDAR drivers: the RPLIDAR and YDLIDAR serial protocols and their backends."""
