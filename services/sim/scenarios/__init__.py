"""Shipped scenario files (YAML) and the Moving AI maps they reference; data only, loaded by ``services.sim.scenario``."""
