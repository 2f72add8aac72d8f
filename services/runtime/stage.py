"""A stage's data flow, declared once, and the two ways it runs: as a service, and in process.

A stage is a plain object whose handlers take one input message and the current time and
return the messages it produces (each published on its type's topic). Its `StageSpec` says, as
data, what it reads (topic, type, handler, delivery), what it writes, and how it is built from
its parameter block. From that one declaration:

- `StageService` is the service process (subscribe every input, publish every output);
- `Pipeline` wires stages in one process by their topics, with no transport: the in-process
  lockstep stack and `antnav replay --run` use it;
- `antnav replay --stage` rebuilds the stage from the recorded parameters and compares what it
  recomputes (the spec's `replay`) with what was recorded;
- the simulated stack's profile takes each service's default host from it.

Pure: no transport import (the service shell does the I/O).
"""
from __future__ import annotations

import collections
from dataclasses import dataclass
from typing import Any, Callable, ClassVar, Iterable, Iterator

from .service import Service


@dataclass(frozen=True)
class Input:
    """One input of a stage: messages of `type` on `topic` go to the stage's method `handler`.

    latest_only: when arrivals queue up, only the newest is handled (a backlog of scans must
    collapse, not be worked off); a predicate of the built stage where a parameter decides.
    check_age: refuse inputs older than the service's --max-age (off for goals, which stay in
    force however old they are).
    """

    topic: str
    type: type
    handler: str
    latest_only: bool | Callable[[Any], bool] = False
    check_age: bool = True

    def latest_for(self, stage) -> bool:
        return self.latest_only(stage) if callable(self.latest_only) else bool(self.latest_only)


def by_stamp(items: list) -> dict[int, Any]:
    """Recorded (log time, message) pairs of one topic, by message stamp (for a spec's replay)."""
    return {msg.stamp: msg for _t, msg in items}


# (stage, recording by topic) -> (recorded output, recomputed output or None, why it is missing)
Replay = Callable[[Any, dict], Iterator[tuple[Any, Any, str | None]]]


@dataclass(frozen=True)
class StageSpec:
    """What a stage reads and writes, how it is built, where it runs by default."""

    name: str
    description: str
    inputs: tuple[Input, ...]
    outputs: tuple[type, ...]  # message types; each is published on its TOPIC
    build: Callable[[dict, int], Any]  # (parameter block, seed) -> stage; ConfigError if invalid
    host: str = "laptop"  # robot or laptop: where a two-host profile puts it unless told otherwise
    replay: Replay | None = None  # recompute recorded outputs from the inputs they name
    prepare: Callable[[], None] | None = None  # load the stage's kernels before any stage is built

    @property
    def input_topics(self) -> tuple[str, ...]:
        return tuple(i.topic for i in self.inputs)

    @property
    def output_topics(self) -> tuple[str, ...]:
        return tuple(t.TOPIC for t in self.outputs)


class StageService(Service):
    """The service of a declared stage. A subclass only names its spec: `spec = PERCEPTION`.

    The stage may offer `warmup()` (compile kernels before the first input; run by the shell beside
    the service's start, Service.warmup), `health()` (its
    counters for the Health report), and `snapshot()` / `restore(state)`: then its state is
    checkpointed after every input that produced an output, and a restart of the service in the
    same launcher run goes on from it (Service.checkpoint).
    """

    spec: ClassVar[StageSpec]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls.name, cls.description, cls.host = cls.spec.name, cls.spec.description, cls.spec.host

    def setup(self) -> None:
        self.stage = self.spec.build(self.config.params, self.config.seed)
        self._keeps_state = callable(getattr(self.stage, "snapshot", None))
        if self._keeps_state:
            state = self.load_checkpoint()
            if state is not None:
                self.stage.restore(state)
        for inp in self.spec.inputs:
            self.subscribe(inp.topic, inp.type, self._handler(getattr(self.stage, inp.handler)),
                           check_age=inp.check_age, latest_only=inp.latest_for(self.stage))

    @classmethod
    def prepare(cls) -> None:
        if cls.spec.prepare is not None:
            cls.spec.prepare()

    def warmup(self) -> None:
        warmup = getattr(self.stage, "warmup", None)
        if callable(warmup):
            warmup()

    def _handler(self, method: Callable) -> Callable[[Any], None]:
        def handle(msg) -> None:
            outputs = method(msg, self.now_ns())
            for out in outputs:
                self.publish(out.TOPIC, out)
            if outputs and self._keeps_state:
                self.checkpoint(self.stage.snapshot())

        return handle

    def teardown(self) -> None:
        if self._keeps_state:
            self.drop_checkpoint()  # a clean stop ends the run; only a crash leaves one to resume from

    def health_extra(self) -> dict:
        health = getattr(self.stage, "health", None)
        return health() if callable(health) else {}


class Pipeline:
    """Stages wired in one process by their declared topics: every output is delivered, in order,
    to every stage that reads its topic, until nothing more comes out. No transport, no threads:
    deterministic for the same inputs."""

    def __init__(self, stages: Iterable[tuple[StageSpec, Any]]):
        self.stages = list(stages)
        self.routes: dict[str, list[Callable]] = collections.defaultdict(list)
        for spec, stage in self.stages:
            for inp in spec.inputs:
                self.routes[inp.topic].append(getattr(stage, inp.handler))

    @classmethod
    def build(cls, specs: Iterable[StageSpec], params: dict[str, dict], seed: int = 0) -> "Pipeline":
        """Each stage built from its parameter block (`params[spec.name]`, empty if absent)."""
        return cls((spec, spec.build(dict(params.get(spec.name) or {}), seed)) for spec in specs)

    def stage(self, name: str):
        return next(stage for spec, stage in self.stages if spec.name == name)

    def feed(self, msg, now: int, topic: str | None = None) -> list:
        """Deliver `msg` (on `topic`, by default its type's) and everything it causes; returns every
        message the stages produced, in the order they came out."""
        produced = []
        pending = collections.deque([(topic or msg.TOPIC, msg)])
        while pending:
            topic, msg = pending.popleft()
            for handler in self.routes.get(topic, ()):
                for out in handler(msg, now):
                    produced.append(out)
                    pending.append((out.TOPIC, out))
        return produced
