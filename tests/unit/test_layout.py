"""The fixed layout (messages/layout.py): the contract's map, read fast, and never a different verdict.

`encode()` writes each type with a layout in one canonical msgpack form; the reader takes exactly
that form and leaves everything else to the general decoder. So: the canonical bytes are the
same map as the general form for any msgpack reader; the reader's message equals the general
decoder's; and on altered, truncated or foreign payloads the reader either agrees with the
general decoder or steps aside (None), never accepting what the general decoder refuses.
"""
from __future__ import annotations

import dataclasses

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from antnav import messages as m
from antnav.messages import MessageError
from antnav.messages.examples import example_messages

EXAMPLES = [msg for msg in example_messages(stamp=1_700_000_000_000_000_000) if type(msg)._read_layout]
IDS = [msg.TYPE for msg in EXAMPLES]


def general(cls, payload: bytes):
    """The general path alone: the msgpack map, then from_wire."""
    return cls.from_wire(msgpack.unpackb(payload))


def assert_same(a, b):
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            assert va.dtype == vb.dtype and va.shape == vb.shape, f.name
            np.testing.assert_array_equal(va, vb)
        else:
            assert type(va) is type(vb) and (va == vb or va != va and vb != vb), f.name


def verdict(fn):
    try:
        return fn()
    except MessageError as exc:
        return exc.kind


def test_every_type_without_maps_or_string_lists_has_a_layout():
    with_layout = {cls.TYPE for cls in m.ALL_TYPES if cls._read_layout is not None}
    assert with_layout == {cls.TYPE for cls in m.ALL_TYPES} - {"Event", "Health"}
    assert m.Event.encode is m.Message.encode and m.Health.encode is m.Message.encode


@pytest.mark.parametrize("msg", EXAMPLES, ids=IDS)
def test_the_layout_is_the_contracts_map(msg):
    """Any msgpack reader sees the same map in the canonical bytes as in msgpack's own form."""
    canonical, plain = msg.encode(), msg.encode_map()
    assert canonical != plain  # a different form (int64 ints, str32, bin32)...
    assert msgpack.unpackb(canonical) == msgpack.unpackb(plain)  # ...of the same map
    assert list(msgpack.unpackb(canonical))[:2] == ["_type", "_v"]


@pytest.mark.parametrize("msg", EXAMPLES, ids=IDS)
def test_the_reader_takes_the_layout_and_leaves_the_rest(msg):
    cls = type(msg)
    fast = cls._read_layout(msg.encode())
    assert fast is not None
    assert_same(fast, general(cls, msg.encode()))
    assert_same(fast, msg)
    assert cls._read_layout(msg.encode_map()) is None  # msgpack's own form: the general path
    assert_same(cls.decode(msg.encode_map()), msg)  # which decodes it as before
    for f in dataclasses.fields(cls):
        value = getattr(fast, f.name)
        if isinstance(value, np.ndarray):
            assert not value.flags.writeable  # read-only, as the general path gives
            assert value.flags.aligned and value.ctypes.data % value.dtype.alignment == 0  # as numpy lays out


def test_a_payload_of_another_type_is_not_read():
    scan, odom = (next(x for x in EXAMPLES if x.TYPE == t) for t in ("Scan", "Odometry"))
    assert m.Odometry._read_layout(scan.encode()) is None
    assert verdict(lambda: m.Odometry.decode(scan.encode())) == "wrong_type"
    assert m.Scan._read_layout(odom.encode()) is None


def test_values_the_layout_cannot_hold_take_the_general_form():
    scan = next(x for x in EXAMPLES if x.TYPE == "Scan")
    huge = dataclasses.replace(scan, stamp=2**64 - 1)  # over int64: msgpack writes a uint64
    assert huge.encode() == huge.encode_map()
    assert m.Scan.decode(huge.encode()).stamp == 2**64 - 1
    as_int = dataclasses.replace(scan, range_min=0)  # an int in a float field travels as a float
    back = m.Scan.decode(as_int.encode())
    assert type(back.range_min) is float and back.range_min == 0.0
    wrong = dataclasses.replace(scan, range_min=True)  # a bool is written as it is, and refused
    assert wrong.encode() == wrong.encode_map()
    assert verdict(lambda: m.Scan.decode(wrong.encode())) == "wrong_field_type"
    with pytest.raises(TypeError):  # what msgpack cannot write fails as it did before
        dataclasses.replace(scan, range_max=np.float32(3.0)).encode()
    flat = dataclasses.replace(scan, ranges=np.zeros((2, 3), np.float32))  # the wrong number of axes
    assert flat.encode() == flat.encode_map()
    assert verdict(lambda: m.Scan.decode(flat.encode())) == "array_mismatch"


def test_arrays_in_the_layout():
    scan = next(x for x in EXAMPLES if x.TYPE == "Scan")
    strided = np.arange(20, dtype=np.float32)[::2]  # not contiguous: written in C order
    out = m.Scan.decode(dataclasses.replace(scan, ranges=strided).encode())
    np.testing.assert_array_equal(out.ranges, strided)
    listed = m.Scan.decode(dataclasses.replace(scan, ranges=[1.0, 2.0]).encode())  # converted as to_wire does
    assert listed.ranges.dtype == np.float32 and listed.ranges.tolist() == [1.0, 2.0]
    default = m.Scan(stamp=1, seq=0, angle_min=0.0, angle_increment=0.1, range_min=0.1, range_max=5.0,
                     ranges=np.ones(3, np.float32))
    assert m.Scan.decode(default.encode()).intensities is default.intensities  # the shared empty default
    grid = next(x for x in EXAMPLES if x.TYPE == "Grid")
    back = m.Grid.decode(grid.encode())
    assert back.cells.shape == grid.cells.shape and back.cells.dtype == np.int8
    bad = dataclasses.replace(grid, points=np.array([[1.0, np.nan]], np.float32))  # points must be finite
    assert m.Grid._read_layout(bad.encode()) is None
    assert verdict(lambda: m.Grid.decode(bad.encode())) == "not_finite"


CASES = [(msg, f) for msg in EXAMPLES for f in dataclasses.fields(msg)
         if f.metadata["spec"].kind in ("int", "float")]


@pytest.mark.parametrize("msg,f", CASES, ids=[f"{msg.TYPE}.{f.name}" for msg, f in CASES])
def test_bad_values_in_the_layout_are_refused_as_before(msg, f):
    """A canonical payload with a value its spec refuses: the reader steps aside, decode() refuses."""
    spec = f.metadata["spec"]
    bad = []
    if spec.kind == "float" and spec.finite:
        bad += [float("nan"), float("inf"), -float("inf")]
    if spec.minimum is not None:
        bad.append(type(getattr(msg, f.name))(spec.minimum) - (1 if spec.kind == "int" else 0.5))
    if spec.maximum is not None:
        bad.append(type(getattr(msg, f.name))(spec.maximum) + (1 if spec.kind == "int" else 0.5))
    for value in bad:
        payload = dataclasses.replace(msg, **{f.name: value}).encode()
        assert type(msg)._read_layout(payload) is None, value
        assert verdict(lambda: type(msg).decode(payload)) == verdict(lambda: general(type(msg), payload)), value
        assert verdict(lambda: type(msg).decode(payload)) in ("not_finite", "out_of_range"), value
    edge = spec.minimum if spec.minimum is not None else spec.maximum
    if edge is not None:  # the bound itself is valid
        payload = dataclasses.replace(msg, **{f.name: type(getattr(msg, f.name))(edge)}).encode()
        assert type(msg)._read_layout(payload) is not None


@pytest.mark.parametrize("msg", EXAMPLES, ids=IDS)
def test_every_truncation_is_refused_as_before(msg):
    payload = msg.encode()
    for n in range(len(payload)):
        assert type(msg)._read_layout(payload[:n]) is None
        assert verdict(lambda: type(msg).decode(payload[:n])) == "truncated"


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_altered_payloads_get_the_general_decoders_verdict(data):
    msg = data.draw(st.sampled_from(EXAMPLES))
    cls = type(msg)
    payload = bytearray(msg.encode())
    for _ in range(data.draw(st.integers(1, 6))):
        i = data.draw(st.integers(0, len(payload) - 1))
        action = data.draw(st.sampled_from(["set", "insert", "delete"]))
        if action == "set":
            payload[i] = data.draw(st.integers(0, 255))
        elif action == "insert":
            payload.insert(i, data.draw(st.integers(0, 255)))
        elif len(payload) > 1:
            del payload[i]
    payload = bytes(payload)
    fast = cls._read_layout(payload)
    try:
        slow = general(cls, payload)
    except MessageError:
        assert fast is None  # refused by the general decoder: never accepted by the reader
        return
    except Exception:  # not a map msgpack reads at all (e.g. bad UTF-8): decode() maps it
        assert fast is None
        return
    if fast is not None:
        assert_same(fast, slow)
    assert_same(cls.decode(payload), slow)


def test_a_bool_slot_holds_only_true_or_false():
    sub = next(x for x in EXAMPLES if x.TYPE == "SubGoal")
    payload = sub.encode()
    at = payload.index(msgpack.packb("is_goal")) + len(msgpack.packb("is_goal"))
    assert payload[at] in (0xc2, 0xc3)
    for byte, expect in ((0xc3, True), (0xc2, False)):
        assert m.SubGoal._read_layout(payload[:at] + bytes([byte]) + payload[at + 1:]).is_goal is expect
    for byte in (0x00, 0x01, 0xc0):  # 0, 1, nil: msgpack reads them, the spec refuses them
        other = payload[:at] + bytes([byte]) + payload[at + 1:]
        assert m.SubGoal._read_layout(other) is None
        assert verdict(lambda: m.SubGoal.decode(other)) == "wrong_field_type"
