"""The mapper: scans accumulated into an occupancy memory in the odometry frame.

Pure modules (numpy and numba, no transport): ``memory.py`` (``OccupancyMemory``), ``params.py``
(``MapperParams``); ``service.py`` wires them to Zenoh (``scan`` + ``odom`` -> ``map``).
See docs/mapper.md.
"""
from antnav.services.mapper.errors import MapperError
from antnav.services.mapper.memory import OccupancyMemory, Update, warmup
from antnav.services.mapper.params import MapperParams

__all__ = ["MapperError", "MapperParams", "OccupancyMemory", "Update", "warmup"]
