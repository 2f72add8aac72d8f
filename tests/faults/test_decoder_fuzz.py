"""Every decoder, fuzzed: at least 10,000 inputs per message type (and as many through decode_any),
including the length and shape bombs of tests/faults' issue. The only exception a decoder may raise
is MessageError (with one of its kinds); a payload that decodes must give a message of its type.

The inputs are generated from a seed, so a failure is reproducible: the report
names the type, the family of the input and the exception, with an example.
"""
from __future__ import annotations

import math
import random

import msgpack
import pytest

from antnav.messages import ALL_TYPES, MAX_PAYLOAD_BYTES, MessageError, decode_any
from antnav.examples import example_messages

PER_TYPE = 10_200  # inputs per type (the floor is 10,000)
EXAMPLES = {type(m): m for m in example_messages()}


def _wire(msg) -> dict:
    return msgpack.unpackb(msg.encode())


def _array_fields(wire: dict) -> list[str]:
    return [k for k, v in wire.items() if isinstance(v, dict) and set(v) == {"dtype", "shape", "data"}]


def _bombs(wire: dict) -> list[tuple[str, bytes]]:
    """Length and shape bombs: headers that promise more than any payload can hold, shapes whose
    product is empty but whose dimensions are absurd, or whose product overflows."""
    out = []
    pack = msgpack.packb
    for field in _array_fields(wire):
        arr = wire[field]
        ndim = len(arr["shape"])
        shapes = [[0] + [2 ** 63] * (ndim - 1), [2 ** 63] + [0] * (ndim - 1), [2 ** 64 - 1] * ndim,
                  [2 ** 62] * ndim, [2 ** 31] * ndim, [-1] * ndim, [0] * ndim + [1], [True] * ndim,
                  [1.5] * ndim, [2 ** 32] * ndim, [0, 2 ** 63, 2 ** 63][:max(ndim, 1)]]
        if ndim == 2:
            shapes += [[0, 2 ** 63], [2 ** 63, 0], [3, 2 ** 62], [2 ** 40, 2 ** 40]]
        for shape in shapes:
            bad = dict(wire, **{field: dict(arr, shape=shape, data=b"")})
            out.append((f"shape bomb {field}={shape}", pack(bad)))
            bad = dict(wire, **{field: dict(arr, shape=shape)})
            out.append((f"shape bomb with data {field}={shape}", pack(bad)))
        for data in (b"\x00", b"\x00" * 3, "text", 12, None, [1, 2]):
            out.append((f"array data {field}={data!r}", pack(dict(wire, **{field: dict(arr, data=data)}))))
        for dtype in ("<f8", ">f4", "|O", "<U4", "V8", "", 3, None):
            out.append((f"array dtype {field}={dtype!r}", pack(dict(wire, **{field: dict(arr, dtype=dtype)}))))
        out.append((f"array as list {field}", pack(dict(wire, **{field: [1.0, 2.0]}))))
        out.append((f"array extra key {field}", pack(dict(wire, **{field: dict(arr, extra=1)}))))
    valid = pack(wire)
    # msgpack container and string headers that claim 4 G items or bytes, followed by little
    for head in (b"\xdd\xff\xff\xff\xff", b"\xdf\xff\xff\xff\xff", b"\xdb\xff\xff\xff\xff",
                 b"\xc6\xff\xff\xff\xff", b"\xdc\xff\xff", b"\xde\xff\xff", b"\xc9\xff\xff\xff\xff\x01"):
        out.append((f"length bomb {head[:1].hex()}", head + b"\x00" * 16))
        out.append((f"length bomb after the map {head[:1].hex()}", valid + head))
        out.append((f"length bomb as a field {head[:1].hex()}", valid[:-1] + head))
    key = msgpack.packb("stamp")
    out.append(("length bomb inside the map", b"\x82" + msgpack.packb("_type") + msgpack.packb(wire["_type"])
                + key + b"\xdd\xff\xff\xff\xff"))
    out.append(("nesting bomb", b"\x91" * 100_000 + b"\x00"))
    out.append(("nesting bomb in a field", pack(dict(wire, stamp=None))[:-1] + b"\x91" * 50_000 + b"\x00"))
    out.append(("map nesting bomb", b"\x81\xa1a" * 30_000 + b"\x00"))
    out.append(("too large", b"\x00" * (MAX_PAYLOAD_BYTES + 1)))
    out.append(("too large valid prefix", valid + b"\x00" * (MAX_PAYLOAD_BYTES + 1 - len(valid))))
    out.append(("huge int", pack(dict(wire, stamp=2 ** 64 - 1))))
    out.append(("negative huge int", pack(dict(wire, stamp=-(2 ** 63)))))
    for field, value in wire.items():
        if isinstance(value, float):
            for x in (math.nan, math.inf, -math.inf, 1e308, -0.0, 5e-324):
                out.append((f"float {field}={x}", pack(dict(wire, **{field: x}))))
        if isinstance(value, int) and not isinstance(value, bool):
            for x in (2 ** 63, -(2 ** 63), 2 ** 64 - 1, -1, True):
                out.append((f"int {field}={x}", pack(dict(wire, **{field: x}))))
        if isinstance(value, str):
            for x in ("\x00" * 8, "é" * 1000, "x" * 200_000):
                out.append((f"str {field}", pack(dict(wire, **{field: x}))))
        if isinstance(value, dict) and field not in _array_fields(wire):
            for x in ({"a": {"b": 1}}, {"a": [1]}, {1: 2}, {"a": b"\x00"}, {"k" * 10: 1.0} | {str(i): i for i in range(5000)}):
                try:
                    out.append((f"map {field}", pack(dict(wire, **{field: x}), strict_types=False)))
                except Exception:
                    pass
    return out


def _random_object(rng: random.Random, depth: int = 0):
    k = rng.randrange(10 if depth < 3 else 7)
    if k == 0:
        return rng.randrange(-2 ** 63, 2 ** 63)
    if k == 1:
        return rng.choice([rng.gauss(0.0, 1e6), math.nan, math.inf, -math.inf, 0.0])
    if k == 2:
        return rng.randbytes(rng.randrange(40))
    if k == 3:
        return "".join(chr(rng.randrange(32, 0x2FF)) for _ in range(rng.randrange(12)))
    if k == 4:
        return rng.random() < 0.5
    if k == 5:
        return None
    if k == 6:
        return rng.randrange(2 ** 31) * rng.choice([1, -1, 2 ** 32])
    if k == 7:
        return [_random_object(rng, depth + 1) for _ in range(rng.randrange(4))]
    return {str(_random_object(rng, depth + 1))[:8]: _random_object(rng, depth + 1) for _ in range(rng.randrange(4))}


def inputs(cls, count: int, seed: int):
    """(family, payload) pairs: the bombs, then mutations of a valid payload until `count`."""
    rng = random.Random(seed)
    example = EXAMPLES[cls]
    wire = _wire(example)
    valid = msgpack.packb(wire)
    fast = example.encode()
    cases = _bombs(wire)
    names = list(wire)
    others = [_wire(m) for m in EXAMPLES.values() if type(m) is not cls]
    arrays = _array_fields(wire)
    families = ("random bytes", "flipped bytes", "truncated", "field removed", "field of another kind",
                "field added", "wrong tag", "random map", "other type's fields", "array reshaped",
                "encoded flipped")
    while len(cases) < count:
        family = rng.choice(families)
        if family == "random bytes":
            payload = rng.randbytes(rng.randrange(300))
        elif family in ("flipped bytes", "encoded flipped"):
            buf = bytearray(valid if family == "flipped bytes" else fast)
            for _ in range(rng.randrange(1, 4)):
                buf[rng.randrange(len(buf))] ^= rng.randrange(1, 256)
            payload = bytes(buf)
        elif family == "truncated":
            payload = (valid if rng.random() < 0.5 else fast)[: rng.randrange(len(valid))]
        elif family == "field removed":
            drop = rng.choice(names)
            payload = msgpack.packb({k: v for k, v in wire.items() if k != drop})
        elif family == "field of another kind":
            payload = msgpack.packb(dict(wire, **{rng.choice(names): _random_object(rng)}))
        elif family == "field added":
            payload = msgpack.packb(dict(wire, **{f"x{rng.randrange(99)}": _random_object(rng)}))
        elif family == "wrong tag":
            tag = _random_object(rng) if rng.random() < 0.5 else rng.choice(others)["_type"]
            payload = msgpack.packb(dict(wire, _type=tag, _v=rng.randrange(-2, 4)))
        elif family == "random map":
            payload = msgpack.packb(_random_object(rng))
        elif family == "other type's fields":
            payload = msgpack.packb(dict(rng.choice(others), _type=wire["_type"]))
        else:  # array reshaped: sizes consistent with the data or not
            if not arrays:
                continue
            field = rng.choice(arrays)
            arr = wire[field]
            shape = [rng.randrange(40) for _ in arr["shape"]]
            data = arr["data"][: rng.randrange(len(arr["data"]) + 1)]
            payload = msgpack.packb(dict(wire, **{field: dict(arr, shape=shape, data=data)}))
        cases.append((family, payload))
    return cases


def _run(decode, cls, cases) -> tuple[dict, int]:
    """Decode every case; {(family, exception type): first message} of the failures, and how many decoded."""
    failures: dict[tuple[str, str], str] = {}
    decoded = 0
    for family, payload in cases:
        try:
            msg = decode(payload)
        except MessageError as exc:
            if exc.kind not in MessageError.KINDS:
                failures.setdefault((family, f"MessageError kind {exc.kind!r}"), str(exc)[:200])
            continue
        except BaseException as exc:  # noqa: BLE001 - the property under test: nothing else escapes
            failures.setdefault((family.split("=")[0] if "bomb" not in family else family, type(exc).__name__),
                                str(exc)[:200])
            continue
        if cls is not None and type(msg) is not cls:
            failures.setdefault((family, f"decoded as {type(msg).__name__}"), "")
        decoded += 1
    return failures, decoded


@pytest.mark.parametrize("cls", ALL_TYPES, ids=lambda c: c.TYPE)
def test_every_decoder_raises_only_message_error(cls):
    cases = inputs(cls, PER_TYPE, seed=11 + ALL_TYPES.index(cls))
    assert len(cases) >= 10_000
    failures, decoded = _run(cls.decode, cls, cases)
    report = "\n".join(f"  {cls.TYPE} {fam}: {exc}: {text}" for (fam, exc), text in sorted(failures.items()))
    assert not failures, f"{len(failures)} kind(s) of input escape as other exceptions:\n{report}"
    # the mutations keep some inputs valid: the fuzzer reaches the decoder's accepting paths too
    assert decoded > 0


def test_decode_any_raises_only_message_error():
    cases = []
    for k, cls in enumerate(ALL_TYPES):
        cases += inputs(cls, 900, seed=101 + k)
    assert len(cases) >= 10_000
    failures, decoded = _run(decode_any, None, cases)
    report = "\n".join(f"  {fam}: {exc}: {text}" for (fam, exc), text in sorted(failures.items()))
    assert not failures, f"{len(failures)} kind(s) of input escape as other exceptions:\n{report}"
    assert decoded > 0
