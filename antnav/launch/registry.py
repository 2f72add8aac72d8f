"""Which class runs each service, by the name a profile uses."""
from __future__ import annotations

import importlib
import sys

SERVICES: dict[str, str] = {
    "lidar": "antnav.services.lidar.service:LidarService",
    "motor": "antnav.services.motor.service:MotorService",
    "odometry": "antnav.services.odometry.service:OdometryService",
    "perception": "antnav.services.perception.service:PerceptionService",
    "mapper": "antnav.services.mapper.service:MapperService",
    "subgoal": "antnav.services.subgoal.service:SubgoalService",
    "planner": "antnav.services.planner.service:PlannerService",
    "sim": "antnav.services.sim.service:SimService",
    "recorder": "antnav.services.recorder.service:Recorder",
    "talker": "antnav.demo:Talker",
    "listener": "antnav.demo:Listener",
}


class UnknownService(KeyError):
    pass


def service_class(name: str):
    """The Service subclass registered as `name` (or a 'module:Class' path)."""
    target = SERVICES.get(name, name if ":" in name else None)
    if target is None:
        raise UnknownService(f"no service named {name!r}; known: {', '.join(sorted(SERVICES))}")
    module, _, cls = target.partition(":")
    return getattr(importlib.import_module(module), cls)


def run_main(argv: list[str]) -> int:
    """`antnav run SERVICE [flags]`: run one service in this process until SIGINT/SIGTERM."""
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: antnav run SERVICE [--robot R] [--connect EP] ... \nservices: " + ", ".join(sorted(SERVICES)))
        return 0 if argv else 2
    try:
        cls = service_class(argv[0])
    except UnknownService as exc:
        print(f"antnav run: {exc.args[0]}", file=sys.stderr)
        return 2
    return cls.cli(argv[1:])


def program_main(argv: list[str]) -> None:
    """A service as the launcher starts it (`python -m antnav.launch.registry NAME ...`): run it,
    then end the process at once. By then the service has stopped, torn down and closed its session;
    the interpreter's own finalization (numba's and numpy's modules) would take another 0.4-0.6 s
    of every stop and does nothing a stopped service needs."""
    import logging
    import os

    code = run_main(argv)
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    program_main(sys.argv[1:])
