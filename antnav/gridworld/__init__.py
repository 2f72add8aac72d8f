"""The grid-world runner: the paper's discrete simulation, its tables and the full-map yardstick."""
