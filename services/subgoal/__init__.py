"""Sub-goal selection: the paper's multi-constraint cost (section 3.2, Eq. 2-4).

Pure modules (numpy and numba, no transport); ``service.py`` wires them to Zenoh. Entry point:
``select_subgoal``; ``reachable`` is shared with the planners. See
docs/perception_and_subgoal.md.
"""
from antnav.services.subgoal.cost import SubgoalParams, SubgoalResult, select_subgoal, warmup
from antnav.services.subgoal.errors import GoalUnreachable, NoSubgoal, SubgoalError
from antnav.services.subgoal.frontier import frontier

__all__ = [
    "GoalUnreachable",
    "NoSubgoal",
    "SubgoalError",
    "SubgoalParams",
    "SubgoalResult",
    "frontier",
    "select_subgoal",
    "warmup",
]
