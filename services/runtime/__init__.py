"""The service runtime: config, transports and the shell every service runs in."""
from .config import ConfigError, ServiceConfig, add_common_args, config_from_args, parse_service_args
from .service import RateLimitedLog, Service, memory_service
from .transport import MemoryBus, MemoryTransport, ZenohTransport, keyexpr_matches

__all__ = [
    "ConfigError", "MemoryBus", "MemoryTransport", "RateLimitedLog", "Service", "ServiceConfig", "ZenohTransport",
    "add_common_args", "config_from_args", "keyexpr_matches", "memory_service", "parse_service_args",
]
