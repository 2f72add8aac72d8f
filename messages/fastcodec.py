"""Per-type `to_wire` / `from_wire` functions, generated from the field specs.

The generic codec walks the field table for every message; on a hop that is a loop, a call and
a dozen attribute lookups per field, and on a CPU that has just woken from idle (a 200 Hz stream
leaves it idle between messages) each of those distinct code paths costs a cache miss. So each
message type gets two straight-line functions, built once from the same specs (the way
`dataclasses` builds `__init__`):

- `to_wire(msg)`: one dict display of the wire map.
- `from_wire(wire)`: per field, the common valid value passes one inline type test (and its
  bounds); anything else, including an absent field, goes to `slow_field`, which applies the
  default or raises the typed `MessageError` exactly as the generic checker does. The message is
  then made without the dataclass `__init__` (every field is already checked).

- `__init__`: the dataclass signature and defaults, the fields given to the instance in one step
  (a frozen dataclass's own `__init__` makes one `object.__setattr__` call per field).

The generated source is kept on the class (`_WIRE_SOURCE`) for reading and debugging.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np

from .codec import Field, MessageError, _check, _check_array, _dtype, _empty

ABSENT = object()


def array_wire(value: Any, dtype: np.dtype, text: str) -> dict:
    """An array field's wire map: dtype, shape and the raw bytes in C order."""
    if type(value) is not np.ndarray or value.dtype is not dtype:
        value = np.asarray(value, dtype=dtype)
    return {"dtype": text, "shape": list(value.shape), "data": value.tobytes()}


def array_from_wire(value: Any, text: str, dtype: np.dtype, ndim: int, inner: int | None,
                    check_finite: bool) -> np.ndarray | None:
    """The array of a valid array map (read-only, over the payload's bytes); None if anything is
    off, so that the caller hands the value to the checker that names the fault."""
    if type(value) is not dict or len(value) != 3 or value.get("dtype") != text:
        return None
    shape, data = value.get("shape"), value.get("data")
    if type(shape) is not list or len(shape) != ndim or type(data) is not bytes:
        return None
    count = 1
    for size in shape:
        if type(size) is not int or size < 0:
            return None
        count *= size
    if count * dtype.itemsize != len(data) or (inner is not None and shape[-1] != inner):
        return None
    if count == 0:
        return _empty(dtype, shape)
    arr = np.frombuffer(data, dtype)
    if ndim != 1:
        arr = arr.reshape(shape)
    if check_finite and not np.isfinite(arr).all():
        return None
    return arr


def header_error(cls, wire: dict):
    """Raise the error for a map whose type tag or version is not this class's."""
    tag, version = wire.get("_type"), wire.get("_v")
    if tag != cls.TYPE:
        raise MessageError("wrong_type", f"expected {cls.TYPE!r}, got {tag!r}")
    raise MessageError("unknown_version", f"{cls.TYPE} version {version!r}; this build reads {cls.VERSION}")


def _slow_field(type_name: str, name: str, spec: Field, default: Callable[[], Any] | None):
    def slow_field(value):
        if value is ABSENT:
            if default is None:
                raise MessageError("missing_field", f"{type_name}.{name}")
            return default()  # optional field, absent: its default
        if spec.kind == "array":
            return _check_array(type_name, name, spec, value)
        return _check(type_name, name, spec, value)

    return slow_field


def shared_empty(f: dataclasses.Field) -> np.ndarray | None:
    """The one read-only empty array a field defaults to, if it does (messages/codec.py `field`)."""
    if f.default_factory is dataclasses.MISSING:
        return None
    value = f.default_factory()
    if isinstance(value, np.ndarray) and value.size == 0 and not value.flags.writeable \
            and value is f.default_factory():
        return value
    return None


def _default_of(f: dataclasses.Field) -> Callable[[], Any] | None:
    """A maker of the field's default value (a fresh one per message for factories), None if required."""
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory
    if f.default is not dataclasses.MISSING:
        value = f.default
        return lambda: value
    return None


def fast_test(spec: Field, v: str, ns: dict, i: int, typed: bool = True) -> str:
    """A Python expression, true when value `v` is valid for `spec` and kept as it is. typed=False:
    `v` is known to be of the field's type (the fixed layout's struct gave it); "" if nothing is left."""
    kind = spec.kind
    tests = []
    if kind in ("int", "float"):
        if typed:
            tests.append(f"type({v}) is {kind}")
        if kind == "float" and spec.finite:
            tests.append(f"{v} - {v} == 0.0")  # false for NaN and +-inf
        if spec.minimum is not None:
            ns[f"lo{i}"] = spec.minimum
            tests.append(f"{v} >= lo{i}")
        if spec.maximum is not None:
            ns[f"hi{i}"] = spec.maximum
            tests.append(f"{v} <= hi{i}")
    elif kind in ("str", "bool"):
        tests.append(f"type({v}) is {kind}")
    else:  # maps and string lists: the checker copes (Health and Event only)
        tests.append("False")
    return " and ".join(tests)


def compile_init(cls) -> tuple[Callable[..., None], str]:
    """(__init__, source) for the message dataclass `cls`: the dataclass signature, with the
    fields given to the instance in one step rather than one frozen-safe assignment each."""
    if hasattr(cls, "__post_init__"):
        raise TypeError(f"{cls.__name__}: message types have no __post_init__ (checks live in the field specs)")
    ns: dict[str, Any] = {"FACTORY": ABSENT, "setattr_": object.__setattr__}
    params, body, values = ["self"], [], []
    for i, f in enumerate(dataclasses.fields(cls)):
        shared = shared_empty(f)
        if shared is not None:  # read-only and the same every time: a plain default, no call
            ns[f"default{i}"] = shared
            params.append(f"{f.name}=default{i}")
        elif f.default_factory is not dataclasses.MISSING:
            ns[f"factory{i}"] = f.default_factory
            params.append(f"{f.name}=FACTORY")
            body.append(f"    if {f.name} is FACTORY:\n        {f.name} = factory{i}()")
        elif f.default is not dataclasses.MISSING:
            ns[f"default{i}"] = f.default
            params.append(f"{f.name}=default{i}")
        else:
            params.append(f.name)
        values.append(f"{f.name!r}: {f.name}")
    source = (f"def __init__({', '.join(params)}):\n" + "".join(line + "\n" for line in body)
              + "    setattr_(self, '__dict__', {" + ", ".join(values) + "})\n")
    exec(compile(source, f"<antnav __init__ of {cls.TYPE}>", "exec"), ns)  # noqa: S102 - source built above
    init = ns["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    return init, source


def compile_wire_functions(cls) -> tuple[Callable[[Any], dict], Callable[[Any], Any], str]:
    """(to_wire, from_wire, source) for the message dataclass `cls`."""
    fields = dataclasses.fields(cls)
    ns: dict[str, Any] = {"MessageError": MessageError, "ABSENT": ABSENT, "cls": cls, "new": object.__new__,
                          "TYPE": cls.TYPE, "VERSION": cls.VERSION, "header_error": header_error,
                          "setattr_": object.__setattr__, "array_wire": array_wire,
                          "array_from_wire": array_from_wire, "dict_": dict, "list_": list}
    enc = [f"'_type': {cls.TYPE!r}", f"'_v': {cls.VERSION!r}"]
    dec = [
        "def from_wire(wire):",
        "    if type(wire) is not dict and not isinstance(wire, dict):",
        "        raise MessageError('not_a_map', f'expected a map, got {type(wire).__name__}')",
        "    get = wire.get",
        "    if get('_type') != TYPE or get('_v') != VERSION:",
        "        header_error(cls, wire)",
    ]
    values = []
    for i, f in enumerate(fields):
        spec: Field = f.metadata["spec"]
        v, key = f"v{i}", repr(f.name)
        ns[f"slow{i}"] = _slow_field(cls.TYPE, f.name, spec, _default_of(f))
        dec.append(f"    {v} = get({key}, ABSENT)")
        if spec.kind == "array":
            dtype = _dtype(spec.dtype)
            ns[f"dt{i}"] = dtype
            check_finite = spec.finite and dtype.kind == "f"
            enc.append(f"{key}: array_wire(d[{key}], dt{i}, {spec.dtype!r})")
            dec.append(f"    a = array_from_wire({v}, {spec.dtype!r}, dt{i}, {spec.ndim!r}, {spec.inner!r}, "
                       f"{check_finite!r})")
            dec.append(f"    {v} = a if a is not None else slow{i}({v})")
        else:
            wrap = {"map": "dict_", "str_list": "list_"}.get(spec.kind)
            enc.append(f"{key}: {wrap}(d[{key}])" if wrap else f"{key}: d[{key}]")
            dec.append(f"    if not ({fast_test(spec, v, ns, i)}):")
            dec.append(f"        {v} = slow{i}({v})")
        values.append(f"{key}: {v}")
    dec.append("    msg = new(cls)")
    dec.append("    setattr_(msg, '__dict__', {" + ", ".join(values) + "})")
    dec.append("    return msg")
    source = "def to_wire(self):\n    d = self.__dict__\n    return {" + ", ".join(enc) + "}\n\n" + "\n".join(dec) + "\n"
    exec(compile(source, f"<antnav wire functions of {cls.TYPE}>", "exec"), ns)  # noqa: S102 - source built above
    return ns["to_wire"], ns["from_wire"], source
