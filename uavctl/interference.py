"""Scheduled interference: what jamming, spoofing and faults do to the sensor samples.

A scenario lists events; each has a `kind`, a `target` sensor, a window [start_s, start_s + duration_s)
and kind-specific fields. An event acts on the samples *taken* inside its window (the sample tick
decides), so a window ends cleanly at the first sample after it. Events compose: noise factors
multiply, offsets (bias, spoof, outliers) add, delays add; `stuck` repeats the last value produced
before it and `dropout` (or `rtk_fix_loss` with `mode: none`) loses the sample (None, never a
made-up value), whatever else is active.

Targets: accel, gyro (the two halves of the IMU), imu (both), mag, baro, rtk, ultrasonic. Kinds that
act on the message stream (dropout, delay) take a stream (imu, mag, baro, rtk, ultrasonic); kinds
with a value in sensor units (bias, outliers, spoof) take a single sensor (accel, gyro, mag, baro,
rtk, ultrasonic), since accel and gyro have different units. Units of the values: accel m/s², gyro
rad/s, mag the model's field unit (gauss in models/scene.xml), baro m (of height), rtk m (world
frame), ultrasonic m; rates are those per second. A vector sensor (accel, gyro, mag, rtk) takes either
one number (the same on every axis) or three; baro and ultrasonic take one number.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field, PlainValidator, model_validator

from uavctl.config import Strict
from uavctl.noise import Uniforms
from uavctl.rng import stream as rng_stream

StreamTarget = Literal["imu", "mag", "baro", "rtk", "ultrasonic"]
ValueTarget = Literal["accel", "gyro", "mag", "baro", "rtk", "ultrasonic"]
AnyTarget = Literal["accel", "gyro", "imu", "mag", "baro", "rtk", "ultrasonic"]

STREAM_OF = {
    "accel": "imu",
    "gyro": "imu",
    "imu": "imu",
    "mag": "mag",
    "baro": "baro",
    "rtk": "rtk",
    "ultrasonic": "ultrasonic",
}
# Which entries of the stream's value list a target covers (the IMU stream is accel xyz, gyro xyz).
AXES = {
    "accel": (0, 1, 2),
    "gyro": (3, 4, 5),
    "imu": (0, 1, 2, 3, 4, 5),
    "mag": (0, 1, 2),
    "baro": (0,),
    "rtk": (0, 1, 2),
    "ultrasonic": (0,),
}
STREAM_WIDTH = {"imu": 6, "mag": 3, "baro": 1, "rtk": 3, "ultrasonic": 1}


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _value(v: Any) -> float | tuple[float, float, float]:
    """A number, or three numbers (a YAML list); anything else is an error saying what is allowed."""
    if _is_number(v):
        return float(v)
    if isinstance(v, list | tuple) and len(v) == 3 and all(_is_number(x) for x in v):
        return (float(v[0]), float(v[1]), float(v[2]))
    raise ValueError(f"expected a finite number or a list of 3 finite numbers, got {v!r}")


Value = Annotated[float | tuple[float, float, float], PlainValidator(_value)]


class _Event(Strict):
    """Common fields: kind, target, start_s (s, >= 0) and duration_s (s, > 0, at most an hour)."""

    kind: str
    target: str
    start_s: Annotated[float, Field(ge=0.0)]
    duration_s: Annotated[float, Field(gt=0.0, le=3600.0)]

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s


class _ValueEvent(_Event):
    """An event with values in sensor units (`value_fields`): three values only on a vector sensor."""

    value_fields: ClassVar[tuple[str, ...]] = ()

    @model_validator(mode="after")
    def _vector_fits_target(self) -> _ValueEvent:
        if len(AXES[self.target]) == 1:
            for name in self.value_fields:
                if isinstance(getattr(self, name), tuple):
                    raise ValueError(
                        f"{name}: target {self.target} takes one number, got 3 (3 values are for accel, gyro, mag, rtk)"
                    )
        return self


class Dropout(_Event):
    """No samples from the target stream inside the window."""

    kind: Literal["dropout"]
    target: StreamTarget


class Noise(_Event):
    """The sensor's random error (white noise; the GNSS error on rtk) times `factor` (>= 0, <= 1e4)."""

    kind: Literal["noise"]
    target: AnyTarget
    factor: Annotated[float, Field(ge=0.0, le=1e4)]


class Bias(_ValueEvent):
    """An offset `step` (sensor units) plus `ramp` (sensor units per second since start_s)."""

    value_fields: ClassVar[tuple[str, ...]] = ("step", "ramp")
    kind: Literal["bias"]
    target: ValueTarget
    step: Value = 0.0
    ramp: Value = 0.0


class Stuck(_Event):
    """The target repeats the last value it produced before the window (samples keep their times)."""

    kind: Literal["stuck"]
    target: AnyTarget


class Outliers(_Event):
    """Each axis of each sample is, with `probability` ([0, 1]), off by ±`size` (sensor units, > 0)."""

    kind: Literal["outliers"]
    target: ValueTarget
    probability: Annotated[float, Field(ge=0.0, le=1.0)]
    size: Annotated[float, Field(gt=0.0)]


class Spoof(_ValueEvent):
    """The reading walks away from the truth at `rate` (sensor units per second; on rtk m/s, world)."""

    value_fields: ClassVar[tuple[str, ...]] = ("rate",)
    kind: Literal["spoof"]
    target: ValueTarget
    rate: Value


class RtkFixLoss(_Event):
    """RTK loses its fix: `mode` gnss falls back to m-level GNSS (correlated error); none gives nothing."""

    kind: Literal["rtk_fix_loss"]
    target: Literal["rtk"] = "rtk"
    mode: Literal["gnss", "none"] = "gnss"


class Delay(_Event):
    """Samples taken in the window arrive `extra_s` later (s, > 0, <= 10; whole physics ticks)."""

    kind: Literal["delay"]
    target: StreamTarget
    extra_s: Annotated[float, Field(gt=0.0, le=10.0)]


InterferenceEvent = Annotated[
    Dropout | Noise | Bias | Stuck | Outliers | Spoof | RtkFixLoss | Delay,
    Field(discriminator="kind"),
]


def event_stream_name(ev: _Event, occurrence: int) -> str:
    """The random-stream name of an event: from its content, so adding an event never renames another."""
    return f"interference.{ev.kind}.{ev.target}.{ev.start_s!r}.{ev.duration_s!r}.{occurrence}"


def first_tick(t_s: float, physics_hz: int) -> int:
    """The first physics tick at or after time t_s (tolerant of float round-off)."""
    return math.ceil(t_s * physics_hz - 1e-6)


def whole_ticks(value_s: float, physics_hz: int, field: str) -> int:
    """`value_s` in physics ticks; a ValueError naming `field` unless it is a whole number of ticks."""
    ticks = value_s * physics_hz
    n = round(ticks)
    if abs(ticks - n) > 1e-6:
        raise ValueError(
            f"{field}: {value_s} s is not a whole number of physics ticks at {physics_hz} Hz "
            f"(allowed: multiples of {1.0 / physics_hz:g} s)"
        )
    return n


def _expand(value: float | tuple[float, float, float], axes: Sequence[int]) -> list[float]:
    if isinstance(value, tuple):
        return list(value)
    return [value] * len(axes)


@dataclass(slots=True)
class Effects:
    """What the active events do to one sample (per entry of the stream's value list)."""

    dropped: bool
    extra_ticks: int
    scale: list[float]  # factor on the random error
    offset: list[float]  # added to the true value, sensor units
    stuck: list[bool]  # repeat the last value produced
    fix: str | None  # rtk only: None (no fix-loss event), "gnss" or "none"


class _Active:
    """One event compiled for the sample path: its window in ticks and its values per axis."""

    __slots__ = ("axes", "end_k", "event", "extra_ticks", "ramp", "rate", "start_k", "step", "uniforms")

    def __init__(self, ev: _Event, rng: np.random.Generator, physics_hz: int, field: str) -> None:
        self.event = ev
        self.axes = AXES[ev.target]
        self.start_k = first_tick(ev.start_s, physics_hz)
        self.end_k = first_tick(ev.end_s, physics_hz)
        self.extra_ticks = whole_ticks(ev.extra_s, physics_hz, f"{field}.extra_s") if isinstance(ev, Delay) else 0
        self.step = _expand(ev.step, self.axes) if isinstance(ev, Bias) else None
        self.ramp = _expand(ev.ramp, self.axes) if isinstance(ev, Bias) else None
        self.rate = _expand(ev.rate, self.axes) if isinstance(ev, Spoof) else None
        # outliers: per sample, one uniform per axis for "hit" and one for the sign
        self.uniforms = Uniforms(rng, 2 * len(self.axes)) if isinstance(ev, Outliers) else None

    def add_offset(self, offset: list[float], t_s: float) -> None:
        """Add this event's offset at sample time t_s (bias, spoof, outliers) to `offset`."""
        ev = self.event
        if isinstance(ev, Bias):
            dt = t_s - ev.start_s
            for j, i in enumerate(self.axes):
                offset[i] += self.step[j] + self.ramp[j] * dt
        elif isinstance(ev, Spoof):
            dt = t_s - ev.start_s
            for j, i in enumerate(self.axes):
                offset[i] += self.rate[j] * dt
        elif isinstance(ev, Outliers):
            u = self.uniforms.next()
            n = len(self.axes)
            for j, i in enumerate(self.axes):
                if u[j] < ev.probability:
                    offset[i] += ev.size if u[n + j] < 0.5 else -ev.size


@dataclass(frozen=True, slots=True)
class _Segment:
    """Ticks [start_k, end_k) with one set of active events: the parts of their effect that do not vary.

    `offsets` are the active events with an offset (bias, spoof, outliers), in scenario order, so
    that offsets add in the same order as the events are listed.
    """

    start_k: int
    end_k: int
    dropped: bool
    extra_ticks: int
    scale: list[float]
    stuck: list[bool]
    fix: str | None
    offsets: tuple[_Active, ...]


def _segment(active: Sequence[_Active], width: int, start_k: int, end_k: int) -> _Segment:
    """The constant effect of the events `active` on [start_k, end_k): noise factors multiply in order."""
    scale, stuck = [1.0] * width, [False] * width
    dropped, extra, fix = False, 0, None
    for a in active:
        ev = a.event
        if isinstance(ev, Dropout):
            dropped = True
        elif isinstance(ev, Delay):
            extra += a.extra_ticks
        elif isinstance(ev, Noise):
            for i in a.axes:
                scale[i] *= ev.factor
        elif isinstance(ev, Stuck):
            for i in a.axes:
                stuck[i] = True
        elif isinstance(ev, RtkFixLoss):
            # "none" wins over "gnss" when two fix-loss events overlap
            fix = "none" if ev.mode == "none" or fix == "none" else "gnss"
    offsets = tuple(a for a in active if isinstance(a.event, Bias | Spoof | Outliers))
    # A lost fix loses the sample whatever else is active (a stuck rtk must not re-send its held value)
    return _Segment(start_k, end_k, dropped or fix == "none", extra, scale, stuck, fix, offsets)


class StreamInterference:
    """The events acting on one sensor stream (imu, mag, baro, rtk, ultrasonic), evaluated per sample.

    `covers(k)` is a cheap test; `effects(k, t_s)` is only needed when it is true. The window is cut
    into segments at every event start and end; each segment's constant effect is computed once.
    """

    def __init__(
        self,
        stream: str,
        events: Sequence[tuple[_Event, np.random.Generator, str]],
        physics_hz: int,
    ) -> None:
        self.width = STREAM_WIDTH[stream]
        self._events = [_Active(ev, rng, physics_hz, field) for ev, rng, field in events]
        self._lo = min((a.start_k for a in self._events), default=0)
        self._hi = max((a.end_k for a in self._events), default=0)
        cuts = sorted({a.start_k for a in self._events} | {a.end_k for a in self._events})
        self._segments = [
            _segment([a for a in self._events if a.start_k <= lo < a.end_k], self.width, lo, hi)
            for lo, hi in itertools.pairwise(cuts)
        ]
        self._starts = [seg.start_k for seg in self._segments]
        self._seg = self._segments[0] if self._segments else None

    @property
    def delay_ticks(self) -> list[int]:
        """The extra latencies (ticks) of this stream's delay events."""
        return [a.extra_ticks for a in self._events if a.extra_ticks]

    @property
    def window_ticks(self) -> tuple[int, int]:
        """[lo, hi): the ticks some event window covers (covers(k) is lo <= k < hi; (0, 0) if none)."""
        return self._lo, self._hi

    def covers(self, k: int) -> bool:
        """Whether any event window contains tick k."""
        return self._lo <= k < self._hi

    def effects(self, k: int, t_s: float) -> Effects:
        """The combined effect of the events active at sample tick k (sample time t_s), lo <= k < hi.

        The lists in the result may be shared with other samples: they are read, never changed.
        """
        seg = self._seg
        if not seg.start_k <= k < seg.end_k:
            seg = self._seg = self._segments[bisect.bisect_right(self._starts, k) - 1]
        offset = [0.0] * self.width
        for a in seg.offsets:
            a.add_offset(offset, t_s)
        return Effects(seg.dropped, seg.extra_ticks, seg.scale, offset, seg.stuck, seg.fix)


def split_by_stream(events: Sequence[_Event], seed: int, physics_hz: int) -> dict[str, StreamInterference]:
    """Compile the scenario's events into one StreamInterference per sensor stream.

    Each event gets its own generator, named from its content (`event_stream_name`).
    """
    seen: dict[str, int] = {}
    per_stream: dict[str, list[tuple[_Event, np.random.Generator, str]]] = {s: [] for s in STREAM_WIDTH}
    for i, ev in enumerate(events):
        base = event_stream_name(ev, 0)
        occurrence = seen.get(base, 0)
        seen[base] = occurrence + 1
        rng = rng_stream(seed, event_stream_name(ev, occurrence))
        per_stream[STREAM_OF[ev.target]].append((ev, rng, f"interference[{i}]"))
    return {s: StreamInterference(s, evs, physics_hz) for s, evs in per_stream.items()}


def windows(events: Sequence[_Event]) -> list[tuple[str, str, float, float]]:
    """(kind, target, start_s, end_s) of each event, for the flight log."""
    return [(ev.kind, ev.target, ev.start_s, ev.end_s) for ev in events]
