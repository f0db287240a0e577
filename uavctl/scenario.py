"""Scenario files: YAML (safe_load only) -> a frozen, validated `Scenario`.

Unknown keys, wrong types, out-of-range values, rates that do not divide the physics rate, times the loop
counts in ticks that are not whole ticks, and set-ups no flight can have (a start in the ground, a hold as
long as the flight) are errors that name the file, the key path (`interference[2].start_s`), the bad value
and what is allowed.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
import typing
import warnings
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator

from uavctl.config import RatesConfig, Strict
from uavctl.control.gains import (
    AdrcGains,
    HeightGains,
    LinearAdrcGains,
    PidAttitudeGains,
    PositionGains,
    load_tuned_gains,
)
from uavctl.disturbances import DisturbancesConfig
from uavctl.estimation.altitude_ekf import EkfConfig
from uavctl.estimation.attitude import AhrsConfig
from uavctl.estimation.complementary import ComplementaryConfig
from uavctl.estimation.horizontal import HorizontalConfig
from uavctl.gnss.config import JammerConfig, SpooferConfig
from uavctl.interference import Delay, InterferenceEvent, whole_ticks
from uavctl.randomize import RandomizeConfig
from uavctl.registry import ALTITUDE_ESTIMATORS, ATTITUDE_CONTROLLERS, TRUTH
from uavctl.safe_yaml import InputError, read_yaml
from uavctl.sensor_config import SensorsConfig

NonNeg = Annotated[float, Field(ge=0.0)]
# A world coordinate, m: within 100 km of the origin (a float that large still resolves 1e-11 m; far
# beyond it a flight's squared errors overflow to infinity).
Coord = Annotated[float, Field(ge=-1e5, le=1e5)]


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the key path."""


class ScenarioWarning(UserWarning):
    """A scenario that flies but probably not as meant (an event after the end of the flight)."""


def _tuned(key: str):
    return lambda: load_tuned_gains()[key]


class VehicleConfig(Strict):
    """Which airframe, and where it starts.

    model: MJCF scene file, absolute or relative to the package's models/ folder.
    start_pos_m: world position of the body origin at t = 0, m, each in [-1e5, 1e5]; z at least the
      model's rest height on the ground (0.112 m for scene.xml), ignored when start_on_ground.
    start_on_ground: rest on the legs with the motors off (take-off scenarios).
    hold_s: the vehicle is held still at its start pose for this long, s, [0, 60], while the estimators
      align (a real vehicle stands still while its EKF aligns); at least `estimator.ekf.align_s`, and
      shorter than `duration_s` by at least one period of the slowest rate.
    start_yaw_deg: initial heading, deg, [-180, 180].
    crash_tilt_deg: tilt beyond which the flight counts as crashed, deg, (10, 180].
    crash_impact_speed_mps: ground contact faster than this is a crash, m/s, > 0.
    """

    model: str = "scene.xml"
    start_pos_m: tuple[Coord, Coord, Coord] = (0.0, 0.0, 1.0)
    start_on_ground: bool = False
    hold_s: Annotated[float, Field(ge=0.0, le=60.0)] = 1.0
    start_yaw_deg: Annotated[float, Field(ge=-180.0, le=180.0)] = 0.0
    crash_tilt_deg: Annotated[float, Field(gt=10.0, le=180.0)] = 80.0
    crash_impact_speed_mps: Annotated[float, Field(gt=0.0)] = 2.0


class AltitudePoint(Strict):
    """An altitude setpoint from time t_s (s, >= 0): z_m (m, world z of the body origin, [-1e5, 1e5])."""

    t_s: NonNeg
    z_m: Coord


class AttitudeStep(Strict):
    """Attitude setpoints from time t_s (deg); an omitted angle keeps its previous value (0 at start)."""

    t_s: NonNeg
    roll_deg: Annotated[float, Field(ge=-45.0, le=45.0)] | None = None
    pitch_deg: Annotated[float, Field(ge=-45.0, le=45.0)] | None = None
    yaw_deg: Annotated[float, Field(ge=-180.0, le=180.0)] | None = None


class Waypoint(Strict):
    """A cruise waypoint, world frame, m, each in [-1e5, 1e5]."""

    x_m: Coord
    y_m: Coord
    z_m: Coord


class SetpointsConfig(Strict):
    """What the vehicle is asked to do.

    altitude: altitude setpoints in time order; `altitude_interp` "step" holds each value, "linear"
      ramps between points (a reference profile as the paper's Fig. 7).
    attitude: attitude steps (the paper's Fig. 8 pitch step), flown as given: the horizontal position is
      then not held.
    hold_position: with neither waypoints nor attitude steps, the position controller holds the start
      (x, y); false flies level attitude setpoints instead (the vehicle drifts with the wind).
    waypoints: a cruise route; the position controller then sets roll and pitch, and the altitude follows
      the waypoints' z. `acceptance_radius_m` (> 0) says when a waypoint is reached, `hold_s` (s, >= 0)
      how long the vehicle stays within it before going on; `yaw` "hold" keeps the start heading,
      "path" turns toward the next waypoint.
    """

    altitude: list[AltitudePoint] = Field(default_factory=lambda: [AltitudePoint(t_s=0.0, z_m=1.0)])
    altitude_interp: Literal["step", "linear"] = "step"
    attitude: list[AttitudeStep] = Field(default_factory=list)
    waypoints: list[Waypoint] = Field(default_factory=list)
    hold_position: bool = True
    acceptance_radius_m: Annotated[float, Field(gt=0.0)] = 0.5
    hold_s: NonNeg = 0.0
    yaw: Literal["hold", "path"] = "hold"

    @model_validator(mode="after")
    def _ordered(self) -> SetpointsConfig:
        for name in ("altitude", "attitude"):
            times = [p.t_s for p in getattr(self, name)]
            # A repeated time would silently drop the first point (step) or ask for a ramp of zero
            # length (linear): each time once.
            if any(b <= a for a, b in itertools.pairwise(times)):
                raise ValueError(f"{name}: times must be strictly increasing (each t_s once), got {times}")
        if not self.altitude:
            raise ValueError("altitude: needs at least one point")
        if self.waypoints and self.attitude:
            raise ValueError("waypoints and attitude steps exclude each other (the route sets the attitude)")
        return self


class EstimatorConfig(Strict):
    """Which altitude estimator closes the loop (the built-ins run side by side for comparison).

    kind: a registered altitude estimator (ekf | complementary | raw, or an entry point's name),
      `module:Class` (a plug-in, docs/plugins.md), or truth ("truth" hands the controllers the true
      height and attitude: only for isolating a controller, and labelled as such in every output).
    params: a plug-in's settings, handed to its constructor as `params` ({} if none).
    attitude: ahrs | truth (the attitude estimate the controllers see).
    """

    kind: str = "ekf"
    params: dict[str, Any] = Field(default_factory=dict)
    attitude: Literal["ahrs", "truth"] = "ahrs"
    ekf: EkfConfig = Field(default_factory=EkfConfig)
    complementary: ComplementaryConfig = Field(default_factory=ComplementaryConfig)
    ahrs: AhrsConfig = Field(default_factory=AhrsConfig)
    horizontal: HorizontalConfig = Field(default_factory=HorizontalConfig)

    @field_validator("kind")
    @classmethod
    def _known_estimator(cls, kind: str) -> str:
        if kind != TRUTH and not ALTITUDE_ESTIMATORS.known(kind):
            raise ValueError(f"unknown altitude estimator {kind!r}; allowed: {ALTITUDE_ESTIMATORS.allowed((TRUTH,))}")
        return kind


class ControllerConfig(Strict):
    """Which attitude controller flies, and every built-in controller's gains.

    attitude: a registered attitude controller (adrc | ladrc | pid, or an entry point's name) or
      `module:Class` (a plug-in, docs/plugins.md).
    params: a plug-in's settings, handed to its constructor as `params` ({} if none).
    Default gains are those `uavctl tune` found for the same nominal objective
    (uavctl/control/tuned_gains.yaml).
    """

    attitude: str = "adrc"
    params: dict[str, Any] = Field(default_factory=dict)
    adrc: AdrcGains = Field(default_factory=_tuned("adrc"))
    ladrc: LinearAdrcGains = Field(default_factory=_tuned("ladrc"))
    pid: PidAttitudeGains = Field(default_factory=_tuned("pid"))
    height: HeightGains = Field(default_factory=_tuned("height"))
    position: PositionGains = Field(default_factory=_tuned("position"))

    @field_validator("attitude")
    @classmethod
    def _known_controller(cls, name: str) -> str:
        if not ATTITUDE_CONTROLLERS.known(name):
            raise ValueError(f"unknown attitude controller {name!r}; allowed: {ATTITUDE_CONTROLLERS.allowed()}")
        return name


class Scenario(Strict):
    """One flight: vehicle, rates, sensors, interference, disturbances, setpoints, estimator, controller."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: str = ""
    duration_s: Annotated[float, Field(gt=0.0, le=3600.0)]
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0  # stored as int64 in batch summaries
    vehicle: VehicleConfig = Field(default_factory=VehicleConfig)
    rates_hz: RatesConfig = Field(default_factory=RatesConfig)
    sensors: SensorsConfig = Field(default_factory=SensorsConfig)
    interference: list[InterferenceEvent] = Field(default_factory=list)
    jammers: list[JammerConfig] = Field(default_factory=list)  # GNSS jammers in the world (uavctl/gnss)
    spoofers: list[SpooferConfig] = Field(default_factory=list)  # GNSS spoofers in the world
    disturbances: DisturbancesConfig = Field(default_factory=DisturbancesConfig)
    setpoints: SetpointsConfig = Field(default_factory=SetpointsConfig)
    estimator: EstimatorConfig = Field(default_factory=EstimatorConfig)
    controller: ControllerConfig = Field(default_factory=ControllerConfig)
    randomize: RandomizeConfig | None = None  # physical values drawn per flight (uavctl/randomize.py)
    source_hash: str = ""  # sha256 of the file and overrides it was loaded from (set by the loader)

    @field_validator("rates_hz")
    @classmethod
    def _rates_divide(cls, rates: RatesConfig) -> RatesConfig:
        for name in RatesConfig.model_fields:
            if name != "physics":
                rates.period_ticks(name)
        return rates

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        align = max(self.estimator.ekf.align_s, self.estimator.complementary.align_s)
        if align > self.vehicle.hold_s:
            raise ValueError(
                f"vehicle.hold_s: {self.vehicle.hold_s} s is shorter than the estimators' at-rest alignment "
                f"({align} s, estimator.ekf.align_s / estimator.complementary.align_s): allowed >= {align}"
            )
        self._whole_ticks()
        self._physical()
        return self

    def _physical(self) -> None:
        """A flight that can happen: it starts above the ground, flies after its hold, and long enough for
        every loop and sensor to update at least once (a shorter one has all-zero or one-sample metrics)."""
        v = self.vehicle
        if v.hold_s >= self.duration_s:
            raise ValueError(
                f"vehicle.hold_s: {v.hold_s:g} s is not shorter than the flight (duration_s {self.duration_s:g} s): "
                f"the vehicle would never fly; allowed < {self.duration_s:g} s"
            )
        rates = self.rates_hz
        slowest = min((n for n in RatesConfig.model_fields if n != "physics"), key=lambda n: getattr(rates, n))
        period = 1.0 / getattr(rates, slowest)
        if self.duration_s - v.hold_s < period - 1e-9:
            raise ValueError(
                f"duration_s: {self.duration_s:g} s leaves {self.duration_s - v.hold_s:g} s of flight after "
                f"vehicle.hold_s ({v.hold_s:g} s), less than one period of the slowest rate "
                f"(rates_hz.{slowest}: {getattr(rates, slowest)} Hz, {period:g} s), which would never update: "
                f"allowed >= {v.hold_s + period:g} s"
            )
        if not v.start_on_ground:
            self._above_ground()

    def _above_ground(self) -> None:
        """An airborne start with the feet in the ground: MuJoCo's contact throws the vehicle out (a start at
        z = -5 m left at 95.6 m/s). The feet's depth is the model's (`plant.rest_height`)."""
        from uavctl.plant import ModelError, model_rest_height  # here: it compiles the MuJoCo model

        z = self.vehicle.start_pos_m[2]
        try:
            floor = model_rest_height(self.vehicle.model)
        except ModelError:  # a missing or broken model file is reported where it is loaded (check, run)
            return
        if z < floor:
            raise ValueError(
                f"vehicle.start_pos_m: z = {z:g} m puts the vehicle's feet in the ground (they are {floor:g} m "
                f"below the body origin of {self.vehicle.model}): allowed z >= {floor:g} m, or "
                "vehicle.start_on_ground: true"
            )

    def _whole_ticks(self) -> None:
        """The times the loop counts in physics ticks must be whole ticks at this physics rate (checked here, at
        load, so that `check` refuses what building the flight would: sensors.py and interference.py convert
        them with the same `whole_ticks`)."""
        hz = self.rates_hz.physics
        for name in SensorsConfig.model_fields:
            latency = getattr(getattr(self.sensors, name), "latency_s", None)
            if latency is not None:
                whole_ticks(latency, hz, f"sensors.{name}.latency_s")
        for i, ev in enumerate(self.interference):
            if isinstance(ev, Delay):
                whole_ticks(ev.extra_s, hz, f"interference[{i}].extra_s")
        wind_hz = self.disturbances.wind.rate_hz
        if hz % wind_hz:
            raise ValueError(
                f"disturbances.wind.rate_hz: {wind_hz} Hz does not divide the physics rate {hz} Hz "
                f"(allowed: a divisor of {hz})"
            )


# --- loading -------------------------------------------------------------------------------------

_INDEX = re.compile(r"^(\w+)\[(\d+)\]$")
_NAMES_ITS_KEY = re.compile(r"^\w+(\[\d+\])?(\.\w+(\[\d+\])?)*: ")
TAGS = ("kind", "dist")  # the tag fields of the discriminated unions (interference kinds, distributions)


def _is_tag(node: Any, part: Any) -> bool:
    """Whether `part` of a pydantic loc is the tag of a discriminated union at `node`, not a key of the file."""
    return isinstance(node, dict) and part not in node and any(node.get(t) == part for t in TAGS)


def apply_override(data: dict, path: str, value: Any) -> None:
    """Set `value` at a dotted key path such as `controller.adrc.axis.k1` or `interference[0].duration_s`."""
    parts = path.split(".")
    node: Any = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        m = _INDEX.match(part)
        key, index = (m.group(1), int(m.group(2))) if m else (part, None)
        if not isinstance(node, dict):
            raise ScenarioError(f"override {path}: '{'.'.join(parts[:i])}' is not a mapping")
        if index is None:
            if last:
                node[key] = value
            else:
                node = node.setdefault(key, {})
            continue
        seq = node.get(key)
        if not isinstance(seq, list) or index >= len(seq):
            n = len(seq) if isinstance(seq, list) else 0
            raise ScenarioError(f"override {path}: {key} has {n} entries, no index {index}")
        if last:
            seq[index] = value
        else:
            node = seq[index]


def _loc_path(loc: tuple, raw: Any) -> str:
    """`interference[2].start_s` from pydantic's loc, dropping discriminator tags it inserts."""
    out = ""
    node = raw
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            node = node[part] if isinstance(node, list) and part < len(node) else None
            continue
        if _is_tag(node, part):
            continue  # the tag of a discriminated union, not a key of the file
        out += f".{part}" if out else str(part)
        node = node.get(part) if isinstance(node, dict) else None
    return out


def _allowed_keys(loc: tuple, raw: Any) -> list[str]:
    """The keys allowed where an unknown key was found (walking the models along `loc`)."""
    annotation: Any = Scenario
    node = raw
    for part in loc[:-1]:
        if isinstance(part, int):
            node = node[part] if isinstance(node, list) and part < len(node) else None
            annotation = next(iter(typing.get_args(annotation)), None)  # list[X] -> X
            continue
        if _is_tag(node, part):
            continue
        model = _model_of(annotation, node)
        field = model.model_fields.get(part) if model else None
        if field is None:
            return []
        node = node.get(part) if isinstance(node, dict) else None
        annotation = field.annotation
    model = _model_of(annotation, node)
    return sorted(model.model_fields) if model else []


def _model_of(annotation: Any, node: Any) -> type[BaseModel] | None:
    """The BaseModel class an annotation refers to (through list[...], Optional, Annotated, unions)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_of(arg, node)
        if found is None:
            continue
        tag = next((t for t in TAGS if t in found.model_fields), None)
        if tag is not None and isinstance(node, dict):
            allowed = getattr(found.model_fields[tag].annotation, "__args__", ())
            if node.get(tag) not in allowed:
                continue
        return found
    return None


def format_validation_error(source: str, exc: ValidationError, raw: Any) -> str:
    """One line per problem: file: key.path: what is wrong (got value; allowed ...)."""
    lines = []
    for err in exc.errors():
        loc = tuple(err["loc"])
        path = _loc_path(loc, raw) or "(top level)"
        msg = err["msg"]
        if err["type"] == "value_error":
            msg = msg.removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            allowed = _allowed_keys(loc, raw)
            msg = f"unknown key; allowed keys: {', '.join(allowed)}" if allowed else "unknown key"
        elif "input" in err and err["type"] != "missing" and not isinstance(err["input"], dict):
            msg = f"{msg} (got {err['input']!r})"
        if not loc and _NAMES_ITS_KEY.match(msg):  # a whole-scenario check that names the key itself
            lines.append(f"{source}: {msg}")
        else:
            lines.append(f"{source}: {path}: {msg}")
    return "\n".join(lines)


def _merged(base: dict, override: dict) -> dict:
    """`base` with `override`'s keys replacing its own, recursively into nested mappings."""
    out = dict(base)
    for key, value in override.items():
        out[key] = _merged(base[key], value) if isinstance(value, dict) and isinstance(base.get(key), dict) else value
    return out


def scenario_from_dict(data: Any, source: str = "<scenario>", source_hash: str = "") -> Scenario:
    """Validate a mapping as a Scenario; errors become one ScenarioError naming `source` and key paths."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the top level must be a mapping of keys, got {type(data).__name__}")
    data = dict(data)
    data.pop("source_hash", None)
    controller = data.get("controller")
    if isinstance(controller, dict):
        # A partial gain block changes only what it names: the rest keeps the tuned values.
        tuned = load_tuned_gains()
        data["controller"] = {
            key: _merged(tuned[key].model_dump(mode="json"), value)
            if key in tuned and isinstance(value, dict)
            else value
            for key, value in controller.items()
        }
    try:
        # Validated as JSON: strict mode then takes YAML lists for tuples, and ints for floats, while
        # still refusing "3" for a number or 1 for a boolean.
        text = json.dumps({**data, "source_hash": source_hash}, default=str)
        scn = Scenario.model_validate_json(text)
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(source, exc, data)) from None
    except ValueError as exc:  # a rate check or a validator outside pydantic's wrapping
        raise ScenarioError(f"{source}: {exc}") from None
    for text in never_happens(scn):
        warnings.warn(f"{source}: {text}", ScenarioWarning, stacklevel=2)
    return scn


def never_happens(scn: Scenario) -> list[str]:
    """The events that start at or after the end of the flight, so never take effect.

    A warning rather than an error: a sweep that shortens `duration_s` (tools/batch_bench.py flies 3 s
    versions of 30 s scenarios) still flies a sound scenario, but a user who set a window past the end by
    mistake is told that the run saw no such event.
    """
    end = scn.duration_s
    timed = [(f"interference[{i}].start_s", ev.start_s) for i, ev in enumerate(scn.interference)]
    d = scn.disturbances
    timed += [(f"disturbances.pushes[{i}].start_s", p.start_s) for i, p in enumerate(d.pushes)]
    timed += [(f"disturbances.wind.gusts[{i}].start_s", g.start_s) for i, g in enumerate(d.wind.gusts)]
    timed += [(f"disturbances.payload[{i}].t_s", p.t_s) for i, p in enumerate(d.payload)]
    return [f"{path}: {t:g} s is at or after the end of the flight (duration_s {end:g} s): it never happens"
            for path, t in timed if t >= end]


def load_scenario(path: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file, after applying dotted-path `overrides` (batch sweeps)."""
    p = Path(path)
    try:
        data = read_yaml(p, "scenario file")
    except InputError as exc:
        raise ScenarioError(str(exc)) from None
    data = copy.deepcopy(data)
    for key, value in (overrides or {}).items():
        if not isinstance(data, dict):
            break
        apply_override(data, key, value)
    digest = hashlib.sha256(p.read_text(encoding="utf-8").encode("utf-8"))  # newlines normalised, as before
    if overrides:
        digest.update(json.dumps(overrides, sort_keys=True, default=str).encode("utf-8"))
    return scenario_from_dict(data, str(p), digest.hexdigest())


# --- setpoint schedules ----------------------------------------------------------------------------


def altitude_at(sp: SetpointsConfig, t_s: float) -> float:
    """Altitude setpoint (m) at time t."""
    pts = sp.altitude
    if t_s <= pts[0].t_s:
        return pts[0].z_m
    for a, b in itertools.pairwise(pts):
        if t_s < b.t_s:
            if sp.altitude_interp == "linear":
                return a.z_m + (b.z_m - a.z_m) * (t_s - a.t_s) / (b.t_s - a.t_s)
            return a.z_m
    return pts[-1].z_m


def attitude_schedule(
    sp: SetpointsConfig, start_yaw_rad: float = 0.0
) -> list[tuple[float, tuple[float, float, float]]]:
    """(t_s, (roll, pitch, yaw) rad) from each attitude step on, with omitted angles carried over."""
    current = [0.0, 0.0, start_yaw_rad]
    out = []
    for step in sp.attitude:
        for i, v in enumerate((step.roll_deg, step.pitch_deg, step.yaw_deg)):
            if v is not None:
                current[i] = math.radians(v)
        out.append((step.t_s, (current[0], current[1], current[2])))
    return out
