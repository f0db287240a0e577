"""Physical randomization: each flight's mass, inertia, motor lag, thrust limits, sensor biases and mean wind
drawn from its seed, so that a sweep over seeds flies a fleet of slightly different vehicles (docs/randomization.md).

The scenario's `randomize:` block states the distributions; `draw(cfg, seed)` gives the values, a
`PhysicalDraw`. Each quantity comes from its own named stream `randomize.<name>` of `uavctl.rng`, so adding
a quantity never shifts another, nor any stream that existed before: a scenario without the block flies
bit-identically to before.

Who sees what: the truth side uses the draw. The plant writes it into its own MjModel once, at
construction (`apply`); the sensors add the biases; the disturbances add the mean wind. The controllers
keep the nominal values they were given before (the model file's mass, inertia, hover thrust and thrust
limit): randomization is model error that the controllers must be robust to.

MjModel fields written by `apply` (plain writes, once, before the first step, so that an engine stepping
many flights on mujoco.batch can copy them into its per-simulation fields):
    body_mass[quad]               the model's value × mass factor
    body_inertia[quad]            principal moments × per-body-axis factors (capped, see below)
    actuator_dynprm[rotor_i, 0]   motor time constant τ_i, s (dyntype filter / filterexact)
    actuator_ctrlrange[rotor_i, 1]  the model's thrust limit × per-rotor factor
body_subtreemass is left as compiled (MuJoCo's dynamics read body_mass; payload changes do the same).
The mean wind is no construction-time write: its drawn offset is added to `disturbances.wind.mean_mps`
and reaches MuJoCo as opt.wind through uavctl.disturbances, as all wind does (once the vehicle flies).

Bounds, so that no draw can make the model unphysical:
- a normal draw is truncated at ±3 sd (drawn exactly, by the inverse CDF on the truncated range);
  with sd_frac <= 0.3 a relative factor 1 + x stays in [0.1, 1.9];
- uniform fractions lie in [-0.9, 1], so a factor lies in [0.1, 2];
- motor time constants lie in [1 ms, 1 s];
- inertia: each principal moment stays > 0 (positive definite), and a moment that would exceed the
  sum of the other two (no mass distribution has that) is capped at that sum, the flat-plate limit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from statistics import NormalDist
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
from pydantic import Discriminator, Field, Tag, model_validator

from uavctl.config import Strict
from uavctl.rng import stream

if TYPE_CHECKING:  # the scenario loader imports this module: it stays free of MuJoCo's import
    from uavctl.mujoco_env import mujoco

N_ROTORS = 4  # the plant's four rotors (uavctl.plant.ROTORS)
TRUNCATE_SD = 3.0  # normal draws are truncated at ± this many standard deviations
TAU_MIN_S, TAU_MAX_S = 1e-3, 1.0

Frac = Annotated[float, Field(ge=-0.9, le=1.0)]
Tau = Annotated[float, Field(ge=TAU_MIN_S, le=TAU_MAX_S)]


# --- the scenario block --------------------------------------------------------------------------


def _check_ordered(low: float, high: float, suffix: str, unit: str = "") -> None:
    """A uniform range's bounds `low_<suffix>` <= `high_<suffix>` (ValueError naming both otherwise)."""
    if high < low:
        raise ValueError(f"high_{suffix}: {high}{unit} is below low_{suffix} {low}{unit} (allowed: >= low_{suffix})")


class RelativeNormal(Strict):
    """factor = 1 + x, x ~ N(0, sd_frac²) truncated at ±3 sd; sd_frac in [0, 0.3] (factor in [0.1, 1.9])."""

    dist: Literal["normal"]
    sd_frac: Annotated[float, Field(ge=0.0, le=0.3)]


class RelativeUniform(Strict):
    """factor = 1 + x, x ~ U(low_frac, high_frac); each in [-0.9, 1], low_frac <= high_frac."""

    dist: Literal["uniform"]
    low_frac: Frac
    high_frac: Frac

    @model_validator(mode="after")
    def _ordered(self) -> RelativeUniform:
        _check_ordered(self.low_frac, self.high_frac, "frac")
        return self


class TauUniform(Strict):
    """τ ~ U(low_s, high_s), s; each in [0.001, 1], low_s <= high_s."""

    dist: Literal["uniform"]
    low_s: Tau
    high_s: Tau

    @model_validator(mode="after")
    def _ordered(self) -> TauUniform:
        _check_ordered(self.low_s, self.high_s, "s", " s")
        return self


class TauNormal(Strict):
    """τ ~ N(mean_s, sd_s²) truncated at ±3 sd, s; mean_s ± 3·sd_s must lie in [0.001, 1]."""

    dist: Literal["normal"]
    mean_s: Tau
    sd_s: Annotated[float, Field(ge=0.0, le=TAU_MAX_S)]

    @model_validator(mode="after")
    def _inside(self) -> TauNormal:
        lo, hi = self.mean_s - TRUNCATE_SD * self.sd_s, self.mean_s + TRUNCATE_SD * self.sd_s
        if lo < TAU_MIN_S or hi > TAU_MAX_S:
            raise ValueError(
                f"sd_s: mean_s ± 3·sd_s = [{lo:g}, {hi:g}] s leaves the allowed [{TAU_MIN_S:g}, {TAU_MAX_S:g}] s"
            )
        return self


def _dist_of(v: object) -> object:
    return v.get("dist") if isinstance(v, dict) else getattr(v, "dist", None)


# A missing or unknown `dist` names the allowed ones (pydantic's own message does not, when it is missing;
# a custom message needs a callable discriminator).
_DIST = Discriminator(
    _dist_of, custom_error_type="dist", custom_error_message="dist: missing or unknown (allowed: normal, uniform)"
)
Relative = Annotated[Annotated[RelativeNormal, Tag("normal")] | Annotated[RelativeUniform, Tag("uniform")], _DIST]
TauDist = Annotated[Annotated[TauNormal, Tag("normal")] | Annotated[TauUniform, Tag("uniform")], _DIST]


class SensorBiasConfig(Strict):
    """Constant sensor biases, zero-mean normals truncated at ±3 sd, added to the sensors' own errors.

    accel_sd_mps2: per accelerometer axis, m/s², [0, 2]. gyro_sd_rads: per gyro axis, rad/s, [0, 0.5].
    baro_sd_m: barometric height, m, [0, 50].
    """

    accel_sd_mps2: Annotated[float, Field(ge=0.0, le=2.0)] = 0.0
    gyro_sd_rads: Annotated[float, Field(ge=0.0, le=0.5)] = 0.0
    baro_sd_m: Annotated[float, Field(ge=0.0, le=50.0)] = 0.0


class WindDrawConfig(Strict):
    """A mean-wind offset added to `disturbances.wind.mean_mps`, zero-mean normals truncated at ±3 sd.

    mean_sd_mps: per horizontal axis (world x, y), m/s, [0, 10]. vertical_sd_mps: world z, m/s, [0, 5].
    """

    mean_sd_mps: Annotated[float, Field(ge=0.0, le=10.0)] = 0.0
    vertical_sd_mps: Annotated[float, Field(ge=0.0, le=5.0)] = 0.0


class RandomizeConfig(Strict):
    """What is drawn per flight (from its seed), each optional; an omitted quantity keeps the model's value.

    mass: the body's mass × (1 + x). inertia: Ixx, Iyy, Izz each × (1 + x), one draw per body axis (applied
      to the principal moment whose axis is nearest that body axis).
    motor_tau: each rotor's motor time constant, s, one draw per rotor.
    thrust_max: each rotor's thrust limit × (1 + x), one draw per rotor.
    sensor_bias: accelerometer, gyro and barometer biases. wind: a mean-wind offset.
    Relative draws: {dist: normal, sd_frac} or {dist: uniform, low_frac, high_frac};
    motor_tau: {dist: uniform, low_s, high_s} or {dist: normal, mean_s, sd_s}.
    """

    mass: Relative | None = None
    inertia: Relative | None = None
    motor_tau: TauDist | None = None
    thrust_max: Relative | None = None
    sensor_bias: SensorBiasConfig = Field(default_factory=SensorBiasConfig)
    wind: WindDrawConfig = Field(default_factory=WindDrawConfig)


# --- drawing -------------------------------------------------------------------------------------

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class PhysicalDraw:
    """One flight's drawn values. Factors multiply the model's values; motor_tau_s None keeps the model's."""

    mass_factor: float = 1.0
    inertia_factors: Vec3 = (1.0, 1.0, 1.0)
    motor_tau_s: tuple[float, ...] | None = None
    thrust_max_factors: tuple[float, ...] = (1.0,) * N_ROTORS
    accel_bias_mps2: Vec3 = (0.0, 0.0, 0.0)
    gyro_bias_rads: Vec3 = (0.0, 0.0, 0.0)
    baro_bias_m: float = 0.0
    wind_offset_mps: Vec3 = (0.0, 0.0, 0.0)

    def as_dict(self) -> dict:
        return asdict(self)


_STD = NormalDist()
_P_LO = 0.5 * math.erfc(TRUNCATE_SD / math.sqrt(2.0))  # Φ(-3)
_P_HI = 1.0 - _P_LO  # Φ(3)


def truncated_normals(rng: np.random.Generator, n: int) -> np.ndarray:
    """n standard normals truncated to [-3, 3]: x = Φ⁻¹(Φ(-3) + u·(Φ(3) − Φ(-3))), u ~ U[0, 1).

    One uniform per value (no rejection loop), so the stream's use never depends on the values drawn.
    Φ⁻¹ is the standard library's (Wichura's AS 241, pure Python: the same bits in every process); the
    clip only guards the last bit of its rounding.
    """
    x = [_STD.inv_cdf(_P_LO + u * (_P_HI - _P_LO)) for u in rng.random(n).tolist()]
    return np.clip(np.array(x), -TRUNCATE_SD, TRUNCATE_SD)


def _relative(cfg: RelativeNormal | RelativeUniform | None, seed: int, name: str, n: int) -> tuple[float, ...]:
    """n factors 1 + x from the stream randomize.<name> (all 1.0 when the quantity is not randomized)."""
    if cfg is None:
        return (1.0,) * n
    rng = stream(seed, f"randomize.{name}")
    if isinstance(cfg, RelativeNormal):
        x = cfg.sd_frac * truncated_normals(rng, n)
    else:
        x = cfg.low_frac + rng.random(n) * (cfg.high_frac - cfg.low_frac)
    return tuple(float(1.0 + v) for v in x)


def _tau(cfg: TauUniform | TauNormal | None, seed: int) -> tuple[float, ...] | None:
    if cfg is None:
        return None
    rng = stream(seed, "randomize.motor_tau")
    if isinstance(cfg, TauNormal):
        tau = cfg.mean_s + cfg.sd_s * truncated_normals(rng, N_ROTORS)
    else:
        tau = cfg.low_s + rng.random(N_ROTORS) * (cfg.high_s - cfg.low_s)
    return tuple(float(v) for v in np.clip(tau, TAU_MIN_S, TAU_MAX_S))


def _vec3(v: np.ndarray) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def draw(cfg: RandomizeConfig, seed: int) -> PhysicalDraw:
    """The physical values of the flight seeded with `seed` (the same in any process)."""
    b = cfg.sensor_bias
    bias = truncated_normals(stream(seed, "randomize.sensor_bias"), 7)
    bias *= np.array([b.accel_sd_mps2] * 3 + [b.gyro_sd_rads] * 3 + [b.baro_sd_m])
    w = cfg.wind
    wind = truncated_normals(stream(seed, "randomize.wind"), 3)
    wind *= np.array([w.mean_sd_mps, w.mean_sd_mps, w.vertical_sd_mps])
    inertia = _relative(cfg.inertia, seed, "inertia", 3)
    return PhysicalDraw(
        mass_factor=_relative(cfg.mass, seed, "mass", 1)[0],
        inertia_factors=(inertia[0], inertia[1], inertia[2]),
        motor_tau_s=_tau(cfg.motor_tau, seed),
        thrust_max_factors=_relative(cfg.thrust_max, seed, "thrust_max", N_ROTORS),
        accel_bias_mps2=_vec3(bias[0:3]),
        gyro_bias_rads=_vec3(bias[3:6]),
        baro_bias_m=float(bias[6]),
        wind_offset_mps=_vec3(wind),
    )


# --- the model ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModelValues:
    """The model values randomization changes: body mass (kg), inertia (kg·m², the diagonal Ixx, Iyy, Izz
    in body axes about the CoM), and per rotor the motor time constant (s) and thrust limit (N)."""

    mass_kg: float
    inertia_kg_m2: Vec3
    motor_tau_s: tuple[float, ...]
    thrust_max_n: tuple[float, ...]


def body_axis_of_moments(model: mujoco.MjModel, body_id: int) -> list[int]:
    """For each principal moment (MuJoCo's order), the body axis (0 x, 1 y, 2 z) its axis lies closest to."""
    from uavctl.mujoco_env import principal_axes  # here: the scenario loader imports this module

    return [int(i) for i in np.argmax(np.abs(principal_axes(model, body_id)), axis=0)]


def model_values(model: mujoco.MjModel, body_id: int, rotor_ids: list[int]) -> ModelValues:
    """The values now in `model`; the inertia as its diagonal in body axes (Ixx, Iyy, Izz about the CoM)."""
    from uavctl.mujoco_env import body_inertia_diag  # here: the scenario loader imports this module

    return ModelValues(
        float(model.body_mass[body_id]),
        _vec3(body_inertia_diag(model, body_id)),
        tuple(float(model.actuator_dynprm[i, 0]) for i in rotor_ids),
        tuple(float(model.actuator_ctrlrange[i, 1]) for i in rotor_ids),
    )


def capped_inertia(moments: np.ndarray) -> np.ndarray:
    """Principal moments with the largest capped at the sum of the other two (the triangle inequality
    I_a <= I_b + I_c that every real mass distribution meets; equality is a flat plate)."""
    out = np.array(moments, dtype=float)
    big = int(np.argmax(out))
    rest = float(out.sum() - out[big])
    if out[big] > rest:
        out[big] = rest
    return out


def apply(model: mujoco.MjModel, body_id: int, rotor_ids: list[int], d: PhysicalDraw) -> None:
    """Write the draw into `model` (the fields listed in the module docstring), once, before the first step."""
    model.body_mass[body_id] *= d.mass_factor
    # the factors are per body axis (x, y, z); each principal moment takes its nearest body axis's factor
    factors = np.array(d.inertia_factors)[body_axis_of_moments(model, body_id)]
    model.body_inertia[body_id] = capped_inertia(model.body_inertia[body_id] * factors)
    for j, i in enumerate(rotor_ids):
        if d.motor_tau_s is not None:
            model.actuator_dynprm[i, 0] = d.motor_tau_s[j]
        model.actuator_ctrlrange[i, 1] *= d.thrust_max_factors[j]


def record(d: PhysicalDraw, nominal: ModelValues, true: ModelValues, wind_mean_mps: Vec3) -> dict:
    """The `physical` section of result.json and the log metadata: what the flight's vehicle really had
    (the values flown, after the inertia cap; the total mean wind), and the nominal values beside them."""
    return {
        **_lists(true),
        "accel_bias_mps2": list(d.accel_bias_mps2),
        "gyro_bias_rads": list(d.gyro_bias_rads),
        "baro_bias_m": d.baro_bias_m,
        "wind_mean_mps": [a + b for a, b in zip(wind_mean_mps, d.wind_offset_mps, strict=True)],
        "nominal": {**_lists(nominal), "wind_mean_mps": list(wind_mean_mps)},
    }


def _lists(v: ModelValues) -> dict:
    """`v` as a JSON-like dict (tuples as lists, as they read back from result.json)."""
    return {k: list(x) if isinstance(x, tuple) else x for k, x in asdict(v).items()}
