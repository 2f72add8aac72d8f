"""Shipped scenario files (YAML) and the Moving AI maps they reference; data only, loaded by ``antnav.services.sim.scenario``."""
