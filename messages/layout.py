"""The fixed layout: one canonical msgpack form per message type, written and read with `struct`.

A msgpack map can be written many ways: in any key order, each int in the narrowest width that
holds it. `encode()` always writes a message the same one way (below), so every message of a
type has the same bytes around its values. Any msgpack reader reads it as the ordinary map of
the contract. antnav's decoder recognises it and reads the values with a few `struct` calls,
without building the map: after an idle gap (a 200 Hz stream leaves the CPU idle between
messages) the msgpack library's code is cold, and the map, its nested array maps and their
per-field lookups are most of what a hop costs (docs/conventions.md, "The fixed layout").

The layout of a type, in msgpack terms:

1. a map16 header (`0xde`, the entry count);
2. `_type` and `_v`, as msgpack writes them;
3. every int, float and bool field in declaration order: its key, then an int as int64
   (`0xd3` + 8 bytes), a float as float64 (`0xcb` + 8 bytes), a bool as `0xc2`/`0xc3`;
4. every str and array field in declaration order: its key, then a str as str32 (`0xdb`,
   length, UTF-8), an array as its map `{dtype, shape, data}` with the shape's sizes as int64
   and the data as bin32 (`0xc6`, length, the raw little-endian bytes).

So a payload is a few *segments* of fixed size, each followed by the bytes of one str or array
field: the first runs from the map header to the first such field's bytes, each next one is
the head of the next field. A segment is read by one `struct` call, after one masked compare has
checked all its constant bytes (header, keys, type bytes) at once. The values then pass the same
inline tests as the generated `from_wire` (messages/fastcodec.py).

Whatever is not exactly this layout (another writer's key order or int widths, an old
recording, a truncated or altered payload) or holds a value the checks refuse goes the general
way: the msgpack map, then `from_wire`, which names the fault. So the layout changes what is
fast, never what is accepted. Types with map or string-list fields (`Event`, `Health`) have no
layout.
"""
from __future__ import annotations

import dataclasses
import struct
from typing import Any, Callable

import msgpack
import numpy as np

from .codec import MAX_PAYLOAD_BYTES, MessageError, _dtype, _empty
from .fastcodec import fast_test, shared_empty

SCALAR_KINDS = ("int", "float", "bool")
VARIABLE_KINDS = ("str", "array")


class NotLayout(Exception):
    """Raised inside a generated reader when a payload is not the fixed layout (caught there)."""


class Segment:
    """A run of constant bytes and fixed-size value slots (struct codes `q`, `d`, `B`, `I`)."""

    def __init__(self):
        self.items: list[bytes | str] = []
        self.pack_values: list[str] = []  # for each slot, the expression encode() packs
        self.read_names: list[str] = []  # for each slot, the name the reader unpacks it to

    def const(self, data: bytes) -> None:
        if self.items and isinstance(self.items[-1], bytes):
            self.items[-1] += data
        else:
            self.items.append(data)

    def slot(self, code: str, pack_value: str, read_name: str) -> None:
        self.items.append(code)
        self.pack_values.append(pack_value)
        self.read_names.append(read_name)

    def finish(self, name: str, ns: dict) -> None:
        """Build the structs and the check, and put them in the generated code's namespace:
        P<name> packs (constants passed as `s` items), R<name> reads (constants as pad bytes),
        N<name> is the size, and M<name> / K<name> the mask and the constant bytes under it, as
        little-endian ints, so one `&` and one `!=` check them all."""
        self.name = name
        codes = [f"{len(i)}s" if isinstance(i, bytes) else i for i in self.items]
        pads = [f"{len(i)}x" if isinstance(i, bytes) else i for i in self.items]
        mask = skeleton = b""
        for item in self.items:
            width = len(item) if isinstance(item, bytes) else struct.calcsize(">" + item)
            mask += (b"\xff" if isinstance(item, bytes) else b"\x00") * width
            skeleton += item if isinstance(item, bytes) else bytes(width)
        ns[f"P{name}"] = self.pack_struct = struct.Struct(">" + "".join(codes))
        ns[f"R{name}"] = struct.Struct(">" + "".join(pads))
        ns[f"N{name}"] = len(mask)
        ns[f"M{name}"] = int.from_bytes(mask, "little")
        ns[f"K{name}"] = int.from_bytes(skeleton, "little")
        self.consts = []
        for k, item in enumerate(i for i in self.items if isinstance(i, bytes)):
            ns[f"C{name}_{k}"] = item
            self.consts.append(f"C{name}_{k}")

    def pack_call(self) -> str:
        consts, values = iter(self.consts), iter(self.pack_values)
        args = [next(consts) if isinstance(i, bytes) else next(values) for i in self.items]
        return f"P{self.name}.pack({', '.join(args)})"

    def pack_bytes(self, slot_values: list) -> bytes:
        values = iter(slot_values)
        return self.pack_struct.pack(*[i if isinstance(i, bytes) else next(values) for i in self.items])

    def read_lines(self) -> list[str]:
        n = self.name
        lines = [f"if from_bytes(p[o:o + N{n}], 'little') & M{n} != K{n}:", "    raise NotLayout"]
        if self.read_names:
            targets = ", ".join(self.read_names) + ("," if len(self.read_names) == 1 else "")
            lines.append(f"{targets} = R{n}.unpack_from(p, o)")
        lines.append(f"o += N{n}")
        return lines


def _key(name: str) -> bytes:
    return msgpack.packb(name, use_bin_type=True)


def has_layout(cls) -> bool:
    return all(f.metadata["spec"].kind in SCALAR_KINDS + VARIABLE_KINDS for f in dataclasses.fields(cls))


def compile_layout(cls, general_encode: Callable[[Any], bytes], general_decode: Callable[[bytes], Any]
                   ) -> tuple[Callable, Callable, Callable, str]:
    """(encode, decode, read, source) of `cls`'s fixed layout.

    encode(msg): the layout, or `general_encode(msg)` when a value does not fit it.
    decode(payload, max_bytes): the message; the layout read at once, anything else handed to
    `general_decode(payload)`. read(payload): the message of a payload in exactly this layout with
    valid values, else None (the same reading, for tests and tools)."""
    fields = dataclasses.fields(cls)
    ns: dict[str, Any] = {"cls": cls, "new": object.__new__, "setattr_": object.__setattr__,
                          "from_bytes": int.from_bytes, "join": b"".join, "general_encode": general_encode,
                          "general_decode": general_decode, "NotLayout": NotLayout, "MessageError": MessageError,
                          "MAX": MAX_PAYLOAD_BYTES, "ndarray": np.ndarray, "asarray": np.asarray,
                          "frombuffer": np.frombuffer, "isfinite": np.isfinite, "empty_": _empty}
    enc_pre: list[str] = []  # statements before the check and the join
    enc_guard: list[str] = []  # true when every value fits the layout as it is
    enc_parts: list[str] = []  # the pieces joined
    body: list[str] = ["o = 0"]  # the reading, shared by decode and read
    valid: list[str] = []  # the inline tests of the scalar values
    values: dict[str, str] = {}  # field name -> expression of its decoded value

    seg = Segment()
    seg.const(b"\xde" + struct.pack(">H", 2 + len(fields)))
    seg.const(_key("_type") + _key(cls.TYPE) + _key("_v") + msgpack.packb(cls.VERSION))
    for i, f in enumerate(fields):
        spec = f.metadata["spec"]
        if spec.kind not in SCALAR_KINDS:
            continue
        enc_pre.append(f"v{i} = d[{f.name!r}]")
        if spec.kind == "bool":
            seg.const(_key(f.name))
            seg.slot("B", f"(0xc3 if v{i} else 0xc2)", f"v{i}")
            enc_guard.append(f"type(v{i}) is bool")
            valid.append(f"(v{i} == 0xc3 or v{i} == 0xc2)")
            values[f.name] = f"v{i} == 0xc3"
            continue
        seg.const(_key(f.name) + (b"\xd3" if spec.kind == "int" else b"\xcb"))
        seg.slot("q" if spec.kind == "int" else "d", f"v{i}", f"v{i}")
        enc_guard.append(f"type(v{i}) is int" if spec.kind == "int" else f"(type(v{i}) is float or type(v{i}) is int)")
        test = fast_test(spec, f"v{i}", ns, i, typed=False)
        if test:
            valid.append(test)
        values[f.name] = f"v{i}"

    def close(name: str) -> None:
        seg.finish(name, ns)
        enc_parts.append(seg.pack_call())
        body.extend(seg.read_lines())

    for i, f in enumerate(fields):
        spec = f.metadata["spec"]
        if spec.kind not in VARIABLE_KINDS:
            continue
        seg.const(_key(f.name))
        values[f.name] = f"v{i}"
        if spec.kind == "str":
            enc_pre.append(f"b{i} = d[{f.name!r}].encode()")
            enc_guard.append(f"type(d[{f.name!r}]) is str")
            seg.const(b"\xdb")
            seg.slot("I", f"len(b{i})", f"n{i}")
            close(f"S{i}")
            enc_parts.append(f"b{i}")
            body += [f"e = o + n{i}", f"v{i} = p[o:e].decode()", "o = e"]
        else:
            dtype, ndim = _dtype(spec.dtype), spec.ndim
            ns[f"dt{i}"] = dtype
            dims = [f"s{i}_{k}" for k in range(ndim)]
            enc_pre += [f"a{i} = d[{f.name!r}]",
                        f"if type(a{i}) is not ndarray or a{i}.dtype is not dt{i}:",
                        f"    a{i} = asarray(a{i}, dt{i})"]
            enc_guard.append(f"a{i}.ndim == {ndim}")
            seg.const(b"\x83" + _key("dtype") + _key(spec.dtype) + _key("shape") + bytes([0x90 | ndim]))
            for k, dim in enumerate(dims):
                seg.const(b"\xd3")
                seg.slot("q", f"a{i}.shape[{k}]", dim)
            seg.const(_key("data") + b"\xc6")
            seg.slot("I", f"a{i}.nbytes", f"nb{i}")
            empty = shared_empty(f)
            own_segment = bool(body[1:])  # not the first segment (which starts at the map header)
            close(f"A{i}")
            if empty is not None:
                ns[f"E{i}"] = empty
            if empty is not None and own_segment:  # the shared empty default: the same bytes each time
                ns[f"EB{i}"] = seg.pack_bytes(list(empty.shape) + [0])
                enc_parts[-1] = f"EB{i} if a{i} is E{i} else {enc_parts[-1]} + a{i}.tobytes()"
            else:
                enc_parts.append(f"a{i}.tobytes()")
            size_bad = [f"{d} < 0" for d in dims] + ([f"{dims[-1]} != {spec.inner}"] if spec.inner is not None else [])
            size_bad.append(f"{' * '.join(dims)} * {dtype.itemsize} != nb{i}")
            # over the data's own bytes object, not a view into the payload: its start is aligned for
            # the dtype. A view at an odd offset would be an unaligned array, slower in numpy and a
            # separate compilation in every numba function it reaches.
            build = (f"frombuffer(p[o:o + nb{i}], dt{i}, {' * '.join(dims)})"
                     + (f".reshape({', '.join(dims)})" if ndim > 1 else ""))
            body += [f"if {' or '.join(size_bad)}:", "    raise NotLayout"]
            if empty is not None:  # a default-shaped empty: the field's own shared default
                is_default = " and ".join(f"{d} == {n}" for d, n in zip(dims, empty.shape))
                body.append(f"v{i} = E{i} if nb{i} == 0 and {is_default} else {build}")
            else:
                body.append(f"v{i} = empty_(dt{i}, [{', '.join(dims)}]) if nb{i} == 0 else {build}")
            if spec.finite and dtype.kind == "f":
                body += [f"if not isfinite(v{i}).all():", "    raise NotLayout"]
            body.append(f"o += nb{i}")
        seg = Segment()
    if seg.items:  # no str or array field: the first segment is the whole payload
        close("H")
    body += ["if o != len(p):", "    raise NotLayout"]
    if valid:
        body += [f"if not ({' and '.join(valid)}):", "    raise NotLayout"]
    body += ["msg = new(cls)",
             "setattr_(msg, '__dict__', {" + ", ".join(f"{f.name!r}: {values[f.name]}" for f in fields) + "})"]

    def indent(lines: list[str], by: int) -> list[str]:
        return [" " * by + line for line in lines]

    enc = (["def encode(self):", "    d = self.__dict__", "    try:"] + indent(enc_pre, 8)
           + [f"        if not ({' and '.join(enc_guard)}):", "            return general_encode(self)",
              f"        return join(({', '.join(enc_parts)},))",
              "    except Exception:  # a value the layout cannot hold: the general form",
              "        return general_encode(self)"])
    dec = (["def decode(payload, max_bytes=MAX):",
            "    p = payload if type(payload) is bytes else bytes(payload)",
            "    if len(p) > max_bytes:",
            "        raise MessageError('too_large', f'{len(p)} bytes > limit {max_bytes}')",
            "    try:"] + indent(body, 8)
           + ["        return msg",
              "    except Exception:  # not the layout (NotLayout, struct.error, bad UTF-8): the general path",
              "        pass",
              "    return general_decode(p)"])
    read = (["def read(p):", "    try:"] + indent(body, 8)
            + ["        return msg", "    except Exception:", "        return None"])
    source = "\n".join(enc + [""] + dec + [""] + read) + "\n"
    exec(compile(source, f"<antnav fixed layout of {cls.TYPE}>", "exec"), ns)  # noqa: S102 - source built above
    return ns["encode"], ns["decode"], ns["read"], source
