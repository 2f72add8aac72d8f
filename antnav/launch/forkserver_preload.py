"""Imported by the fork server before it forks any service (see antnav/launch/forkserver.py):
every registered service's module, and what each class prepares for all its instances (the
stages' compiled kernels, loaded from numba's cache or compiled into it)."""
import gc
import logging

from antnav.launch.registry import SERVICES, service_class


def prepare_all() -> None:
    for name in SERVICES:
        try:
            service_class(name).prepare()
        except Exception as exc:  # the service prepares itself when it starts, as a cold one would
            logging.getLogger("antnav.launch").warning("fork server: %s not prepared: %r", name, exc)


prepare_all()
gc.freeze()  # out of the children's collections, so their pages stay shared with this process
