"""antnav's wire codec on msgspec (DESIGN.md, "Messages"; docs/conventions.md, "Message types in code").

Message types are frozen `msgspec.Struct`s under `Message`, their fields declared with `Int`, `Float`, `Str`,
`Bool`, `Table` and `Array` (type, doc and constraints at once): one declaration drives `encode`, `decode`
(whose every refusal is one `MessageError`) and `json_schema` (STYLE.md 5)."""
import functools
import math
import re
import typing
from typing import Annotated, Any, ClassVar

import msgspec
import numpy as np

MAX_PAYLOAD_BYTES = 4 * 1024 * 1024  # the largest payload accepted (a 720-beam scan is ~3 KB, a 201x201 grid ~40 KB)
MAX_DIM = 2**32 - 1  # the longest array axis: what one msgpack bin holds (it bounds empty arrays too)


class MessageError(ValueError):
    """The one error every decoder raises for bad input. `kind` says which check failed."""

    KINDS = ("not_msgpack", "truncated", "not_a_map", "wrong_type", "unknown_version", "missing_field",
             "wrong_field_type", "not_finite", "array_mismatch", "too_large", "out_of_range")

    def __init__(self, kind: str, detail: str):
        assert kind in self.KINDS, kind
        super().__init__(f"{kind}: {detail}")
        self.kind, self.detail = kind, detail


class _Float:
    # Not msgspec's `ge`, which calls NaN out of range where the contract says not_finite.
    def __init__(self, minimum: float | None):
        self.minimum = minimum

    def check(self, where, value):
        if not math.isfinite(value):
            raise MessageError("not_finite", f"{where}: {value} is not finite")
        if self.minimum is not None and value < self.minimum:
            raise MessageError("out_of_range", f"{where}: {value} < {self.minimum}")
        return value


class _Table:
    def check(self, where, value):
        for key, item in value.items():  # msgspec has checked the keys (str) and items (scalars)
            if isinstance(item, float) and not math.isfinite(item):
                raise MessageError("not_finite", f"{where}[{key!r}]: {item} is not finite")
        return value


# Read-only empty arrays by (dtype, *shape): optional array fields' defaults, also what decodes for their shape.
_EMPTY: dict[tuple, np.ndarray] = {}
_DTYPE_TEXT: dict[np.dtype, str] = {}  # the declared dtypes' strings (numpy builds `dtype.str` anew per call)
_ARRAY_KEYS = {"dtype", "shape", "data"}


class _Array:
    def __init__(self, dtype: str, ndim: int, inner: int | None, finite: bool):
        self.text, self.dtype, self.ndim, self.inner = dtype, np.dtype(dtype), ndim, inner
        self.finite = finite and self.dtype.kind == "f"
        self.axes = "(" + ", ".join(["n"] * (ndim - 1) + [str(inner or "n")]) + ")"  # for messages: (n, 2)
        _DTYPE_TEXT[self.dtype] = dtype

    def check(self, where, value):
        # decoded arrays come checked but for finiteness; a constructor's list or other dtype is converted
        arr = value if type(value) is np.ndarray and value.dtype == self.dtype else np.asarray(value, self.dtype)
        if arr.ndim != self.ndim or (self.inner is not None and arr.shape[-1] != self.inner):
            raise MessageError("array_mismatch", f"{where}: shape {arr.shape} is not {self.axes}")
        if self.finite and not np.isfinite(arr).all():
            raise MessageError("not_finite", f"{where}: array holds NaN or inf")
        return arr

    def from_wire(self, wire: Any) -> np.ndarray:
        """The array of a wire value, checked in the contract's order (msgspec adds the path to errors)."""
        if (type(wire) is not dict or wire.keys() != _ARRAY_KEYS or wire["dtype"] != self.text
                or type(wire["data"]) is not bytes):
            raise MessageError("wrong_field_type", f"expected a map {{dtype: {self.text!r}, shape, data: bytes}}")
        shape, data = wire["shape"], wire["data"]  # sizes bounded before numpy sees them, bools refused
        if type(shape) is not list or len(shape) != self.ndim or not all(
                type(s) is int and 0 <= s <= MAX_DIM for s in shape) or self.inner not in (None, shape[-1]):
            raise MessageError("array_mismatch", f"shape {shape!r} is not {self.axes}, sizes up to {MAX_DIM}")
        if math.prod(shape) * self.dtype.itemsize != len(data):
            raise MessageError("array_mismatch", f"{len(data)} bytes for shape {shape} of {self.text}")
        # over the bin's own bytes (msgspec copies it), not the payload: aligned as numpy and numba expect; read-only
        arr = np.frombuffer(data, self.dtype).reshape(shape) if self.ndim > 1 else np.frombuffer(data, self.dtype)
        return _EMPTY.get((self.dtype, *shape), arr) if not data else arr

    def schema(self) -> dict:
        size = {"type": "integer", "minimum": 0, "maximum": MAX_DIM}
        shape = {"type": "array", "items": size, "minItems": self.ndim, "maxItems": self.ndim}
        if self.inner is not None:
            shape["prefixItems"] = [size] * (self.ndim - 1) + [{"const": self.inner}]
        data = {"type": "string", "contentEncoding": "binary", "description": "raw little-endian bytes, C order"}
        return {"type": "object", "properties": {"dtype": {"const": self.text}, "shape": shape, "data": data},
                "required": ["dtype", "shape", "data"]}


class _ArrayType(type):
    """The metaclass of an array field's type: one class per field, holding its `spec`, with every ndarray an
    instance. So msgspec hands the wire value to the decoder's hook with it, and accepts the ndarray back."""

    def __instancecheck__(cls, obj) -> bool:
        return isinstance(obj, np.ndarray)


def Int(doc: str, ge: int | None = None) -> Any:
    """An int field; msgspec checks its type (a bool is none) and bound while decoding."""
    return Annotated[int, msgspec.Meta(ge=ge, description=doc)]


def Float(doc: str, ge: float | None = None) -> Any:
    """A float field (an int on the wire becomes a float); finite, and at least `ge` if given."""
    bound = None if ge is None else {"minimum": ge}
    return Annotated[float, msgspec.Meta(description=doc, extra_json_schema=bound), _Float(ge)]


def Str(doc: str) -> Any:
    return Annotated[str, msgspec.Meta(description=doc)]


def Bool(doc: str) -> Any:
    return Annotated[bool, msgspec.Meta(description=doc)]


def Table(doc: str) -> Any:
    """A map of str to scalars (int, float, str, bool or nil), its floats finite."""
    return Annotated[dict[str, int | float | str | bool | None], msgspec.Meta(description=doc), _Table()]


def Array(dtype: str, ndim: int, doc: str, inner: int | None = None, finite: bool = True) -> Any:
    """A numpy array field of `dtype` (a little-endian dtype string) with `ndim` axes, the last of size
    `inner` if given; `finite=False` admits NaN and inf (a scan's invalid readings and no-returns)."""
    kind = _ArrayType(f"Array[{dtype}, {ndim}]", (), {"spec": _Array(dtype, ndim, inner, finite)})
    return Annotated[kind, msgspec.Meta(description=doc + ("" if finite else " (may hold NaN/inf)")), kind.spec]


def empty(dtype: str, *shape: int) -> Any:
    """The default of an optional array field: one read-only empty array, shared by every message."""
    arr = _EMPTY.setdefault((np.dtype(dtype), *shape), np.frombuffer(b"", dtype).reshape(shape))
    return msgspec.field(default_factory=lambda: arr)  # a factory: msgspec's schema cannot show an array


def _enc_hook(value: Any) -> Any:
    if isinstance(value, np.ndarray):  # tobytes() writes C order, whatever the strides
        dtype = _DTYPE_TEXT.get(value.dtype) or value.dtype.str
        return {"dtype": dtype, "shape": list(value.shape), "data": value.tobytes()}
    if isinstance(value, np.generic):  # e.g. a np.float32 given for a float field
        return value.item()
    raise NotImplementedError(f"{type(value).__name__} cannot travel in a message")


_ENCODER = msgspec.msgpack.Encoder(enc_hook=_enc_hook)


class Message(msgspec.Struct, frozen=True, kw_only=True, tag_field="_type", tag=True):
    """Base of every message type: its tag `TYPE` is the class name (renaming changes the wire), `TOPIC` its topic."""

    TYPE: ClassVar[str]
    TOPIC: ClassVar[str]
    VERSION: ClassVar[int] = 1
    # (name, "Type.name", check) per field whose annotation holds a `_Float`, `_Table` or `_Array`, in declaration
    # order: the checks msgspec cannot make. `check(where, value)` returns the value to keep or raises MessageError.
    _CHECKS: ClassVar[tuple] = ()
    # A type's next version sets VERSION and redeclares this field with that default.
    version: int = msgspec.field(default=1, name="_v")

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls.TYPE = cls.__name__  # what tag=True writes (the struct config is not set up yet here)
        hints = typing.get_type_hints(cls, include_extras=True)
        cls._CHECKS = tuple((name, f"{cls.TYPE}.{name}", meta.check) for name, hint in hints.items()
                            for meta in getattr(hint, "__metadata__", ()) if isinstance(meta, (_Float, _Table, _Array)))

    def __post_init__(self):
        # also after decoding: msgspec wraps a MessageError in its ValidationError, `_error` unwraps it
        for name, where, check in self._CHECKS:
            value = getattr(self, name)
            checked = check(where, value)
            if checked is not value:
                msgspec.structs.force_setattr(self, name, checked)

    def encode(self) -> bytes:
        return _ENCODER.encode(self)

    @classmethod
    def decode(cls, payload: bytes | bytearray | memoryview, max_bytes: int = MAX_PAYLOAD_BYTES):
        """The message of a payload, every field checked; MessageError if anything is wrong."""
        payload, tag, version = _header(payload, max_bytes)
        if tag != cls.TYPE or type(version) is not int or version != cls.VERSION:
            kind = "wrong_type" if tag != cls.TYPE else "unknown_version"
            raise _refused(payload, MessageError(kind, f"{tag!r} v{version!r}, not {cls.TYPE!r} v{cls.VERSION}"))
        try:
            return cls._decoder().decode(payload)
        except _SYNTAX as exc:
            raise _refused(payload, _error(exc, cls.TYPE)) from None

    @classmethod
    @functools.cache
    def _decoder(cls) -> msgspec.msgpack.Decoder:
        return msgspec.msgpack.Decoder(cls, dec_hook=lambda kind, value: kind.spec.from_wire(value))

    @classmethod
    def json_schema(cls) -> dict:
        """The type's JSON Schema (MCAP's channel schema): msgspec's, with the header as constants."""
        schema = msgspec.json.schema(cls, schema_hook=lambda kind: kind.spec.schema())
        out = schema["$defs"][schema["$ref"].rsplit("/", 1)[-1]]
        out["properties"].update(_type={"const": cls.TYPE}, _v={"const": cls.VERSION})
        return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": f"antnav.{cls.TYPE}",
                "description": (cls.__doc__ or "").strip(), "type": "object", "properties": out["properties"],
                "required": out["required"] + ["_v"], "x-antnav-version": cls.VERSION,
                "x-encoding": "msgpack; arrays are maps of dtype, shape and little-endian raw bytes"}


class _Header(msgspec.Struct):
    """A payload's tag and version, Any-typed: its decode walks the payload and refuses only bad syntax."""

    tag: Any = msgspec.field(default=None, name="_type")
    version: Any = msgspec.field(default=None, name="_v")


_HEADER = msgspec.msgpack.Decoder(_Header)
# What bad msgpack raises: DecodeError (ValidationError too) and RecursionError (deep nesting); msgspec 0.19
# also raises UnicodeDecodeError (bad UTF-8) and TypeError (an unhashable map key).
_SYNTAX = (msgspec.DecodeError, RecursionError, UnicodeDecodeError, TypeError)
_BOUND = re.compile(r"Expected `[^`]*` [<>]")  # msgspec's text for a Meta bound: "Expected `int` >= 0"


def _error(exc: Exception, type_name: str | None = None) -> MessageError:
    """The MessageError of what msgspec raised: bad msgpack, or with `type_name`, a ValidationError on its fields."""
    text = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)  # msgspec recurses per level
    if type_name is None or not isinstance(exc, msgspec.ValidationError):  # bad msgpack (or a bad timestamp)
        # "truncated" also where a header promises more items or bytes than follow
        return MessageError("truncated" if "truncated" in text else "not_msgpack", text)
    kind, _, detail = text.partition(": ")
    if kind in MessageError.KINDS:  # a MessageError of __post_init__ or `_Array.from_wire`
        return MessageError(kind, f"{type_name}: {detail}")
    if text.startswith("Object missing required field"):
        return MessageError("missing_field", f"{type_name}: {text}")
    return MessageError("out_of_range" if _BOUND.match(text) else "wrong_field_type", f"{type_name}: {text}")


def unpack(payload: bytes) -> Any:
    """msgpack bytes -> Python object, with the failures mapped to MessageError."""
    try:
        return msgspec.msgpack.decode(payload)
    except _SYNTAX as exc:
        raise _error(exc) from None


def _refused(payload: bytes, error: MessageError) -> MessageError:
    """`error`, unless the payload is bad msgpack somewhere a check skipped (e.g. an unknown key): syntax first."""
    unpack(payload)
    return error


def _header(payload: Any, max_bytes: int) -> tuple[bytes, Any, Any]:
    """(payload as bytes, its `_type`, its `_v`), None where absent; the size is checked first."""
    payload = payload if type(payload) is bytes else bytes(payload)
    if len(payload) > max_bytes:
        raise MessageError("too_large", f"{len(payload)} bytes > limit {max_bytes}")
    try:
        head = _HEADER.decode(payload)
    except msgspec.ValidationError as exc:
        if str(exc).startswith("Expected `object`"):
            raise _refused(payload, MessageError("not_a_map", str(exc))) from None
        # a key that is no str, or a bad timestamp: msgspec read every byte up to it, so no fault comes earlier
        raise MessageError("not_msgpack", str(exc)) from None
    except _SYNTAX as exc:
        raise _error(exc) from None
    return payload, head.tag, head.version


def peek_type(payload: bytes, max_bytes: int = MAX_PAYLOAD_BYTES) -> str:
    """The `_type` tag of a payload (for tools that see messages of any type)."""
    payload, tag, _ = _header(payload, max_bytes)
    if type(tag) is not str:
        raise _refused(payload, MessageError("not_a_map", "no _type tag"))
    return tag
