"""Benchmarks behind ``antnav bench``: bounded, seeded, one core, p50 / p99 against the targets."""
