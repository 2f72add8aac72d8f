"""Typed errors of the sub-goal modules."""
from __future__ import annotations


class SubgoalError(ValueError):
    """A grid, pose, goal or parameter that sub-goal selection cannot use."""


class NoSubgoal(SubgoalError):
    """The grid offers no sub-goal (e.g. the robot is boxed in); ``reason`` says why.

    The reason is meant for the wire: the service puts it in its ``event`` / ``subgoal``
    message rather than only logging it.
    """

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


class GoalUnreachable(NoSubgoal):
    """With ``distance: map``: no candidate has a path to the goal on the known map (the goal is
    walled off, or lies in an obstacle's margin); ``reason`` says which."""
