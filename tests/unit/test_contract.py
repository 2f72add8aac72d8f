"""The message contract through the public API, field by field, and fuzzed.

Every field of every type is taken through the cases its declaration defines (read from the
type's JSON Schema, which is generated from the same declaration): absent (default or
missing_field), a value of the wrong type, a bool for a number, inf and NaN, an int for a float,
each bound and one step past it. Then the arrays (dtype, axes, sizes, data, finiteness, strided,
list and 2-D values, shared empty defaults), the header, every truncation of every type, the
forms other writers (and the old fixed layout in the recordings) use, and at least 10,000 fuzzed
inputs per type, length and shape bombs included, of which nothing but MessageError may escape.
"""
from __future__ import annotations

import math
import random
import struct

import msgpack
import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from antnav import messages as m
from antnav.messages import MessageError
from antnav.examples import example_messages

EXAMPLES = {type(msg): msg for msg in example_messages()}
SCHEMAS = {cls: cls.json_schema() for cls in m.ALL_TYPES}
# the float arrays that may hold NaN and inf (a scan's invalid readings and no-returns)
NON_FINITE_ARRAYS = {("Scan", "ranges"), ("Scan", "intensities")}


def fields_of(cls) -> list:
    return [f for f in msgspec.structs.fields(cls) if f.encode_name != "_v"]


CASES = [(cls, f) for cls in m.ALL_TYPES for f in fields_of(cls)]
IDS = [f"{c.TYPE}.{f.name}" for c, f in CASES]


def wire_of(cls) -> dict:
    return msgpack.unpackb(EXAMPLES[cls].encode())


def pack(wire) -> bytes:
    return msgpack.packb(wire, use_bin_type=True)


def verdict(cls, wire_or_payload) -> str:
    payload = wire_or_payload if isinstance(wire_or_payload, bytes) else pack(wire_or_payload)
    try:
        cls.decode(payload)
    except MessageError as exc:
        return exc.kind
    return "ok"


def kind_of(cls, name: str) -> str:
    """The field's kind as its schema publishes it: integer, number, string, boolean, map or array."""
    prop = SCHEMAS[cls]["properties"][name]
    if "type" in prop and prop["type"] != "object":
        return prop["type"]
    return "array" if "dtype" in prop.get("properties", {}) else "map"


def default_of(f):
    return f.default_factory() if f.default_factory is not msgspec.NODEFAULT else f.default


def same(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (a.dtype == b.dtype and a.shape == b.shape
                and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
    return type(a) is type(b) and a == b


def remake(msg, **changes):
    """A copy of `msg` with `changes`, through the constructor (which converts and checks them; so does
    msgspec.structs.replace from msgspec 0.21, not before)."""
    return type(msg)(**{**{f.name: getattr(msg, f.name) for f in msgspec.structs.fields(msg)}, **changes})


def assert_same(a, b):
    assert type(a) is type(b)
    for f in msgspec.structs.fields(a):
        assert same(getattr(a, f.name), getattr(b, f.name)), f.name


# ------------------------------------------------------------------------------ field by field
@pytest.mark.parametrize("cls,f", CASES, ids=IDS)
def test_every_field_decodes_as_its_declaration_says(cls, f):
    wire, name = wire_of(cls), f.encode_name
    kind = kind_of(cls, name)
    prop = SCHEMAS[cls]["properties"][name]

    absent = dict(wire)
    del absent[name]
    if f.required:
        assert verdict(cls, absent) == "missing_field"
        assert name in SCHEMAS[cls]["required"]
    else:
        got, default = getattr(cls.decode(pack(absent)), f.name), default_of(f)
        assert same(got, default)
        if isinstance(default, np.ndarray):
            assert got is default_of(f)  # the one shared empty array

    wrong = {"integer": "7", "number": "1.5", "string": 3, "boolean": 1, "array": [1, 2], "map": [1]}
    assert verdict(cls, dict(wire, **{name: wrong[kind]})) == "wrong_field_type"
    assert verdict(cls, dict(wire, **{name: None})) == "wrong_field_type"
    if kind in ("integer", "number"):  # a bool is not a number on the wire
        assert verdict(cls, dict(wire, **{name: True})) == "wrong_field_type"

    if kind == "number":
        for value in (math.inf, -math.inf, math.nan):
            assert verdict(cls, dict(wire, **{name: value})) == "not_finite", value
        as_int = getattr(cls.decode(pack(dict(wire, **{name: 2}))), f.name)
        assert type(as_int) is float and as_int == 2.0
    if kind in ("integer", "number"):
        step = 1 if kind == "integer" else 0.5
        for key, beyond in (("minimum", -step), ("maximum", step)):
            if key in prop:
                edge = int(prop[key]) if kind == "integer" else float(prop[key])
                assert verdict(cls, dict(wire, **{name: edge})) == "ok"
                assert verdict(cls, dict(wire, **{name: edge + beyond})) == "out_of_range"
        if kind == "integer" and "minimum" not in prop:
            assert verdict(cls, dict(wire, **{name: -2**63})) == "ok"
        if kind == "integer":  # uint64 travels and comes back exactly
            assert getattr(cls.decode(pack(dict(wire, **{name: 2**64 - 1}))), f.name) == 2**64 - 1


def test_the_schemas_publish_the_declared_bounds():
    """The per-field test reads bounds from the schemas: they must be there."""
    bounded = {(cls.TYPE, name): prop["minimum"] for cls in m.ALL_TYPES
               for name, prop in SCHEMAS[cls]["properties"].items() if "minimum" in prop}
    assert bounded[("Grid", "resolution")] == 1e-6 and bounded[("Scan", "range_min")] == 0.0
    assert all(bounded[(cls.TYPE, "stamp")] == 0 for cls in m.ALL_TYPES)
    assert len(bounded) == 55 and ("WheelTicks", "left") not in bounded  # old specs less Grid.scan_stamp; Map 8, SubGoal.map_stamp


@pytest.mark.parametrize("cls", m.ALL_TYPES, ids=lambda c: c.TYPE)
def test_decoded_values_have_the_declared_types(cls):
    msg = cls.decode(EXAMPLES[cls].encode())
    assert_same(msg, EXAMPLES[cls])
    py = {"integer": int, "number": float, "string": str, "boolean": bool, "map": dict, "array": np.ndarray}
    for f in fields_of(cls):
        assert type(getattr(msg, f.name)) is py[kind_of(cls, f.encode_name)], f.name


ARRAYS = [(cls, f) for cls, f in CASES if kind_of(cls, f.encode_name) == "array"]


@pytest.mark.parametrize("cls,f", ARRAYS, ids=[f"{c.TYPE}.{f.name}" for c, f in ARRAYS])
def test_every_array_field_checks_its_map(cls, f):
    wire, name = wire_of(cls), f.encode_name
    spec = SCHEMAS[cls]["properties"][name]
    dtype, shape_schema = spec["properties"]["dtype"]["const"], spec["properties"]["shape"]
    ndim, inner = shape_schema["minItems"], shape_schema.get("prefixItems", [{}])[-1].get("const")
    itemsize = np.dtype(dtype).itemsize
    good = {"dtype": dtype, "shape": [1] * (ndim - 1) + [inner or 1], "data": b"\0" * itemsize * (inner or 1)}

    def with_array(**changes):
        return verdict(cls, dict(wire, **{name: dict(good, **changes)}))

    assert with_array() == "ok"
    for other in (">f8", "<f8", "object", "V8", "<U1", "|b1", ">f4" if dtype != ">f4" else "<f4", 5, None):
        if other != dtype:
            assert with_array(dtype=other) == "wrong_field_type", other
    assert verdict(cls, dict(wire, **{name: dict(good, extra=1)})) == "wrong_field_type"
    assert verdict(cls, dict(wire, **{name: {"dtype": dtype, "shape": good["shape"]}})) == "wrong_field_type"
    assert with_array(data="\0" * len(good["data"])) == "wrong_field_type"
    assert with_array(data=list(good["data"])) == "wrong_field_type"
    # impossible sizes with no data among them: refused before numpy sees them, never ValueError or MemoryError
    for dims in ([1] * (ndim + 1), [1] * (ndim - 1), "1", None, [True] * ndim, [-1] * ndim, [1.0] * ndim,
                 [2**63] * ndim, [0] * (ndim - 1) + [2**63], [2**33] + [0] * (ndim - 1), [2**64 - 1] * ndim):
        assert with_array(shape=dims, data=b"") == "array_mismatch", dims
    assert with_array(data=good["data"] + b"\0") == "array_mismatch"
    assert with_array(data=good["data"][:-1]) == "array_mismatch"
    if inner is not None:
        assert with_array(shape=[1, inner + 1], data=b"\0" * itemsize * (inner + 1)) == "array_mismatch"
    empty = cls.decode(pack(dict(wire, **{name: dict(good, shape=[0] * ndim if inner is None else [0, inner],
                                                           data=b"")})))
    assert getattr(empty, f.name).shape == ((0,) * ndim if inner is None else (0, inner))
    if np.dtype(dtype).kind == "f":
        for bad in (np.nan, np.inf, -np.inf):
            data = np.full(inner or 1, bad, dtype).tobytes()
            allowed = (cls.TYPE, f.name) in NON_FINITE_ARRAYS
            assert with_array(data=data) == ("ok" if allowed else "not_finite"), bad


def test_grid_cells_with_an_impossible_empty_shape_is_array_mismatch():
    wire = wire_of(m.Grid)
    wire["cells"] = {"dtype": "|i1", "shape": [0, 2**63], "data": b""}
    assert verdict(m.Grid, wire) == "array_mismatch"
    wire["cells"] = {"dtype": "|i1", "shape": [0, 5], "data": b""}
    assert m.Grid.decode(pack(wire)).cells.shape == (0, 5)
    wire["cells"] = {"dtype": "|i1", "shape": [0, 5], "data": b"x"}
    assert verdict(m.Grid, wire) == "array_mismatch"


def test_map_fields_hold_finite_scalars_under_string_keys():
    wire = wire_of(m.Event)
    for value in (1, -2, 1.5, "s", True, None):
        assert m.Event.decode(pack(dict(wire, data={"k": value}))).data == {"k": value}
    for value in (math.nan, math.inf):
        assert verdict(m.Event, dict(wire, data={"k": value})) == "not_finite"
    for value in ([1], {"a": 1}, b"x"):
        assert verdict(m.Event, dict(wire, data={"k": value})) == "wrong_field_type"
    assert verdict(m.Event, dict(wire, data={b"k": 1})) == "wrong_field_type"


def test_a_bool_field_holds_only_true_or_false():
    wire = wire_of(m.SubGoal)
    for value, expect in ((True, "ok"), (False, "ok"), (0, "wrong_field_type"), (1, "wrong_field_type"),
                          (None, "wrong_field_type")):
        assert verdict(m.SubGoal, dict(wire, is_goal=value)) == expect


# ------------------------------------------------------------------------------ the header and the payload
def test_the_header_is_checked_first():
    wire = wire_of(m.Scan)
    assert verdict(m.Scan, {k: v for k, v in wire.items() if k != "_type"}) == "wrong_type"
    assert verdict(m.Scan, dict(wire, _type="Odometry")) == "wrong_type"
    assert verdict(m.Scan, dict(wire, _type=5)) == "wrong_type"
    assert verdict(m.Scan, EXAMPLES[m.Odometry].encode()) == "wrong_type"
    assert verdict(m.Scan, {k: v for k, v in wire.items() if k != "_v"}) == "unknown_version"
    for version in (0, 2, 99, -1, "1", None, [1]):
        assert verdict(m.Scan, dict(wire, _v=version)) == "unknown_version", version
    for not_a_map in ([1, 2, 3], 5, "Scan", b"x", None, 1.5):
        assert verdict(m.Scan, pack(not_a_map)) == "not_a_map"
    assert verdict(m.Scan, b"\xc1\xc1\xc1") == "not_msgpack"
    assert verdict(m.Scan, EXAMPLES[m.Scan].encode() + b"\x00") == "not_msgpack"  # trailing bytes
    assert verdict(m.Scan, b"\x81\x01\x02") == "not_msgpack"  # a key that is no string
    assert verdict(m.Scan, b"\x93\x01") == "truncated"  # a truncated non-map is truncated first
    for payload in (b"\x81\x01\x02", pack([1]), pack({"_type": 1})):
        with pytest.raises(MessageError):
            m.peek_type(payload)
    assert m.peek_type(EXAMPLES[m.Grid].encode()) == "Grid"
    with pytest.raises(MessageError) as err:
        m.decode_any(pack(dict(wire, _type="Nope")))
    assert err.value.kind == "wrong_type"


def test_size_limit_comes_before_any_parsing():
    payload = b"\xc1" * (m.MAX_PAYLOAD_BYTES + 1)  # not msgpack either: the size is refused first
    for decode in (m.Scan.decode, m.decode_any, m.peek_type):
        with pytest.raises(MessageError) as err:
            decode(payload)
        assert err.value.kind == "too_large"
    good = EXAMPLES[m.Scan].encode()
    with pytest.raises(MessageError) as err:
        m.Scan.decode(good, max_bytes=len(good) - 1)
    assert err.value.kind == "too_large"
    assert m.Scan.decode(good, max_bytes=len(good)).seq == EXAMPLES[m.Scan].seq


@pytest.mark.parametrize("cls", m.ALL_TYPES, ids=lambda c: c.TYPE)
def test_every_truncation_is_truncated(cls):
    payload = EXAMPLES[cls].encode()
    for n in range(len(payload)):
        assert verdict(cls, payload[:n]) == "truncated", n


# ------------------------------------------------------------------------------ wire forms
def old_fixed_layout(msg) -> bytes:
    """A payload in the old codec's fixed layout, as in the clips of recordings/: a map16 with
    `_type` and `_v` first, then the int, float and bool fields (ints as int64, floats as float64),
    then the str and array fields (str32; arrays with int64 sizes and bin32 data)."""
    wire = msgpack.unpackb(msg.encode())

    def value(v):
        if isinstance(v, bool):
            return b"\xc3" if v else b"\xc2"
        if isinstance(v, int):
            return b"\xd3" + struct.pack(">q", v)
        if isinstance(v, float):
            return b"\xcb" + struct.pack(">d", v)
        if isinstance(v, str):
            return b"\xdb" + struct.pack(">I", len(v.encode())) + v.encode()
        return (b"\x83" + pack("dtype") + pack(v["dtype"]) + pack("shape") + bytes([0x90 | len(v["shape"])])
                + b"".join(b"\xd3" + struct.pack(">q", s) for s in v["shape"])
                + pack("data") + b"\xc6" + struct.pack(">I", len(v["data"])) + v["data"])

    body = {k: v for k, v in wire.items() if k not in ("_type", "_v")}
    order = [k for k, v in body.items() if not isinstance(v, (str, dict))] + \
            [k for k, v in body.items() if isinstance(v, (str, dict))]
    return (b"\xde" + struct.pack(">H", len(wire)) + pack("_type") + pack(wire["_type"]) + pack("_v")
            + pack(wire["_v"]) + b"".join(pack(k) + value(body[k]) for k in order))


@pytest.mark.parametrize("msg", list(EXAMPLES.values()), ids=lambda x: x.TYPE)
def test_any_writers_form_of_the_map_decodes_the_same(msg):
    cls = type(msg)
    wire = msgpack.unpackb(msg.encode())
    assert set(wire) == {f.encode_name for f in msgspec.structs.fields(cls)} | {"_type"}
    assert wire["_type"] == cls.TYPE and wire["_v"] == cls.VERSION
    assert_same(cls.decode(pack(dict(reversed(wire.items())))), msg)  # any key order
    assert_same(cls.decode(pack(dict(wire, zz_newer_field=[1, {"a": 2}]))), msg)  # unknown keys ignored
    if not any(isinstance(v, dict) and "dtype" not in v for v in wire.values()):  # types without map fields
        old = old_fixed_layout(msg)
        assert msgpack.unpackb(old) == wire
        assert_same(cls.decode(old), msg)


def test_decoded_arrays_are_read_only_aligned_and_own_their_bytes():
    grid = m.Grid.decode(EXAMPLES[m.Grid].encode())
    payload = EXAMPLES[m.Path].encode()
    path = m.Path.decode(payload)
    for arr in (grid.cells, grid.points, path.cells, path.waypoints):
        assert not arr.flags.writeable
        assert arr.flags.aligned and arr.ctypes.data % arr.dtype.alignment == 0
        base = arr.base if arr.base is not None else arr
        while isinstance(base, np.ndarray) and base.base is not None:
            base = base.base
        assert isinstance(base, bytes) and base is not payload and len(base) == arr.nbytes
        with pytest.raises(ValueError):
            arr[...] = 0


# ------------------------------------------------------------------------------ construction
def test_constructors_take_keywords_only_and_messages_are_frozen():
    odom = EXAMPLES[m.Odometry]
    values = {f.name: getattr(odom, f.name) for f in msgspec.structs.fields(m.Odometry)}
    again = m.Odometry(**values)
    assert all(getattr(again, k) is v for k, v in values.items())  # handed over, not copied
    with pytest.raises(TypeError):
        m.Odometry(*values.values())
    with pytest.raises(TypeError):
        m.Odometry(**values, nope=1)
    with pytest.raises(AttributeError):
        again.x = 0.0
    grid = EXAMPLES[m.Grid]
    replaced = msgspec.structs.replace(grid, stamp=99)
    assert replaced.stamp == 99 and replaced.cells is grid.cells


def test_array_values_are_converted_to_the_declared_dtype():
    scan = m.Scan(stamp=1, seq=0, angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=1.0,
                  ranges=[1.0, 2.0, 3.0], intensities=np.array([1, 2, 3], np.int64))
    assert scan.ranges.dtype == np.float32 and scan.intensities.dtype == np.float32
    back = m.Scan.decode(scan.encode())
    assert back.ranges.tolist() == [1.0, 2.0, 3.0] and back.intensities.tolist() == [1.0, 2.0, 3.0]
    strided = np.arange(20, dtype=np.float32)[::2]  # not contiguous: written in C order
    out = m.Scan.decode(remake(scan, ranges=strided).encode())
    np.testing.assert_array_equal(out.ranges, strided)
    transposed = np.arange(6, dtype=np.float32).reshape(2, 3).T  # Fortran order: C order on the wire
    sim = remake(EXAMPLES[m.SimState], movers=transposed)
    np.testing.assert_array_equal(m.SimState.decode(sim.encode()).movers, transposed)
    kept = np.ones(3, np.float32)
    assert remake(scan, ranges=kept).ranges is kept
    # what the decoder would refuse is refused when the message is made
    for bad, kind in ((np.zeros((2, 3), np.float32), "array_mismatch"), (np.zeros((2, 3)), "array_mismatch")):
        with pytest.raises(MessageError) as err:
            remake(scan, ranges=bad)
        assert err.value.kind == kind
    with pytest.raises(MessageError) as err:
        remake(EXAMPLES[m.Grid], points=np.array([[1.0, np.nan]], np.float32))
    assert err.value.kind == "not_finite"
    with pytest.raises(MessageError) as err:
        remake(EXAMPLES[m.Grid], points=np.zeros((4, 3), np.float32))
    assert err.value.kind == "array_mismatch"


def test_scalar_values_travel_as_the_wire_types():
    scan = EXAMPLES[m.Scan]
    back = m.Scan.decode(remake(scan, range_min=0).encode())  # an int in a float field
    assert type(back.range_min) is float and back.range_min == 0.0
    back = m.Scan.decode(remake(scan, range_max=np.float32(3.0), seq=np.int64(7)).encode())
    assert type(back.range_max) is float and back.range_max == 3.0 and type(back.seq) is int and back.seq == 7
    wrong = remake(scan, range_min=True)  # a bool is written as it is, and refused
    assert verdict(m.Scan, wrong.encode()) == "wrong_field_type"
    for bad in (math.nan, -1.0):
        with pytest.raises(MessageError):
            remake(scan, range_min=bad)


def test_shared_empty_defaults():
    def health():
        return m.Health(stamp=1, service="s", robot="r", pid=1, uptime_s=0.0, msgs_in={}, msgs_out={},
                        decode_errors=0, stale_drops=0, last_proc_ms=0.0)

    a, b = health(), health()
    a.extra["k"] = 1
    assert b.extra == {}  # a default map is made per message
    scan = m.Scan(stamp=1, seq=0, angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=1.0,
                  ranges=np.ones(3, np.float32))
    other = msgspec.structs.replace(scan, seq=1)
    assert scan.intensities is other.intensities  # one array for every message...
    assert scan.intensities.shape == (0,) and scan.intensities.dtype == np.float32
    with pytest.raises(ValueError):
        scan.intensities[...] = 1.0  # ...so read-only
    with pytest.raises(ValueError):
        scan.intensities.resize(4)
    assert m.Scan.decode(scan.encode()).intensities is scan.intensities  # decoded empty: the same one
    grid = remake(EXAMPLES[m.Grid], points=np.zeros((0, 2), np.float32))
    back = m.Grid.decode(grid.encode())
    assert back.points.shape == (0, 2) and back.points is m.Grid.decode(grid.encode()).points


# ------------------------------------------------------------------------------ mutation and fuzzing
@settings(max_examples=300, deadline=None)
@given(st.data())
def test_altered_payloads_get_one_verdict(data):
    """Set, inserted and deleted bytes: only MessageError, the same verdict by type and by tag, and
    whatever decodes decodes again the same from its own encoding."""
    msg = data.draw(st.sampled_from(list(EXAMPLES.values())))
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
    try:
        out = cls.decode(payload)
    except MessageError as exc:
        if exc.kind != "wrong_type":
            with pytest.raises(MessageError) as again:
                m.decode_any(payload)
            assert again.value.kind in (exc.kind, "wrong_type", "not_a_map")
        return
    assert_same(m.decode_any(payload), out)
    assert_same(cls.decode(out.encode()), out)


BIG = (2**32 - 1).to_bytes(4, "big")
# msgpack headers that promise far more than any payload holds: map32, array32, str32, bin32, ext32
HEADER_BOMBS = [b"\xdf" + BIG, b"\xdd" + BIG, b"\xdb" + BIG, b"\xc6" + BIG, b"\xc9" + BIG + b"\x01",
                b"\xde\xff\xff", b"\xdc\xff\xff", b"\xda\xff\xff", b"\xc5\xff\xff", b"\xc8\xff\xff\x01"]
DEEP = b"\x91" * 100_000 + b"\x01"  # nested far beyond any recursion limit


def shape_bombs(dtype: str, ndim: int) -> list:
    """Array maps whose shape or dtype no data can back."""
    out = []
    for dims in ([2**63], [0, 2**63], [2**63, 0], [2**64 - 1, 2**64 - 1], [-1], [-(2**63)], [True], [False, 1],
                 [1.5], ["1"], [None], [[1]], [2**32], [0, 2**40], [1] * 40, []):
        out.append({"dtype": dtype, "shape": dims, "data": b""})
        out.append({"dtype": dtype, "shape": (dims + [1] * ndim)[:ndim], "data": b"\0" * 7})
    for text in (">f8", ">f4", "object", "O", "V8", "<U4", "|b1", "<f4", "|i1", "<i4", "<c16", "M8", "", None, 4):
        out.append({"dtype": text, "shape": [1] * ndim, "data": b"\0" * 8})
    return out


SCALARS = [0, 1, -1, 2**63 - 1, -(2**63), 2**64 - 1, 0.5, -0.5, math.nan, math.inf, -math.inf, True, False, None,
           "", "x", "<f4", "|i1", "<i4", b"", b"\0" * 8]


def random_value(rng: random.Random, depth: int = 0):
    """A random msgpack value, array maps with odd dtypes and shapes among them."""
    r = rng.random()
    if depth > 2 or r < 0.5:
        return rng.choice(SCALARS)
    if r < 0.65:
        return [random_value(rng, depth + 1) for _ in range(rng.randint(0, 3))]
    if r < 0.8:
        keys = rng.choices(["k", "dtype", "shape", "data"], k=rng.randint(0, 3))
        return {key: random_value(rng, depth + 1) for key in keys}
    dims = [rng.choice([0, 1, 2, 9, 2**31, 2**63, 2**64 - 1, -1, True]) for _ in range(rng.randint(0, 3))]
    return {"dtype": rng.choice(["<f4", "|i1", "<i4", ">f4", "object"]), "shape": dims,
            "data": b"\0" * rng.choice([0, 1, 4, 8, 72])}


def fuzz_inputs(msg, rng: random.Random, n: int):
    """n payloads around a valid one: bombs at every field, then random field values and random
    alterations (set, inserted, deleted bytes, spliced bomb headers, cuts) of it and of the bombs."""
    base = msg.encode()
    wire = msgpack.unpackb(base)
    seeds = [b + base for b in HEADER_BOMBS] + [base[:10] + b + base[10:] for b in HEADER_BOMBS] + [DEEP]
    keys = [k for k in wire if k != "_type"]
    for key in keys:
        spliced = pack(dict(wire, **{key: 0}))
        at = spliced.index(pack(key)) + len(pack(key))
        for bomb in HEADER_BOMBS + [DEEP]:  # the field's value replaced by the bomb's raw header
            seeds.append(spliced[:at] + bomb + spliced[at + 1:])
        value = wire[key]
        if isinstance(value, dict) and "dtype" in value:
            seeds += [pack(dict(wire, **{key: bomb})) for bomb in shape_bombs(value["dtype"], len(value["shape"]))]
    seeds.append(pack(dict(wire, zz=0))[:-1] + DEEP)  # an unknown key's value nested too deeply
    yield from seeds
    for _ in range(n - len(seeds)):
        r = rng.random()
        if r < 0.3:
            yield pack(dict(wire, **{rng.choice(keys): random_value(rng)}))
            continue
        p = bytearray(base if r < 0.7 else rng.choice(seeds))
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(p)) if p else 0
            action = rng.random()
            if action < 0.5:
                if p:
                    p[i] = rng.randrange(256)
            elif action < 0.7:
                p.insert(i, rng.randrange(256))
            elif action < 0.85:
                del p[i:i + rng.randint(1, 8)]
            else:
                p[i:i] = rng.choice(HEADER_BOMBS)
        if rng.random() < 0.1:
            p = p[:rng.randrange(len(p) + 1)]
        yield bytes(p)


@pytest.mark.parametrize("cls", m.ALL_TYPES, ids=lambda c: c.TYPE)
def test_fuzzed_inputs_only_raise_message_error(cls):
    rng = random.Random(cls.TYPE)
    count = 0
    for payload in fuzz_inputs(EXAMPLES[cls], rng, 10_000):
        count += 1
        for decode in (cls.decode, m.decode_any, m.peek_type) if count % 4 == 0 else (cls.decode,):
            try:
                decode(payload)
            except MessageError as exc:
                assert exc.kind in MessageError.KINDS
    assert count >= 10_000


def test_bombs_get_the_right_kind():
    for bomb in HEADER_BOMBS:
        assert verdict(m.Scan, bomb) == "truncated"
        assert verdict(m.Scan, pack({"_type": "Scan", "_v": 1})[:-1] + bomb) == "truncated"
    assert verdict(m.Scan, DEEP) == "not_msgpack"
    wire = wire_of(m.Scan)
    assert verdict(m.Scan, pack(dict(wire, zz=0))[:-1] + DEEP) == "not_msgpack"  # in a key no one reads
    for bomb in shape_bombs("<f4", 1):
        assert verdict(m.Scan, dict(wire, ranges=bomb)) in ("array_mismatch", "wrong_field_type")
