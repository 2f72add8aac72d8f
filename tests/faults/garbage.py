"""Garbage for a topic: payloads that must never be taken for a message of the topic's type.

Random bytes, truncated and byte-flipped payloads of every type, payloads of the other types
(type confusion: a WheelCmd on `event`), maps with wrong fields, the shape and length bombs of
test_decoder_fuzz, NaN and out-of-range values. Each candidate is kept only if the topic's own
decoder refuses it (a flipped byte can leave a valid message of another value, and a valid Goal
from a stranger is a command, not garbage: access control is the answer to that, not the decoder).
Deterministic for a seed.
"""
from __future__ import annotations

import functools

import numpy as np

from antnav.messages import MessageError
from antnav.examples import example_messages
from antnav.services.runtime.mcapfile import expected_type

from .test_decoder_fuzz import inputs

# every data topic of the simulated stack
TOPICS = ("scan", "odom", "wheel_ticks", "grid", "map", "goal", "subgoal", "path", "cmd_vel", "event",
          "sim/scan", "sim/wheel_ticks", "sim/wheel_cmd", "sim/state")
MAX_BYTES = 16 * 1024  # bigger payloads are the decoder's size limit, tested in test_decoder_fuzz


def refused(topic: str, payload: bytes) -> bool:
    cls = expected_type(f"antnav/r/{topic}")
    try:
        cls.decode(payload)
    except MessageError:
        return True
    except Exception:  # a decoder that lets something else through refuses it too (the shell counts it)
        return True
    return False


@functools.lru_cache(maxsize=4)
def _candidates(seed: int) -> tuple[bytes, ...]:
    """Every type's fuzz inputs (bombs and mutations) and every type's valid payload, small ones."""
    out = []
    for k, msg in enumerate(example_messages()):
        out += [p for _family, p in inputs(type(msg), 300, seed=seed * 100 + k) if len(p) <= MAX_BYTES]
        out.append(msg.encode())
    return tuple(out)


def garbage_for(topic: str, count: int, seed: int = 0) -> list[bytes]:
    """`count` payloads (drawn with repetition from the distinct ones) that the topic's decoder refuses."""
    rng = np.random.default_rng(seed)
    pool = [p for p in _candidates(seed % 4) if refused(topic, p)]
    if count <= len(pool):
        return [pool[int(i)] for i in rng.permutation(len(pool))[:count]]
    return [pool[int(i)] for i in rng.integers(0, len(pool), count)]
