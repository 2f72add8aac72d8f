"""The motor's stop on a lost upstream service (services/motor/service.py, MotorStage.liveliness)."""
from __future__ import annotations

import pytest

from antnav.messages import CmdVel
from antnav.services.motor.service import MotorParams, MotorStage

MS = 1_000_000


def cmd(stamp: int, v: float = 0.3) -> CmdVel:
    return CmdVel(stamp=stamp, source_stamp=stamp, scan_stamp=stamp, v=v, omega=0.0)


def test_losing_a_service_that_was_alive_stops_at_once_and_holds_until_it_is_back():
    st = MotorStage(MotorParams())
    for name in ("lidar", "odometry", "planner", "recorder"):
        assert st.liveliness(name, True) is None
    assert st.command(cmd(0), 0) is not None and not st.stopped
    assert st.liveliness("recorder", False) is None  # not upstream: nothing changes
    assert not st.stopped
    assert st.liveliness("odometry", False) == "lost"
    assert st.stopped and st.upstream_stops == 1
    assert st.command(cmd(10 * MS), 10 * MS) is None and st.held_commands == 1  # held, not driven
    assert st.liveliness("planner", False) is None  # a second loss: still one stop
    assert st.liveliness("odometry", True) is None  # one of the two is back
    assert st.command(cmd(20 * MS), 20 * MS) is None
    assert st.liveliness("planner", True) == "back"
    assert st.command(cmd(30 * MS), 30 * MS) is not None and not st.stopped
    assert st.upstream_stops == 1 and st.held_commands == 2


def test_a_service_never_seen_alive_is_not_waited_for():
    st = MotorStage(MotorParams())
    assert st.liveliness("mapper", False) is None  # this deployment runs no mapper
    assert st.command(cmd(0), 0) is not None


def test_the_expired_deadline_after_a_loss_is_not_a_second_stop():
    st = MotorStage(MotorParams(deadline_s=0.3))
    st.liveliness("planner", True)
    st.command(cmd(0), 0)
    assert st.liveliness("planner", False) == "lost"
    assert not st.expired(400 * MS)  # already stopped by the loss
    assert st.deadline_stops == 0


@pytest.mark.parametrize("bad", ["planner", [1, 2]])
def test_upstream_must_be_a_list_of_names(bad):
    with pytest.raises(ValueError, match="upstream"):
        MotorParams(upstream=bad)


def test_an_empty_upstream_list_turns_the_watch_off():
    st = MotorStage(MotorParams(upstream=[]))
    st.liveliness("planner", True)
    st.command(cmd(0), 0)
    assert st.liveliness("planner", False) is None and not st.stopped
