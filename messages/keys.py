"""Key expressions (DESIGN.md): antnav/<robot>/<topic>, alive/, param/ and status/ per service."""
import re

PREFIX = "antnav"
_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")


class KeyError_(ValueError):
    """A robot, topic or service name that cannot be part of a key expression."""


def check_name(name: str, what: str = "name") -> str:
    if not isinstance(name, str) or not _NAME.match(name):
        raise KeyError_(f"{what} {name!r}: use letters, digits, '_' and '-' only")
    return name


def topic_key(robot: str, topic: str) -> str:
    """Data topic: antnav/<robot>/<topic> (topic may have '/' separated parts, e.g. sim/lidar)."""
    for part in topic.split("/"):
        check_name(part, "topic")
    return f"{PREFIX}/{check_name(robot, 'robot')}/{topic}"


def alive_key(robot: str, service: str) -> str:
    return f"{PREFIX}/{check_name(robot, 'robot')}/alive/{check_name(service, 'service')}"


def status_key(robot: str, service: str) -> str:
    return f"{PREFIX}/{check_name(robot, 'robot')}/status/{check_name(service, 'service')}"


def param_key(robot: str, service: str) -> str:
    return f"{PREFIX}/{check_name(robot, 'robot')}/param/{check_name(service, 'service')}"


def robot_wildcard(robot: str) -> str:
    """Everything of one robot: antnav/<robot>/**."""
    return f"{PREFIX}/{check_name(robot, 'robot')}/**"


def split_key(key: str) -> tuple[str, str]:
    """antnav/<robot>/<topic...> -> (robot, topic)."""
    parts = str(key).split("/", 2)
    if len(parts) < 3 or parts[0] != PREFIX:
        raise KeyError_(f"{key!r} is not an antnav key expression")
    return parts[1], parts[2]


def is_data_topic(topic: str) -> bool:
    """True for topics that carry messages (not liveliness, status or parameter keys)."""
    head = topic.split("/", 1)[0]
    return head not in ("alive", "status", "param")
