"""antnav: real-time LiDAR obstacle avoidance for small robots.

The installed package holds three parts, side by side in the repository:
``antnav.messages`` (the folder ``messages/``: the message contract), ``antnav.services``
(the folder ``services/``: one package per process of the stack, and the runtime shell they
run in) and the rest of ``antnav`` (the folder ``antnav/``: the command line, the tools over
recordings, the launcher, the benchmarks, the importers and the grid-world runner).
"""
