"""The recorder service over the in-memory transport: what it subscribes to, counts and writes."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest
from mcap.reader import make_reader

from antnav.messages import Health, Scan
from antnav.messages.keys import status_key
from antnav.services.recorder.service import Recorder, RecorderParams
from antnav.services.runtime import ConfigError, MemoryBus, ServiceConfig, memory_service
from antnav.tools.info import describe


def scan(i: int) -> bytes:
    return Scan(stamp=time.time_ns(), seq=i, angle_min=0.0, angle_increment=0.01, range_min=0.1, range_max=8.0,
                ranges=np.full(360, 1.5, np.float32)).encode()


def wait_written(rec: Recorder, n: int, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while rec.written < n and time.monotonic() < deadline:
        time.sleep(0.01)


def test_records_the_robot_prefix_only_and_skips_shell_keys(tmp_path, capsys):
    path = str(tmp_path / "mem.mcap")
    bus = MemoryBus()
    cfg = ServiceConfig(service="recorder", robot="r1", params={"path": path, "flush_period": 0.1, "queue": 5000})
    rec, _ = memory_service(Recorder, bus, cfg)
    pub = bus.transport()
    for i in range(50):
        pub.publish("antnav/r1/scan", scan(i))
    pub.publish("antnav/r1/sim/lidar", scan(99))
    pub.publish("antnav/r1/status/other", b"\x80")  # shell key of another service: not recorded
    pub.publish("antnav/r2/scan", scan(0))  # another robot: not even received
    pub.publish("antnav/r1/event", b"garbage")  # unreadable payload: recorded raw, counted
    wait_written(rec, 52)
    # the Health report (status queryable) carries the counters while running
    health = Health.decode(pub.query(status_key("r1", "recorder"))[0][1])
    assert health.extra["received"] == 53 and health.extra["skipped"] == 1 and health.extra["dropped"] == 0
    rec.teardown()
    extra = rec.health_extra()
    # besides the 52 payloads: the recorder's own parameters, asked for when it came alive
    assert extra["params_written"] == 1
    assert extra["received"] == 53 and extra["written"] == 53 and extra["unknown"] == 1 and extra["dropped"] == 0
    # the report's msgs_in: what was written, per topic (the garbage event and its own parameters)
    assert rec.health().msgs_in == {"scan": 50, "sim/lidar": 1, "event": 2}
    assert "received 53, written 53, dropped 0, unknown 1" in capsys.readouterr().out
    info = describe(path)
    counts = {(c["topic"], c["schema"]): c["count"] for c in info["channels"]}
    assert counts == {("antnav/r1/scan", "antnav.Scan"): 50, ("antnav/r1/sim/lidar", "antnav.Scan"): 1,
                      ("antnav/r1/event", "antnav.Unknown"): 1, ("antnav/r1/event", "antnav.Event"): 1}
    meta = info["metadata"]["antnav"]
    assert meta["robot"] == "r1"
    assert json.loads(meta["params"])["queue"] == 5000
    for key in ("antnav_version", "python_version", "zenoh_version", "mcap_version", "start_time_ns"):
        assert meta[key]
    with open(path, "rb") as fh:
        seqs = [Scan.decode(m.data).seq for _s, c, m in make_reader(fh).iter_messages(log_time_order=False)
                if c.topic == "antnav/r1/scan"]
    assert seqs == list(range(50))


def test_overflow_is_counted_never_silent(tmp_path, capsys):
    """A burst larger than the queue before the writer runs: the excess is dropped and counted."""
    path = str(tmp_path / "drop.mcap")
    bus = MemoryBus()
    cfg = ServiceConfig(service="recorder", robot="r1", params={"path": path, "queue": 10})
    rec = Recorder(cfg, bus.transport())
    for i in range(15):  # the transport callback, as Zenoh would call it, with no writer yet
        rec._on_sample("antnav/r1/scan", scan(i))
    assert rec.received == 15 and rec.dropped == 5
    rec.start_in_memory()  # the writer thread starts and empties the queue
    wait_written(rec, 10)
    rec.teardown()
    assert rec.written == 10 + rec.params_written  # (its own parameters, asked for when it came alive)
    assert "dropped 5" in capsys.readouterr().out
    assert describe(path)["message_count"] == rec.written


def test_profile_file_is_stored_in_metadata(tmp_path):
    profile = tmp_path / "p.yaml"
    profile.write_text("robot: r9\nservices:\n  recorder:\n    params:\n      path: x.mcap\n")
    path = str(tmp_path / "prof.mcap")
    cfg = ServiceConfig(service="recorder", robot="r9", profile=str(profile), params={"path": path})
    rec, _ = memory_service(Recorder, MemoryBus(), cfg)
    rec.teardown()
    meta = describe(path)["metadata"]["antnav"]
    assert meta["profile"] == profile.read_text()
    assert meta["profile_path"] == str(profile)


def test_params_flags_win_over_profile_and_are_validated():
    cfg = ServiceConfig(service="recorder", params={"path": "a.mcap", "flush_period": 0.5, "queue": 7})

    class Args:
        out = "b.mcap"
        split_size = None
        split_duration = 30.0
        flush_period = None
        queue = None
        duration = None

    p = RecorderParams.from_sources(cfg, Args)
    assert (p.path, p.flush_period_s, p.queue, p.split_duration_s) == ("b.mcap", 0.5, 7, 30.0)
    with pytest.raises(ConfigError, match="output path"):
        RecorderParams.from_sources(ServiceConfig(service="recorder"))
    with pytest.raises(ConfigError, match="--flush-period"):
        RecorderParams(path="a.mcap", flush_period_s=0)
    with pytest.raises(ConfigError, match="--queue"):
        RecorderParams(path="a.mcap", queue=0)
    with pytest.raises(ConfigError, match="--split-size"):
        RecorderParams(path="a.mcap", split_size_mb=-1)
