"""The generated per-type functions (messages/fastcodec.py) against the field specs, field by field.

Every field of every type is taken through the cases the specs define: absent (default or
missing_field), a value of the wrong type, a non-finite float, a value below or above its bounds,
and an int where a float is declared. The generated decoder must give the checker's verdict in
each case, and the generated __init__ must behave as the dataclass signature says.
"""
from __future__ import annotations

import dataclasses
import math

import msgpack
import numpy as np
import pytest

from antnav import messages as m
from antnav.messages import MessageError
from antnav.messages.codec import Field, _check
from antnav.messages.examples import example_messages

EXAMPLES = {type(msg): msg for msg in example_messages()}
CASES = [(cls, f) for cls in m.ALL_TYPES for f in dataclasses.fields(cls)]


def _wire(cls) -> dict:
    return msgpack.unpackb(EXAMPLES[cls].encode())


def _kind_of(fn) -> str:
    try:
        fn()
    except MessageError as exc:
        return exc.kind
    return "ok"


@pytest.mark.parametrize("cls,f", CASES, ids=[f"{c.TYPE}.{f.name}" for c, f in CASES])
def test_every_field_decodes_as_its_spec_says(cls, f):
    spec: Field = f.metadata["spec"]
    wire = _wire(cls)

    absent = dict(wire)
    del absent[f.name]
    required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    if required:
        assert _kind_of(lambda: cls.from_wire(absent)) == "missing_field"
    else:
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        got = getattr(cls.from_wire(absent), f.name)
        assert (np.array_equal(got, default) and got.dtype == default.dtype) if isinstance(default, np.ndarray) \
            else got == default

    wrong = {"int": "7", "float": "1.5", "str": 3, "bool": 1, "array": [1, 2], "map": [1], "str_list": "ab"}
    bad = dict(wire, **{f.name: wrong[spec.kind]})
    assert _kind_of(lambda: cls.from_wire(bad)) == "wrong_field_type"
    bad = dict(wire, **{f.name: True}) if spec.kind in ("int", "float") else None
    if bad is not None:  # a bool is not a number on the wire
        assert _kind_of(lambda: cls.from_wire(bad)) == "wrong_field_type"

    if spec.kind == "float":
        for value in (math.inf, -math.inf, math.nan):
            verdict = _kind_of(lambda: cls.from_wire(dict(wire, **{f.name: value})))
            assert verdict == ("not_finite" if spec.finite else "ok"), value
        as_int = cls.from_wire(dict(wire, **{f.name: 2}))
        assert type(getattr(as_int, f.name)) is float and getattr(as_int, f.name) == 2.0
    if spec.kind in ("int", "float"):
        step = 1 if spec.kind == "int" else 0.5
        for bound, beyond in ((spec.minimum, -step), (spec.maximum, step)):
            if bound is not None:
                edge = type(wire[f.name])(bound) if spec.kind == "float" else int(bound)
                assert _kind_of(lambda: cls.from_wire(dict(wire, **{f.name: edge}))) == "ok"
                assert _kind_of(lambda: cls.from_wire(dict(wire, **{f.name: edge + beyond}))) == "out_of_range"


@pytest.mark.parametrize("cls", m.ALL_TYPES, ids=lambda c: c.TYPE)
def test_generated_decoder_keeps_exactly_what_the_checker_keeps(cls):
    """On a valid map, every field's decoded value is the checker's value (type and content)."""
    wire = _wire(cls)
    msg = cls.from_wire(wire)
    for f in dataclasses.fields(cls):
        checked = _check(cls.TYPE, f.name, f.metadata["spec"], wire[f.name])
        got = getattr(msg, f.name)
        if isinstance(checked, np.ndarray):
            assert got.dtype == checked.dtype and got.shape == checked.shape
            assert np.array_equal(got, checked, equal_nan=got.dtype.kind == "f")
        else:
            assert type(got) is type(checked) and got == checked


@pytest.mark.parametrize("cls", m.ALL_TYPES, ids=lambda c: c.TYPE)
def test_generated_init_follows_the_dataclass_signature(cls):
    example = EXAMPLES[cls]
    values = {f.name: getattr(example, f.name) for f in dataclasses.fields(cls)}
    by_position = cls(*values.values())
    by_name = cls(**values)
    for f in dataclasses.fields(cls):
        for made in (by_position, by_name):
            a, b = getattr(made, f.name), values[f.name]
            assert a is b  # handed over, not copied
    with pytest.raises(TypeError):
        cls(*values.values(), 0)  # one argument too many
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(by_name, dataclasses.fields(cls)[0].name, 0)
    replaced = dataclasses.replace(by_name)  # goes through __init__ again
    assert all(getattr(replaced, name) is value for name, value in values.items())


def test_mutable_defaults_are_fresh_and_empty_array_defaults_cannot_be_changed():
    def health():
        return m.Health(stamp=1, service="s", robot="r", pid=1, uptime_s=0.0, msgs_in={}, msgs_out={},
                        decode_errors=0, stale_drops=0, last_proc_ms=0.0)

    a, b = health(), health()
    a.extra["k"] = 1
    assert b.extra == {}  # a default map is made per message
    scan = m.Scan(stamp=1, seq=0, angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=1.0,
                  ranges=np.ones(3, np.float32))
    assert scan.intensities.shape == (0,) and scan.intensities.dtype == np.float32
    with pytest.raises(ValueError):
        scan.intensities[...] = 1.0  # shared between messages, so read-only
    with pytest.raises(ValueError):
        scan.intensities.resize(4)


def test_empty_arrays_decode_to_their_shape():
    grid = EXAMPLES[m.Grid]
    empty = dataclasses.replace(grid, points=np.zeros((0, 2), np.float32))
    back = m.Grid.decode(empty.encode())
    assert back.points.shape == (0, 2) and back.points.dtype == np.float32
    wire = msgpack.unpackb(grid.encode())
    wire["cells"] = {"dtype": "|i1", "shape": [0, 5], "data": b""}
    assert m.Grid.from_wire(wire).cells.shape == (0, 5)
    wire["cells"] = {"dtype": "|i1", "shape": [0, 5], "data": b"x"}
    with pytest.raises(MessageError) as err:
        m.Grid.from_wire(wire)
    assert err.value.kind == "array_mismatch"


def test_non_array_values_of_an_array_encode_like_arrays():
    """A list or a differently typed array given for an array field goes out in the declared dtype."""
    scan = m.Scan(stamp=1, seq=0, angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=1.0,
                  ranges=[1.0, 2.0, 3.0], intensities=np.array([1, 2, 3], np.int64))
    back = m.Scan.decode(scan.encode())
    assert back.ranges.dtype == np.float32 and back.ranges.tolist() == [1.0, 2.0, 3.0]
    assert back.intensities.dtype == np.float32 and back.intensities.tolist() == [1.0, 2.0, 3.0]
    strided = np.arange(10, dtype=np.float32)[::2]
    assert m.Scan.decode(dataclasses.replace(scan, ranges=strided).encode()).ranges.tolist() == [0, 2, 4, 6, 8]
