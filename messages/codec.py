"""The wire codec behind every antnav message: declared fields, msgpack maps, raw arrays.

A message type is a frozen dataclass whose fields each carry a `Field` spec in their
metadata. The same spec drives `encode`, `decode` (with validation) and the JSON Schema,
so the three cannot drift apart (STYLE.md 5).

Wire form: a msgpack map ``{"_type": "Scan", "_v": 1, <field>: <value>, ...}``. Arrays
travel as ``{"dtype": "<f4", "shape": [n], "data": <bytes>}``, little-endian, C order.
"""
from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass
from typing import Any, ClassVar

import msgpack
import numpy as np

# Largest payload any decoder accepts. A 720-beam scan is ~6 KB; a 201x201 grid ~40 KB.
MAX_PAYLOAD_BYTES = 4 * 1024 * 1024


class MessageError(ValueError):
    """The one error every decoder raises for bad input. `kind` says which check failed."""

    KINDS = (
        "not_msgpack",
        "truncated",
        "not_a_map",
        "wrong_type",
        "unknown_version",
        "missing_field",
        "wrong_field_type",
        "not_finite",
        "array_mismatch",
        "too_large",
        "out_of_range",
    )

    def __init__(self, kind: str, detail: str):
        assert kind in self.KINDS, kind
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail


@dataclass(frozen=True)
class Field:
    """How one dataclass field travels and is checked.

    kind: "int", "float", "str", "bool", "array", "map" (str -> scalar), "str_list".
    finite: for floats, NaN and +-inf are refused. For float arrays, `finite=False`
    admits them (a scan's no-return is inf, an invalid reading NaN).
    """

    kind: str
    doc: str
    finite: bool = True
    dtype: str | None = None  # arrays: numpy dtype string, little-endian, e.g. "<f4"
    ndim: int | None = None  # arrays: number of dimensions
    inner: int | None = None  # arrays: required size of the last axis (e.g. 2 for points)
    minimum: float | None = None
    maximum: float | None = None


def field(kind: str, doc: str, default: Any = dataclasses.MISSING, **spec) -> Any:
    meta = {"spec": Field(kind=kind, doc=doc, **spec)}
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    if isinstance(default, np.ndarray) and default.size == 0:
        # an empty array holds nothing to change: one read-only instance serves every message
        empty = default.copy()
        empty.flags.writeable = False
        return dataclasses.field(default_factory=lambda: empty, metadata=meta)
    if isinstance(default, (dict, list, np.ndarray)):
        return dataclasses.field(default_factory=lambda d=default: _copy(d), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _copy(value):
    if isinstance(value, np.ndarray):
        return value.copy()
    return type(value)(value)


def array(dtype: str, ndim: int, doc: str, inner: int | None = None, finite: bool = True, **kw) -> Any:
    return field("array", doc, dtype=dtype, ndim=ndim, inner=inner, finite=finite, **kw)


def message(cls):
    """Class decorator of every message type: a frozen dataclass, with its `__init__`, `to_wire`
    and `from_wire` generated from its field specs (messages/fastcodec.py), and where the type
    has a fixed layout (messages/layout.py), the `encode` and `decode` of that layout."""
    from .fastcodec import compile_init, compile_wire_functions
    from .layout import compile_layout, has_layout

    cls = dataclass(frozen=True)(cls)
    cls.__init__, cls._INIT_SOURCE = compile_init(cls)
    to_wire, from_wire, cls._WIRE_SOURCE = compile_wire_functions(cls)
    cls.to_wire = to_wire
    cls.from_wire = staticmethod(from_wire)
    if has_layout(cls):
        encode, decode, read, cls._LAYOUT_SOURCE = compile_layout(cls, Message.encode_map, cls.decode_map)
        cls.encode = encode
        cls.decode = staticmethod(decode)
        cls._read_layout = staticmethod(read)
    return cls


class Message:
    """Mixin of the message dataclasses: `TYPE`, `VERSION`, and the codec. Declare each type with
    `@message`, which generates its `to_wire` and `from_wire`."""

    TYPE: ClassVar[str]
    VERSION: ClassVar[int] = 1
    TOPIC: ClassVar[str]  # default topic under antnav/<robot>/
    # the reader of the type's fixed layout (messages/layout.py): payload -> message, or None
    _read_layout: ClassVar[Any] = None
    _LAYOUT_SOURCE: ClassVar[str] = ""

    # -- encode -------------------------------------------------------------
    def to_wire(self) -> dict:
        """The msgpack-ready map of this message."""
        raise TypeError(f"{type(self).__name__} is not declared with @message")

    def encode(self) -> bytes:
        """The payload: the type's fixed layout where it has one, else the map as msgpack writes it."""
        return self.encode_map()

    def encode_map(self) -> bytes:
        """The map of `to_wire()` as msgpack writes it (the general form; any reader reads both)."""
        return _packer().pack(self.to_wire())

    # -- decode -------------------------------------------------------------
    @classmethod
    def decode(cls, payload: bytes | bytearray | memoryview, max_bytes: int = MAX_PAYLOAD_BYTES):
        """The message of a payload, every field checked; MessageError if anything is wrong. (A type
        with a fixed layout has a generated decode that reads that layout at once, and hands any
        other payload to `decode_map`.)"""
        if type(payload) is not bytes:
            payload = bytes(payload)
        if len(payload) > max_bytes:
            raise MessageError("too_large", f"{len(payload)} bytes > limit {max_bytes}")
        return cls.decode_map(payload)

    @classmethod
    def decode_map(cls, payload: bytes):
        """The general path of `decode` (size already checked): the msgpack map, then `from_wire`."""
        try:
            wire = _unpackb(payload)
        except Exception as exc:
            raise _unpack_error(exc) from None
        return cls.from_wire(wire)

    @classmethod
    def from_wire(cls, wire: Any):
        """The message of a decoded wire map, every field checked; MessageError if any is bad."""
        raise TypeError(f"{cls.__name__} is not declared with @message")

    # -- schema -------------------------------------------------------------
    @classmethod
    def json_schema(cls) -> dict:
        props: dict[str, Any] = {
            "_type": {"const": cls.TYPE},
            "_v": {"const": cls.VERSION},
        }
        required = ["_type", "_v"]
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            spec: Field = f.metadata["spec"]
            props[f.name] = _schema_of(spec)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                required.append(f.name)
        return {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": f"antnav.{cls.TYPE}",
            "description": (cls.__doc__ or "").strip(),
            "type": "object",
            "properties": props,
            "required": required,
            "x-antnav-version": cls.VERSION,
            "x-encoding": "msgpack; arrays are maps of dtype, shape and little-endian raw bytes",
        }


# ------------------------------------------------------------------------------ encode and decode helpers
_PACKERS = threading.local()


def _packer() -> msgpack.Packer:
    """One reusable packer per thread (msgpack.packb builds and frees a new one per call)."""
    packer = getattr(_PACKERS, "packer", None)
    if packer is None:
        packer = _PACKERS.packer = msgpack.Packer(use_bin_type=True)
    return packer


_EMPTY: dict[tuple, np.ndarray] = {}


def _empty(dtype: np.dtype, shape: list) -> np.ndarray:
    """A read-only empty array of this dtype and shape, shared (it has no element to change)."""
    key = (dtype.str, *shape)
    arr = _EMPTY.get(key)
    if arr is None:
        arr = np.zeros(shape, dtype)
        arr.flags.writeable = False
        if len(_EMPTY) < 64:  # bounded: a peer sending ever new empty shapes must not grow it
            _EMPTY[key] = arr
    return arr


# msgpack >= 1.0 defaults, relied on: raw=False (strings come back as str) and strict_map_key=True
# (map keys only str or bytes). Called without keywords, which msgpack would parse on every call.
_unpackb = msgpack.unpackb


def unpack(payload: bytes) -> Any:
    """msgpack bytes -> Python object, with the failures mapped to MessageError."""
    try:
        return _unpackb(payload)
    except Exception as exc:
        raise _unpack_error(exc) from None


def _unpack_error(exc: Exception) -> MessageError:
    """The MessageError for what msgpack raised."""
    if isinstance(exc, msgpack.exceptions.ExtraData):
        return MessageError("not_msgpack", f"trailing bytes after the message: {exc}")
    if isinstance(exc, (ValueError, msgpack.exceptions.UnpackException)):
        # OutOfData is a ValueError subclass in msgpack >= 1.0
        # msgpack sizes its length limits from the buffer, so a header that promises more items
        # than the bytes can hold ("exceeds max_..._len") is a truncated payload too.
        text = str(exc).lower()
        if isinstance(exc, msgpack.exceptions.OutOfData) or "incomplete" in text or "exceeds max" in text:
            return MessageError("truncated", "payload ends inside a msgpack object")
        return MessageError("not_msgpack", str(exc) or type(exc).__name__)
    # msgpack raises TypeError etc. for odd extension types
    return MessageError("not_msgpack", f"{type(exc).__name__}: {exc}")


def peek_type(payload: bytes) -> str:
    """The `_type` tag of a payload (for tools that see messages of any type)."""
    wire = unpack(payload)
    if not isinstance(wire, dict) or not isinstance(wire.get("_type"), str):
        raise MessageError("not_a_map", "no _type tag")
    return wire["_type"]


def _fail(kind: str, type_name: str, name: str, detail: str):
    raise MessageError(kind, f"{type_name}.{name}: {detail}")


def _check(type_name: str, name: str, spec: Field, value: Any):
    kind = spec.kind
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            _fail("wrong_field_type", type_name, name, f"expected int, got {type(value).__name__}")
    elif kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail("wrong_field_type", type_name, name, f"expected float, got {type(value).__name__}")
        value = float(value)
        if spec.finite and not math.isfinite(value):
            _fail("not_finite", type_name, name, f"{value} is not finite")
    elif kind == "str":
        if not isinstance(value, str):
            _fail("wrong_field_type", type_name, name, f"expected str, got {type(value).__name__}")
    elif kind == "bool":
        if not isinstance(value, bool):
            _fail("wrong_field_type", type_name, name, f"expected bool, got {type(value).__name__}")
    elif kind == "map":
        if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
            _fail("wrong_field_type", type_name, name, "expected a map with string keys")
        for k, v in value.items():
            if isinstance(v, float) and not math.isfinite(v):
                _fail("not_finite", type_name, f"{name}[{k!r}]", f"{v} is not finite")
            if not isinstance(v, (int, float, str, bool)) and v is not None:
                _fail("wrong_field_type", type_name, f"{name}[{k!r}]", "values must be scalars")
    elif kind == "str_list":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            _fail("wrong_field_type", type_name, name, "expected a list of strings")
    elif kind == "array":
        value = _check_array(type_name, name, spec, value)
    if spec.minimum is not None and kind in ("int", "float") and value < spec.minimum:
        _fail("out_of_range", type_name, name, f"{value} < {spec.minimum}")
    if spec.maximum is not None and kind in ("int", "float") and value > spec.maximum:
        _fail("out_of_range", type_name, name, f"{value} > {spec.maximum}")
    return value


_DTYPES: dict[str, np.dtype] = {}


def _dtype(text: str) -> np.dtype:
    dt = _DTYPES.get(text)
    if dt is None:
        dt = _DTYPES[text] = np.dtype(text)
    return dt


def _check_array(type_name: str, name: str, spec: Field, value: Any) -> np.ndarray:
    if not isinstance(value, dict) or set(value) != {"dtype", "shape", "data"}:
        _fail("wrong_field_type", type_name, name, "expected an array map {dtype, shape, data}")
    if value["dtype"] != spec.dtype:
        _fail("wrong_field_type", type_name, name, f"dtype {value['dtype']!r}, expected {spec.dtype!r}")
    shape = value["shape"]
    if (
        not isinstance(shape, list)
        or len(shape) != spec.ndim
        or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in shape)
    ):
        _fail("array_mismatch", type_name, name, f"shape {shape!r} is not {spec.ndim} non-negative ints")
    if spec.inner is not None and shape[-1] != spec.inner:
        _fail("array_mismatch", type_name, name, f"last axis {shape[-1]}, expected {spec.inner}")
    data = value["data"]
    if not isinstance(data, (bytes, bytearray)):
        _fail("wrong_field_type", type_name, name, "array data must be bytes")
    dtype = _dtype(spec.dtype)
    count = math.prod(shape)
    if count * dtype.itemsize != len(data):
        _fail("array_mismatch", type_name, name, f"{len(data)} bytes for shape {shape} of {spec.dtype}")
    arr = np.frombuffer(bytes(data), dtype=dtype).reshape(shape)
    if spec.finite and arr.dtype.kind == "f" and not np.isfinite(arr).all():
        _fail("not_finite", type_name, name, "array holds NaN or inf")
    return arr


_JSON_TYPES = {"int": "integer", "float": "number", "str": "string", "bool": "boolean"}


def _schema_of(spec: Field) -> dict:
    if spec.kind in _JSON_TYPES:
        out: dict[str, Any] = {"type": _JSON_TYPES[spec.kind], "description": spec.doc}
        if spec.minimum is not None:
            out["minimum"] = spec.minimum
        if spec.maximum is not None:
            out["maximum"] = spec.maximum
        return out
    if spec.kind == "map":
        return {
            "type": "object",
            "description": spec.doc,
            "additionalProperties": {"type": ["number", "string", "boolean", "null"]},
        }
    if spec.kind == "str_list":
        return {"type": "array", "items": {"type": "string"}, "description": spec.doc}
    shape_items: dict[str, Any] = {"type": "integer", "minimum": 0}
    shape: dict[str, Any] = {"type": "array", "items": shape_items, "minItems": spec.ndim, "maxItems": spec.ndim}
    return {
        "type": "object",
        "description": spec.doc + (" (may hold NaN/inf)" if not spec.finite else ""),
        "properties": {
            "dtype": {"const": spec.dtype},
            "shape": shape,
            "data": {"type": "string", "contentEncoding": "binary", "description": "raw little-endian bytes, C order"},
        },
        "required": ["dtype", "shape", "data"],
    }
