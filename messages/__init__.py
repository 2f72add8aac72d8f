"""antnav's message contract: versioned msgpack messages (msgspec structs), their JSON Schemas and key expressions."""
from .codec import MAX_PAYLOAD_BYTES, Message, MessageError, _refused, peek_type
from .keys import alive_key, param_key, robot_wildcard, split_key, status_key, topic_key
from .types import (ALL_TYPES, BY_NAME, BY_TOPIC, CmdVel, Event, Goal, Grid, Health, Map, Odometry, Path, Scan, SimState,
                    SubGoal, WheelCmd, WheelTicks)


def decode_any(payload: bytes, max_bytes: int = MAX_PAYLOAD_BYTES):
    """Decode a payload of any known type (by its `_type` tag)."""
    name = peek_type(payload, max_bytes)
    cls = BY_NAME.get(name)
    if cls is None:
        raise _refused(bytes(payload), MessageError("wrong_type", f"unknown message type {name!r}"))
    return cls.decode(payload, max_bytes)


__all__ = ["ALL_TYPES", "BY_NAME", "BY_TOPIC", "CmdVel", "Event", "Goal", "Grid", "Health", "MAX_PAYLOAD_BYTES",
           "Map", "Message", "MessageError", "Odometry", "Path", "Scan", "SimState", "SubGoal", "WheelCmd", "WheelTicks",
           "alive_key", "decode_any", "param_key", "peek_type", "robot_wildcard", "split_key", "status_key",
           "topic_key"]
