"""Physical disturbances: wind (mean, Dryden turbulence, 1−cos gusts), force/torque pushes, payload changes.

`Disturbances.apply(plant, k)` is called by the loop at the ticks it visits; it sets the plant's
wind at the wind rate and changes the push and payload only at their scheduled ticks, so a visit
where nothing changes costs two comparisons. Only the turbulence is random (its own generator).

Dryden turbulence, MIL-F-8785C low-altitude form (h in ft, 10 ≤ h ≤ 1000):
  σ_w = 0.1·W20,  σ_u = σ_v = σ_w / (0.177 + 0.000823·h)^0.4
  L_w = h,        L_u = L_v = h / (0.177 + 0.000823·h)^1.2
  H_u(s) = σ_u·√(2L_u/(πV)) / (1 + (L_u/V)s)
  H_v,w(s) = σ·√(L/(πV))·(1 + √3(L/V)s) / (1 + (L/V)s)²
with V the speed at which the frozen turbulence field passes the vehicle (Taylor's hypothesis). Each
filter is put in state-space form, scaled so that its stationary output variance is exactly σ²
(the gain constants above only fix that variance), and discretized exactly (Van Loan) at the wind
rate; its state starts from the stationary distribution. u is along the mean wind's horizontal
direction (world x when there is none), v to its left, w up.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Protocol

import numpy as np
from pydantic import Field, PlainValidator, field_validator, model_validator

from uavctl.config import Strict
from uavctl.interference import first_tick
from uavctl.noise import StandardNormals
from uavctl.rng import stream

FT = 0.3048  # m per foot


def _vec3(v: Any) -> tuple[float, float, float]:
    if (
        isinstance(v, list | tuple)
        and len(v) == 3
        and all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in v)
    ):
        return (float(v[0]), float(v[1]), float(v[2]))
    raise ValueError(f"expected a list of 3 finite numbers, got {v!r}")


Vec3 = Annotated[tuple[float, float, float], PlainValidator(_vec3)]
NonNeg = Annotated[float, Field(ge=0.0)]

# Upper bounds on what a scenario may ask of the physics. They are far above anything a multirotor flies
# through, so they exclude no real case, and far below what makes MuJoCo's integration blow up (a generalized
# acceleration above mjMAXVAL = 1e10, which MuJoCo answers by resetting the simulation; see uavctl/plant.py).
# Wind: the highest surface gust ever measured is 113 m/s (Barrow Island, 1996, the WMO record); at 120 m/s
# the drag on models/scene.xml's vehicle is 283 N (189 m/s² on its 1.5 kg).
MAX_WIND_MPS = 120.0
# A push of 1000 N is 68 g on the 1.5 kg vehicle (a hard collision, not a gust); 100 N·m is 1000 N at 0.1 m.
MAX_PUSH_FORCE_N = 1000.0
MAX_PUSH_TORQUE_NM = 100.0


def _at_most(v: tuple[float, float, float], limit: float, what: str, unit: str) -> tuple[float, float, float]:
    """`v` if its magnitude is at most `limit`; else a ValueError saying what is allowed."""
    size = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if size > limit:
        raise ValueError(f"{what} {size:g} {unit} is above the limit: allowed a magnitude of at most {limit:g} {unit}")
    return v


class TurbulenceConfig(Strict):
    """Dryden turbulence (MIL-F-8785C, low altitude). Off when wind20_mps is 0 and sigma_mps is not given.

    wind20_mps: mean wind speed at 20 ft (6.1 m), the spec's intensity input, m/s, [0, 30]
      (light 7.7, moderate 15.4, severe 23.1 m/s in the spec's terms: 15, 30, 45 kt).
    altitude_m: height for the spec's scale lengths and intensity ratios, m, (0, 304.8]; below 10 ft
      (3.05 m) the 10 ft values are used, as MATLAB's Dryden block does.
    sigma_mps: (σ_u, σ_v, σ_w) in m/s, each [0, 20], replacing the values from wind20_mps.
    length_m: (L_u, L_v, L_w) in m, each (0, 1e4], replacing the values from altitude_m.
    airspeed_mps: V, m/s, (0, 100]; default: the mean wind speed, at least 1 m/s.
    """

    wind20_mps: Annotated[float, Field(ge=0.0, le=30.0)] = 0.0
    altitude_m: Annotated[float, Field(gt=0.0, le=304.8)] = 10.0
    sigma_mps: Vec3 | None = None
    length_m: Vec3 | None = None
    airspeed_mps: Annotated[float, Field(gt=0.0, le=100.0)] | None = None

    @model_validator(mode="after")
    def _ranges(self) -> TurbulenceConfig:
        if self.sigma_mps is not None and not all(0.0 <= s <= 20.0 for s in self.sigma_mps):
            raise ValueError(f"sigma_mps: each must be in [0, 20] m/s, got {self.sigma_mps}")
        if self.length_m is not None and not all(0.0 < s <= 1e4 for s in self.length_m):
            raise ValueError(f"length_m: each must be in (0, 1e4] m, got {self.length_m}")
        return self

    def sigmas(self) -> tuple[float, float, float]:
        """(σ_u, σ_v, σ_w), m/s."""
        if self.sigma_mps is not None:
            return self.sigma_mps
        h = max(self.altitude_m / FT, 10.0)
        s_w = 0.1 * self.wind20_mps
        s_uv = s_w / (0.177 + 0.000823 * h) ** 0.4
        return (s_uv, s_uv, s_w)

    def lengths(self) -> tuple[float, float, float]:
        """(L_u, L_v, L_w), m."""
        if self.length_m is not None:
            return self.length_m
        h = max(self.altitude_m / FT, 10.0)
        l_uv = h / (0.177 + 0.000823 * h) ** 1.2
        return (l_uv * FT, l_uv * FT, h * FT)

    @property
    def active(self) -> bool:
        return any(s > 0.0 for s in self.sigmas())


class GustConfig(Strict):
    """A discrete 1−cos gust: v(t) = peak·(1 − cos(2π(t − start_s)/duration_s))/2 inside the window.

    The full wave rises to `peak_mps` (world frame, m/s) at mid-window and falls back to 0, so a gust
    ends (MIL-F-8785C's discrete gust is the rising half followed by a hold). start_s: s, >= 0;
    duration_s: s, (0, 600]; |peak_mps| at most 120 m/s (MAX_WIND_MPS).
    """

    start_s: NonNeg
    duration_s: Annotated[float, Field(gt=0.0, le=600.0)]
    peak_mps: Vec3

    @field_validator("peak_mps")
    @classmethod
    def _physical(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        return _at_most(v, MAX_WIND_MPS, "a gust peak of", "m/s")


class WindConfig(Strict):
    """Wind in the world frame: mean + turbulence + gusts, updated at rate_hz (must divide the physics rate).

    mean_mps: m/s, world, a speed of at most 120 m/s (MAX_WIND_MPS). rate_hz: Hz, [1, 1000], default 100.
    """

    mean_mps: Vec3 = (0.0, 0.0, 0.0)
    turbulence: TurbulenceConfig = Field(default_factory=TurbulenceConfig)
    gusts: list[GustConfig] = Field(default_factory=list)
    rate_hz: Annotated[int, Field(ge=1, le=1000)] = 100

    @field_validator("mean_mps")
    @classmethod
    def _physical(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        return _at_most(v, MAX_WIND_MPS, "a wind speed of", "m/s")


class PushConfig(Strict):
    """A force and torque at the centre of mass, world frame, for `duration_s` from `start_s`.

    force_n: N, a magnitude of at most 1000 N (MAX_PUSH_FORCE_N); torque_nm: N·m, at most 100 N·m
    (MAX_PUSH_TORQUE_NM); start_s: s, >= 0; duration_s: s, (0, 3600]. Overlapping pushes add.
    """

    start_s: NonNeg
    duration_s: Annotated[float, Field(gt=0.0, le=3600.0)]
    force_n: Vec3 = (0.0, 0.0, 0.0)
    torque_nm: Vec3 = (0.0, 0.0, 0.0)

    @field_validator("force_n")
    @classmethod
    def _physical_force(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        return _at_most(v, MAX_PUSH_FORCE_N, "a force of", "N")

    @field_validator("torque_nm")
    @classmethod
    def _physical_torque(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        return _at_most(v, MAX_PUSH_TORQUE_NM, "a torque of", "N·m")


class PayloadChange(Strict):
    """From t_s (s, >= 0) on, extra_mass_kg (kg, [0, 10]) sits at the CoM; a later entry replaces it."""

    t_s: NonNeg
    extra_mass_kg: Annotated[float, Field(ge=0.0, le=10.0)]


class DisturbancesConfig(Strict):
    """Wind, pushes and payload changes (none by default)."""

    wind: WindConfig = Field(default_factory=WindConfig)
    pushes: list[PushConfig] = Field(default_factory=list)
    payload: list[PayloadChange] = Field(default_factory=list)

    @model_validator(mode="after")
    def _distinct_payload_times(self) -> DisturbancesConfig:
        times = [p.t_s for p in self.payload]
        if len(set(times)) != len(times):
            raise ValueError(f"payload: two changes at the same t_s ({sorted(times)})")
        return self


class DisturbedPlant(Protocol):
    """What the disturbances set on the plant (uavctl.plant.Plant provides it)."""

    def set_wind(self, wind_w: np.ndarray) -> None: ...
    def push(self, force_w: np.ndarray, torque_w: np.ndarray) -> None: ...
    def set_payload(self, extra_mass_kg: float) -> None: ...


# --- Dryden filters ------------------------------------------------------------------------------


class _DrydenAxis:
    """One Dryden shaping filter, exactly discretized; `step` advances it one wind period."""

    def __init__(self, order: int, sigma: float, length_m: float, speed_mps: float, dt_s: float) -> None:
        from scipy.linalg import expm, solve_continuous_lyapunov  # here: importing scipy takes 0.3 s

        tau = length_m / speed_mps
        if order == 1:  # 1/(1 + τs)
            a = np.array([[-1.0 / tau]])
            b = np.array([[1.0 / tau]])
            c = np.array([1.0])
        else:  # (1 + √3·τs)/(1 + τs)², controllable canonical form
            a = np.array([[0.0, 1.0], [-1.0 / tau**2, -2.0 / tau]])
            b = np.array([[0.0], [1.0]])
            c = np.array([1.0 / tau**2, math.sqrt(3.0) / tau])
        n = order
        p_inf = solve_continuous_lyapunov(a, -b @ b.T)  # A·P + P·Aᵀ + B·Bᵀ = 0 (unit white noise)
        c = c * (sigma / math.sqrt(float(c @ p_inf @ c)))  # output variance = σ²
        # Van Loan: expm([[-A, BBᵀ], [0, Aᵀ]]·dt) = [[., F12], [0, F22]]; Φ = F22ᵀ, Qd = Φ·F12
        m = np.zeros((2 * n, 2 * n))
        m[:n, :n] = -a
        m[:n, n:] = b @ b.T
        m[n:, n:] = a.T
        f = expm(m * dt_s)
        phi = f[n:, n:].T
        qd = phi @ f[:n, n:]
        # flattened, for the scalar update below (a 1-state filter is padded to 2 with zeros)
        pad = np.zeros((2, 2))
        pad[:n, :n] = phi
        self._phi = pad.flatten().tolist()
        pad = np.zeros((2, 2))
        pad[:n, :n] = _sqrt_psd(0.5 * (qd + qd.T))
        self._q_sqrt = pad.flatten().tolist()
        self._p0 = _sqrt_psd(p_inf)
        self._c0, self._c1 = float(c[0]), float(c[1]) if n == 2 else 0.0
        self._x0 = self._x1 = 0.0

    def start(self, w: list[float]) -> None:
        """Draw the initial state from the stationary distribution (w: `order` standard normals)."""
        x = self._p0 @ np.asarray(w, dtype=float)
        self._x0 = float(x[0])
        self._x1 = float(x[1]) if len(x) > 1 else 0.0

    def step(self, w0: float, w1: float) -> None:
        """x ← Φ·x + √Qd·w, with w standard normals (w1 unused by a first-order filter)."""
        a, b, c, d = self._phi
        e, f, g, h = self._q_sqrt
        x0, x1 = self._x0, self._x1
        self._x0 = a * x0 + b * x1 + e * w0 + f * w1
        self._x1 = c * x0 + d * x1 + g * w0 + h * w1

    def output(self) -> float:
        """The turbulence velocity y = C·x, m/s."""
        return self._c0 * self._x0 + self._c1 * self._x1


def _sqrt_psd(m: np.ndarray) -> np.ndarray:
    """A square root S·Sᵀ = M of a symmetric positive semi-definite matrix (eigen-decomposition)."""
    vals, vecs = np.linalg.eigh(m)
    return vecs * np.sqrt(np.clip(vals, 0.0, None))


class Disturbances:
    """Applies the configured wind, pushes and payload changes to the plant at the ticks the loop visits."""

    def __init__(
        self,
        config: DisturbancesConfig,
        seed: int,
        physics_hz: int,
        mean_offset_mps: tuple[float, float, float] | None = None,
    ) -> None:
        """`mean_offset_mps`: added to the configured mean wind (a per-flight draw, uavctl/randomize.py)."""
        w = config.wind
        if physics_hz % w.rate_hz != 0:
            raise ValueError(
                f"disturbances.wind.rate_hz: {w.rate_hz} Hz does not divide the physics rate {physics_hz} Hz "
                f"(allowed: a divisor of {physics_hz})"
            )
        self._hz = physics_hz
        self._wind_period = physics_hz // w.rate_hz
        self._mean = list(w.mean_mps)
        if mean_offset_mps is not None:
            self._mean = [a + b for a, b in zip(self._mean, mean_offset_mps, strict=True)]
        dt_w = 1.0 / w.rate_hz
        # turbulence axes: u along the mean horizontal wind, v to its left, w up
        heading = math.atan2(self._mean[1], self._mean[0]) if math.hypot(*self._mean[:2]) > 1e-9 else 0.0
        self._cu, self._su = math.cos(heading), math.sin(heading)
        turb = w.turbulence
        self._turb: list[_DrydenAxis] = []
        if turb.active:
            speed = turb.airspeed_mps or max(math.sqrt(sum(v * v for v in self._mean)), 1.0)
            sig, length = turb.sigmas(), turb.lengths()
            self._turb = [_DrydenAxis(1 if i == 0 else 2, sig[i], length[i], speed, dt_w) for i in range(3)]
            self._normals = StandardNormals(stream(seed, "disturbance.turbulence"), 5)
            first = self._normals.next()
            self._turb[0].start(first[:1])
            self._turb[1].start(first[1:3])
            self._turb[2].start(first[3:5])
        self._gusts = [
            (first_tick(g.start_s, physics_hz), first_tick(g.start_s + g.duration_s, physics_hz), g)
            for g in w.gusts
        ]
        self._wind_varies = bool(self._turb or self._gusts)
        self._next_wind = 0
        self._turb_k = 0  # the tick the turbulence state belongs to
        self._wind_buf = np.zeros(3)

        # scheduled changes of push and payload: (tick, ...) boundaries
        self._pushes = [
            (first_tick(p.start_s, physics_hz), first_tick(p.start_s + p.duration_s, physics_hz), p)
            for p in config.pushes
        ]
        self._payload = sorted((first_tick(p.t_s, physics_hz), p.extra_mass_kg) for p in config.payload)
        self._boundaries = sorted(
            {k for a, b, _ in self._pushes for k in (a, b)} | {k for k, _ in self._payload} | {0}
        )
        self._next_change = 0
        # the loop must visit every wind update and every push/payload boundary (gusts act at wind updates)
        self.tick_divisor = math.gcd(self._wind_period, *self._boundaries)

    @property
    def next_k(self) -> float:
        """The first tick at which `apply` has anything to do (a lockstep group skips it before)."""
        return min(self._next_wind, self._next_change)

    def apply(self, plant: DisturbedPlant, k: int) -> None:
        """Set the plant's wind, push and payload as scheduled for tick k."""
        if k >= self._next_wind:
            self._update_wind(plant, k)
        if k >= self._next_change:
            self._update_schedule(plant, k)

    def _update_wind(self, plant: DisturbedPlant, k: int) -> None:
        p = self._wind_period
        if not self._wind_varies:
            self._wind_buf[:] = self._mean
            plant.set_wind(self._wind_buf)
            self._next_wind = math.inf
            return
        u = v = wz = 0.0
        if self._turb:
            # one filter step per wind period since the last update (one per call when the loop visits each)
            tu, tv, tw = self._turb
            while self._turb_k + p <= k:
                w = self._normals.next()
                tu.step(w[0], 0.0)
                tv.step(w[1], w[2])
                tw.step(w[3], w[4])
                self._turb_k += p
            u, v, wz = tu.output(), tv.output(), tw.output()
        x = self._mean[0] + self._cu * u - self._su * v
        y = self._mean[1] + self._su * u + self._cu * v
        z = self._mean[2] + wz
        if self._gusts:
            t = k / self._hz
            for a, b, g in self._gusts:
                if a <= k < b:
                    s = 0.5 * (1.0 - math.cos(2.0 * math.pi * (t - g.start_s) / g.duration_s))
                    x += s * g.peak_mps[0]
                    y += s * g.peak_mps[1]
                    z += s * g.peak_mps[2]
        buf = self._wind_buf
        buf[0], buf[1], buf[2] = x, y, z
        plant.set_wind(buf)
        self._next_wind = k - k % p + p

    def _update_schedule(self, plant: DisturbedPlant, k: int) -> None:
        force = [0.0, 0.0, 0.0]
        torque = [0.0, 0.0, 0.0]
        for a, b, push in self._pushes:
            if a <= k < b:
                for i in range(3):
                    force[i] += push.force_n[i]
                    torque[i] += push.torque_nm[i]
        plant.push(np.array(force), np.array(torque))
        mass = 0.0
        for tick, m in self._payload:
            if tick <= k:
                mass = m
        plant.set_payload(mass)
        self._next_change = next((b for b in self._boundaries if b > k), math.inf)
