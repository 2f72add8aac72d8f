"""The stack's declared stages, in data-flow order (services/runtime/stage.py).

Everything that runs stages without their processes takes them from here: the in-process
lockstep stack, `antnav replay --stage` and the simulated stack's profile. The mapper comes
before the sub-goal: in a `Pipeline` the map of a scan is out before the sub-goal needs it.
"""
from __future__ import annotations

from antnav.services.mapper.service import MAPPER
from antnav.services.odometry.service import ODOMETRY
from antnav.services.perception.service import PERCEPTION
from antnav.services.planner.service import PLANNER
from antnav.services.runtime.stage import StageSpec
from antnav.services.subgoal.service import SUBGOAL

STAGES: dict[str, StageSpec] = {spec.name: spec for spec in (ODOMETRY, PERCEPTION, MAPPER, SUBGOAL, PLANNER)}
