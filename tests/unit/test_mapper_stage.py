"""The mapper and sub-goal stages as the services run them: pairing by stamps, the map's rate and
crop, the sub-goal's map pairings, the unreachable status and its Event, the shells in memory."""
from __future__ import annotations

import math

import numpy as np

from antnav.messages import Event, Goal, Grid, Map, Odometry, Scan, SubGoal
from antnav.services.common.grid import FREE, OCCUPIED, UNKNOWN
from antnav.services.mapper.service import MapperService
from antnav.services.mapper.service import stage_from_params as mapper_stage
from antnav.services.runtime import MemoryBus, ServiceConfig, memory_service
from antnav.services.sim.raycast import cast_rays
from antnav.services.subgoal.service import SubgoalService
from antnav.services.subgoal.service import stage_from_params as subgoal_stage

BEAMS = 360
INC = 2 * math.pi / BEAMS
MS = 1_000_000
# A box room, 4 m square, and a closed box round the point (2.5, 2.5) outside it.
ROOM = np.array([[-2, -2, 2, -2], [2, -2, 2, 2], [2, 2, -2, 2], [-2, 2, -2, -2]], dtype=float)


def scan(stamp: int, x=0.0, y=0.0, segments=ROOM) -> Scan:
    r = cast_rays(x, y, -math.pi + np.arange(BEAMS) * INC, segments, np.zeros((0, 3)), 6.0).astype(np.float32)
    r[r >= 6.0] = np.inf
    return Scan(stamp=stamp, seq=stamp // (100 * MS), angle_min=-math.pi, angle_increment=INC, range_min=0.05,
                range_max=6.0, ranges=r)


def odom(stamp: int, x=0.0, y=0.0, yaw=0.0) -> Odometry:
    return Odometry(stamp=stamp, source_stamp=stamp, x=x, y=y, yaw=yaw)


def test_scans_wait_for_odometry_at_or_after_their_stamp_and_maps_come_at_the_period():
    stage = mapper_stage({"size_cells": 100, "publish_period_s": 0.25})
    maps = []
    for k in range(10):
        t = (k + 1) * 100 * MS
        assert stage.on_scan(scan(t), t) == []  # no odometry that late yet
        maps += stage.on_odom(odom(t + 5 * MS), t + 5 * MS)
    assert [m.source_stamp // (100 * MS) for m in maps] == [1, 4, 7, 10]  # 0.25 s apart by scan stamps
    m = maps[-1]
    assert m.odom_stamp == m.source_stamp + 5 * MS and m.scans == 10 and m.size == 100
    codes = stage.memory.codes()
    h, w = m.cells.shape
    assert np.array_equal(m.cells, codes[m.row0:m.row0 + h, m.col0:m.col0 + w])
    outside = np.ones(codes.shape, dtype=bool)
    outside[m.row0:m.row0 + h, m.col0:m.col0 + w] = False
    assert (codes[outside] == UNKNOWN).all()  # the crop holds everything known
    back = Map.decode(m.encode())
    assert np.array_equal(back.cells, m.cells) and (back.row0, back.col0, back.scans) == (m.row0, m.col0, m.scans)


def test_every_scan_gives_a_map_with_period_zero_and_bad_scans_are_counted():
    stage = mapper_stage({"size_cells": 60, "publish_period_s": 0.0})
    stage.on_odom(odom(10**9), 10**9)
    assert len(stage.on_scan(scan(10**8), 10**9)) == 1
    bad = Scan(stamp=2 * 10**8, seq=2, angle_min=0.0, angle_increment=INC, range_min=5.0, range_max=1.0,
               ranges=np.ones(BEAMS, np.float32))
    assert stage.on_scan(bad, 10**9) == []  # counted and dropped, never raised
    assert stage.bad_scans == 1 and stage.health()["bad_scans"] == 1
    assert len(stage.on_scan(scan(3 * 10**8), 10**9)) == 1  # the next good scan is used


def test_a_restarted_mapper_goes_on_from_its_checkpoint():
    import json

    stage = mapper_stage({"size_cells": 60, "publish_period_s": 0.0})
    stage.on_odom(odom(10**9), 10**9)
    first = stage.on_scan(scan(10**8), 10**9)[0]
    again = mapper_stage({"size_cells": 60, "publish_period_s": 0.0})
    again.restore(json.loads(json.dumps(stage.snapshot())))  # as the service's checkpoint file holds it
    assert np.array_equal(again.memory.evidence, stage.memory.evidence) and again.memory.scans == 1
    again.on_odom(odom(10**9), 10**9)
    stage_next, again_next = stage.on_scan(scan(2 * 10**8), 10**9)[0], again.on_scan(scan(2 * 10**8), 10**9)[0]
    assert np.array_equal(stage_next.cells, again_next.cells) and again_next.scans == 2 == first.scans + 1
    other = mapper_stage({"size_cells": 80})
    other.restore(stage.snapshot())  # a checkpoint of another window: start afresh, no crash
    assert other.memory is None


def test_the_mapper_service_publishes_maps_in_memory():
    bus = MemoryBus()
    svc, _ = memory_service(MapperService, bus, ServiceConfig(service="mapper", robot="r", max_age_s=0,
                                                                params={"size_cells": 80, "publish_period_s": 0.0}))
    peer = bus.transport()
    got = []
    peer.subscribe("antnav/r/map", lambda _k, p: got.append(Map.decode(p)))
    peer.publish("antnav/r/odom", odom(10**9).encode())
    peer.publish("antnav/r/scan", scan(10**9).encode())
    svc.drain()
    assert len(got) == 1 and (got[0].cells == OCCUPIED).sum() > 50
    assert svc.health().extra["scans"] == 1


def grid_at(stamp: int, x=0.0, y=0.0) -> Grid:
    cells = np.full((9, 9), FREE, dtype=np.int8)
    return Grid(stamp=stamp, source_stamp=stamp, odom_stamp=stamp, resolution=0.1, origin_x=x - 0.4,
                origin_y=y - 0.4, robot_row=4, robot_col=4, x=x, y=y, yaw=0.0, cells=cells)


def box_map(stamp: int, closed: bool) -> Map:
    """A 200-cell window at 0.1 m (origin -10 m) with a box round (2.5, 2.5), open or closed."""
    cells = np.full((30, 30), FREE, dtype=np.int8)  # window rows/cols 110..139: x, y from 1.0 to 3.9
    cells[5, 5:26] = cells[25, 5:26] = cells[5:26, 5] = OCCUPIED
    cells[5:26, 25] = OCCUPIED
    if not closed:
        cells[12:18, 5] = FREE  # a door on its west side
    return Map(stamp=stamp, source_stamp=stamp, odom_stamp=stamp, resolution=0.1,
               origin_x=-10.0, origin_y=-10.0, size=200, row0=110, col0=110, cells=cells, x=0.0, y=0.0,
               yaw=0.0, scans=1)


GOAL = Goal(stamp=1, x=2.5, y=2.5, tolerance=0.2, goal_id=3)


def test_wait_pairing_answers_a_grid_once_the_map_of_its_scan_has_come():
    stage = subgoal_stage({"map_pairing": "wait"})
    stage.on_goal(GOAL, 0)
    assert stage.on_grid(grid_at(200), 200) == []  # its map is not there yet
    out = stage.on_map(box_map(100, closed=False), 300)
    assert out == []  # an older map does not answer it
    out = stage.on_map(box_map(200, closed=True), 300)
    assert [sg.status for sg in out if isinstance(sg, SubGoal)] == ["unreachable"]
    assert "walled off" in out[0].reason


def test_latest_pairing_uses_the_newest_map_and_none_before_the_first():
    stage = subgoal_stage({"map_pairing": "latest"})
    stage.on_goal(GOAL, 0)
    assert [sg.status for sg in stage.on_grid(grid_at(100), 100)] == ["ok"]  # nothing known yet
    stage.on_map(box_map(150, closed=True), 150)
    assert [sg.status for sg in stage.on_grid(grid_at(200), 200) if isinstance(sg, SubGoal)] == ["unreachable"]


def test_unreachable_raises_one_event_per_goal_until_it_is_reachable_again():
    stage = subgoal_stage({})
    stage.on_goal(GOAL, 0)
    stage.on_map(box_map(100, closed=True), 100)
    events = [m for t in (200, 300) for m in stage.on_grid(grid_at(t), t) if isinstance(m, Event)]
    assert len(events) == 1 and events[0].kind == "goal_unreachable" and events[0].source == "subgoal"
    assert events[0].data["goal_id"] == 3 and "walled off" in events[0].text
    stage.on_map(box_map(400, closed=False), 400)
    assert [m.status for m in stage.on_grid(grid_at(500), 500)] == ["ok"]
    stage.on_map(box_map(600, closed=True), 600)
    assert [m.TYPE for m in stage.on_grid(grid_at(700), 700)] == ["SubGoal", "Event"]


def test_a_map_that_does_not_fit_its_window_is_counted_and_ignored():
    stage = subgoal_stage({})
    stage.on_goal(GOAL, 0)
    bad = box_map(100, closed=True)
    bad = Map(stamp=100, source_stamp=100, odom_stamp=100, resolution=0.1, origin_x=-10.0, origin_y=-10.0,
              size=20, row0=0, col0=0, cells=bad.cells, x=0.0, y=0.0, yaw=0.0, scans=1)
    stage.on_map(bad, 100)
    assert [m.status for m in stage.on_grid(grid_at(200), 200)] == ["ok"] and stage.health()["bad_maps"] == 1


def test_euclidean_ignores_maps():
    stage = subgoal_stage({"distance": "euclidean", "map_pairing": "wait"})
    stage.on_goal(GOAL, 0)
    assert stage.on_map(box_map(100, closed=True), 100) == [] and not stage.maps
    assert [sg.status for sg in stage.on_grid(grid_at(200), 200)] == ["ok"]


def test_the_subgoal_service_publishes_the_event_in_memory():
    bus = MemoryBus()
    svc, _ = memory_service(SubgoalService, bus, ServiceConfig(service="subgoal", robot="r", max_age_s=0))
    peer = bus.transport()
    subgoals, events = [], []
    peer.subscribe("antnav/r/subgoal", lambda _k, p: subgoals.append(SubGoal.decode(p)))
    peer.subscribe("antnav/r/event", lambda _k, p: events.append(Event.decode(p)))
    peer.publish("antnav/r/goal", GOAL.encode())
    peer.publish("antnav/r/map", box_map(100, closed=True).encode())
    peer.publish("antnav/r/grid", grid_at(200).encode())
    svc.drain()
    assert [s.status for s in subgoals] == ["unreachable"]
    assert [(e.kind, e.source) for e in events] == [("goal_unreachable", "subgoal")]


def test_a_restarted_subgoal_goes_on_with_the_goal_in_force():
    import json

    stage = subgoal_stage({})
    stage.on_goal(GOAL, 0)
    again = subgoal_stage({})
    again.restore(json.loads(json.dumps(stage.snapshot())))
    assert again.goal == GOAL
    assert [m.status for m in again.on_grid(grid_at(100), 100)] == ["ok"]
    empty = subgoal_stage({})
    empty.restore({"goal": {"x": "not a number"}})  # a damaged checkpoint: no goal, no crash
    assert empty.goal is None
