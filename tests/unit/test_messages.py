"""Message contract: round trips, schemas, and one test per kind of bad input."""
from __future__ import annotations

import json

import msgpack
import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from antnav import messages as m
from antnav.messages import MessageError
from antnav.messages.codec import MAX_PAYLOAD_BYTES
from antnav.examples import example_messages


def samples() -> list[m.Message]:
    return example_messages(stamp=10)


def assert_same(a, b):
    assert type(a) is type(b)
    for f in msgspec.structs.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            assert va.dtype == vb.dtype and va.shape == vb.shape
            np.testing.assert_array_equal(va, vb)
        else:
            assert va == vb, f.name


@pytest.mark.parametrize("msg", samples(), ids=lambda x: x.TYPE)
def test_round_trip(msg):
    out = type(msg).decode(msg.encode())
    assert_same(msg, out)
    assert_same(msg, m.decode_any(msg.encode()))


def test_every_type_has_a_sample_and_a_topic():
    assert {type(s) for s in samples()} == set(m.ALL_TYPES)
    assert len(m.BY_TOPIC) == len(m.ALL_TYPES)


@pytest.mark.parametrize("cls", m.ALL_TYPES, ids=lambda c: c.TYPE)
def test_schema_matches_fields(cls):
    schema = cls.json_schema()
    json.dumps(schema)  # serialisable, as MCAP needs it
    names = {f.encode_name for f in msgspec.structs.fields(cls)}
    assert set(schema["properties"]) == names | {"_type", "_v"}
    assert schema["properties"]["_type"]["const"] == cls.TYPE
    required_fields = {f.encode_name for f in msgspec.structs.fields(cls) if f.required}
    assert set(schema["required"]) == required_fields | {"_type", "_v"}


def test_arrays_travel_as_raw_little_endian_bytes():
    scan = samples()[0]
    wire = msgpack.unpackb(scan.encode(), raw=False)
    assert wire["ranges"]["dtype"] == "<f4"
    assert wire["ranges"]["shape"] == [720]
    assert isinstance(wire["ranges"]["data"], bytes) and len(wire["ranges"]["data"]) == 720 * 4


def _wire(msg):
    return msgpack.unpackb(msg.encode(), raw=False)


def _pack(wire):
    return msgpack.packb(wire, use_bin_type=True)


def kind_of(payload, cls=m.Scan):
    with pytest.raises(MessageError) as info:
        cls.decode(payload)
    return info.value.kind


def test_not_msgpack():
    assert kind_of(b"\xc1\xc1\xc1") == "not_msgpack"


def test_truncated():
    payload = samples()[0].encode()
    for cut in (1, 10, len(payload) // 2, len(payload) - 1):
        assert kind_of(payload[:cut]) == "truncated"


def test_not_a_map():
    assert kind_of(_pack([1, 2, 3])) == "not_a_map"


def test_wrong_type_tag():
    assert kind_of(samples()[1].encode()) == "wrong_type"


def test_unknown_version():
    wire = _wire(samples()[0])
    wire["_v"] = 99
    assert kind_of(_pack(wire)) == "unknown_version"


def test_missing_field():
    wire = _wire(samples()[0])
    del wire["range_max"]
    assert kind_of(_pack(wire)) == "missing_field"


def test_optional_field_may_be_absent():
    wire = _wire(samples()[0])
    del wire["intensities"]
    out = m.Scan.decode(_pack(wire))
    assert out.intensities.shape == (0,)


@pytest.mark.parametrize("name,value", [("stamp", "ten"), ("angle_min", "x"), ("ranges", [1.0, 2.0]),
                                        ("seq", 1.5), ("frame", 3), ("stamp", True)])
def test_mistyped_field(name, value):
    wire = _wire(samples()[0])
    wire[name] = value
    assert kind_of(_pack(wire)) == "wrong_field_type"


@pytest.mark.parametrize("value", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_scalar_refused(value):
    wire = _wire(samples()[2])
    wire["x"] = value
    assert kind_of(_pack(wire), m.Odometry) == "not_finite"


def test_non_finite_array_refused_where_not_allowed_but_allowed_in_ranges():
    grid = samples()[3]
    wire = _wire(grid)
    pts = np.frombuffer(wire["points"]["data"], np.float32).copy()
    pts[0] = np.nan
    wire["points"]["data"] = pts.tobytes()
    assert kind_of(_pack(wire), m.Grid) == "not_finite"
    scan = m.Scan.decode(samples()[0].encode())
    assert np.isnan(scan.ranges).any() and np.isinf(scan.ranges).any()


def test_array_length_disagreeing_with_header():
    wire = _wire(samples()[0])
    wire["ranges"]["shape"] = [721]
    assert kind_of(_pack(wire)) == "array_mismatch"
    wire = _wire(samples()[0])
    wire["ranges"]["data"] = wire["ranges"]["data"][:-2]
    assert kind_of(_pack(wire)) == "array_mismatch"
    wire = _wire(samples()[3])
    wire["points"]["shape"] = [20, 3]
    wire["points"]["data"] = b"\0" * (20 * 3 * 4)
    assert kind_of(_pack(wire), m.Grid) == "array_mismatch"


def test_payload_over_size_limit():
    big = m.Scan(stamp=1, seq=0, angle_min=0.0, angle_increment=1e-6, range_min=0.0, range_max=1.0,
                 ranges=np.zeros(MAX_PAYLOAD_BYTES // 4 + 1, np.float32))
    assert kind_of(big.encode()) == "too_large"
    small = samples()[0].encode()
    with pytest.raises(MessageError) as info:
        m.Scan.decode(small, max_bytes=100)
    assert info.value.kind == "too_large"


def test_out_of_range():
    wire = _wire(samples()[0])
    wire["range_min"] = -1.0
    assert kind_of(_pack(wire)) == "out_of_range"


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=2048))
def test_arbitrary_bytes_only_raise_the_typed_error(data):
    for cls in m.ALL_TYPES:
        try:
            cls.decode(data)
        except MessageError:
            pass


@settings(max_examples=200, deadline=None)
@given(st.data())
def test_mutated_valid_payloads_only_raise_the_typed_error(data):
    payload = bytearray(data.draw(st.sampled_from([s.encode() for s in samples()])))
    for _ in range(data.draw(st.integers(1, 8))):
        i = data.draw(st.integers(0, len(payload) - 1))
        payload[i] = data.draw(st.integers(0, 255))
    try:
        m.decode_any(bytes(payload))
    except MessageError:
        pass


def test_key_expressions():
    assert m.topic_key("r1", "scan") == "antnav/r1/scan"
    assert m.alive_key("r1", "perception") == "antnav/r1/alive/perception"
    assert m.status_key("r1", "perception") == "antnav/r1/status/perception"
    assert m.param_key("r1", "planner") == "antnav/r1/param/planner"
    assert m.robot_wildcard("r1") == "antnav/r1/**"
    assert m.split_key("antnav/r1/sim/lidar") == ("r1", "sim/lidar")
    with pytest.raises(ValueError):
        m.topic_key("r 1", "scan")
    with pytest.raises(ValueError):
        m.topic_key("r1", "sc*n")
