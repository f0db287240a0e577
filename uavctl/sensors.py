"""Sensors: the plant's true readings -> noisy, quantized, delayed samples, through the interference layer.

Each sensor samples at its own rate (an integer number of physics ticks), adds its own errors
(turn-on bias, bias random walk, white noise, drift, quantization; numbers and sources in
docs/sensors.md), applies the interference events active at the sample tick, and hands the sample
to a delay line that delivers it `latency_s` later. `SensorSuite.poll(k)` returns what arrives at
tick k. Only this module and the plant read the true state.

Hot path: `poll` runs at up to 500 Hz, so every noise process is pre-drawn in blocks
(uavctl/noise.py), the IMU reading is one compiled kernel writing into a preallocated block (the
slower sensors do their math on Python floats, the barometer's pressure math in one kernel), a sensor
without latency or delay events skips the delay line, and no pydantic object is touched.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from uavctl.config import RatesConfig
from uavctl.flightlog import COL
from uavctl.gnss.config import JammerConfig, SpooferConfig
from uavctl.gnss.receiver import FIX_3D, FIX_NAMES, NONE, RTK_FIXED, RTK_FLOAT, Receiver, Solution
from uavctl.interference import Effects, InterferenceEvent, StreamInterference, split_by_stream, whole_ticks
from uavctl.interference import windows as event_windows
from uavctl.jit import kernel
from uavctl.messages import BaroSample, GnssSample, GnssStatus, ImuSample, MagSample, Measurements, RangeSample
from uavctl.noise import (
    BiasedWhite,
    GaussMarkov,
    StandardNormals,
    random_walk_step,
    white_sigma,
)
from uavctl.rng import stream
from uavctl.sensor_config import (
    G0,
    BaroConfig,
    ImuConfig,
    MagConfig,
    RtkConfig,
    SensorsConfig,
    UltrasonicConfig,
)

if TYPE_CHECKING:
    from uavctl.randomize import PhysicalDraw



class PlantReadings(Protocol):
    """What the sensors read from the plant (uavctl.plant.Plant provides it)."""

    physics_hz: int

    @property
    def pos_w(self) -> np.ndarray: ...
    @property
    def vel_w(self) -> np.ndarray: ...
    @property
    def specific_force_b(self) -> np.ndarray: ...
    @property
    def gyro_b(self) -> np.ndarray: ...
    @property
    def mag_b(self) -> np.ndarray: ...
    @property
    def range_m(self) -> float: ...


# --- ISA barometric model ------------------------------------------------------------------------

ISA_P0_PA = 101325.0  # sea-level pressure
ISA_T0_K = 288.15  # sea-level temperature
ISA_LAPSE_K_M = 0.0065  # troposphere lapse rate
ISA_EXP = G0 * 0.0289644 / (8.31447 * ISA_LAPSE_K_M)  # g0·M/(R·L) = 5.2559


@kernel
def isa_pressure_pa(alt_m: float) -> float:
    """ISA troposphere: p = p0·(1 − L·h/T0)^(g0·M/(R·L)), h above mean sea level."""
    return ISA_P0_PA * (1.0 - ISA_LAPSE_K_M * alt_m / ISA_T0_K) ** ISA_EXP


@kernel
def isa_altitude_m(p_pa: float) -> float:
    """Inverse of isa_pressure_pa: h = (T0/L)·(1 − (p/p0)^(1/exp))."""
    return ISA_T0_K / ISA_LAPSE_K_M * (1.0 - (p_pa / ISA_P0_PA) ** (1.0 / ISA_EXP))


@kernel
def _quantize(x: float, lsb: float) -> float:
    """x rounded to the ADC step: rint(x/lsb)·lsb (ties to even, as Python's round); lsb 0: x unchanged.

    The + 0.0 turns rint's −0.0 (of x/lsb in (−0.5, 0)) into the +0.0 that the integer round gives.
    """
    if lsb > 0.0:
        return (np.rint(x / lsb) + 0.0) * lsb
    return x


@kernel
def _baro_height(z: float, w: float, drift: float, site: float, lsb: float) -> float:
    """The barometer's height for true height z: p = P_isa(z + site) + drift + w (Pa), quantized to
    the LSB, then h = H_isa(p) − site (one kernel: the pressure math of a sample in one call).

    float(): a no-op compiled; interpreted (NUMBA_DISABLE_JIT=1) it turns np.rint's np.float64 back into a float.
    """
    return float(isa_altitude_m(_quantize(isa_pressure_pa(z + site) + drift + w, lsb)) - site)


# --- the sensors ---------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Timing:
    """A sensor's sample period and latency (physics ticks), its interference and the tick length."""

    period: int
    latency: int
    itf: StreamInterference
    dt_s: float


class _Sensor:
    """Sampling at a period, interference at the sample tick, stuck-value hold, and the delay line.

    Subclasses implement `_clean(k)` (the message of sample tick k outside interference, or None if
    the sensor gives nothing; it records its values in `_held`), `_measure(t, fx)` (the values under
    the effects fx, or None) and `_message(t, values)` (the message, or None). Each advances the
    sensor's noise processes once per sample. The IMU overrides `_disturbed`.
    """

    def __init__(self, plant: PlantReadings, timing: Timing) -> None:
        self._plant = plant
        self.period = timing.period
        self.latency = timing.latency
        self._itf = timing.itf
        self._itf_lo, self._itf_hi = timing.itf.window_ticks
        self._dt = timing.dt_s
        self._held: Sequence[float] | None = None
        self._queue: list[tuple[int, object]] = []  # (due tick, message), in sample order
        self._next_due = math.inf
        self._next_sample = 0
        self.next_k = 0  # the first tick at which poll has anything to do
        if self.latency == 0 and not timing.itf.delay_ticks:  # the delay line would stay empty: skip it
            self.poll = self._poll_direct  # type: ignore[method-assign]

    def _clean(self, k: int) -> object | None:
        raise NotImplementedError

    def _measure(self, t: float, fx: Effects) -> Sequence[float] | None:
        raise NotImplementedError

    def _message(self, t: float, values: Sequence[float]) -> object | None:
        raise NotImplementedError

    def _sample(self, k: int) -> tuple[object | None, int]:
        """The message of sample tick k (or None) and its extra delay in ticks."""
        if not self._itf_lo <= k < self._itf_hi:  # StreamInterference.covers(k), inlined
            return self._clean(k), 0
        return self._disturbed(k)

    def _disturbed(self, k: int) -> tuple[object | None, int]:
        """`_sample` inside the interference window: the effects, then the stuck-value hold and dropout."""
        t = k * self._dt
        fx = self._itf.effects(k, t)
        values = self._measure(t, fx)
        held = self._held
        if held is not None and True in fx.stuck:
            if values is None:
                values = list(held) if all(fx.stuck) else None
            else:
                values = [h if s else v for v, h, s in zip(values, held, fx.stuck, strict=True)]
        if fx.dropped or values is None:
            return None, 0
        self._held = values
        return self._message(t, values), fx.extra_ticks

    def _poll_direct(self, k: int) -> object | None:
        """`poll` without latency and delay events: a sample is delivered at its own tick."""
        if k < self._next_sample:
            return None
        period = self.period
        self._next_sample = self.next_k = k - k % period + period
        if self._itf_lo <= k < self._itf_hi:  # StreamInterference.covers(k), inlined
            return self._disturbed(k)[0]
        return self._clean(k)

    def poll(self, k: int) -> object | None:
        """The sample delivered at tick k, if any (taking a new sample when k is a sample tick).

        A delay line: a sample taken at tick s arrives at s + latency (+ any delay event). When
        several are due, the newest is delivered and older ones are dropped as stale (a receiver
        keeps the latest), so samples never arrive out of order. Nothing happens before `next_k`.
        """
        if k >= self._next_sample:
            period = self.period
            self._next_sample = k - k % period + period
            msg, extra = self._sample(k)
            if msg is not None:
                due = k + self.latency + extra
                if due == k and not self._queue:  # nothing in the delay line: deliver now
                    self.next_k = self._next_sample
                    return msg
                self._queue.append((due, msg))
                if due < self._next_due:
                    self._next_due = due
        out = None
        if k >= self._next_due:
            q = self._queue
            for i in range(len(q) - 1, -1, -1):
                if q[i][0] <= k:
                    out = q[i][1]
                    del q[: i + 1]
                    break
            self._next_due = min([d for d, _ in q]) if q else math.inf
        self.next_k = min(self._next_sample, self._next_due)
        return out


@kernel
def _imu_clean(
    noise: np.ndarray,
    i: int,
    lsb: np.ndarray,
    out: np.ndarray,
    j: int,
    truth: np.ndarray,
) -> None:
    """out[j] = quantize(truth + noise[i]), outside interference (noise row = bias + white)."""
    for a in range(6):
        out[j, a] = _quantize(truth[a] + noise[i, a], lsb[a])


@kernel
def _imu_effects(
    bias: np.ndarray,
    white: np.ndarray,
    i: int,
    lsb: np.ndarray,
    fx: np.ndarray,
    out: np.ndarray,
    j: int,
    truth: np.ndarray,
) -> None:
    """out[j] = quantize(truth + offset + bias + scale·white); stuck axes repeat out[j − 1].

    fx packs the effects per axis: offset fx[0:6], scale fx[6:12], stuck fx[12:18] (1.0 = stuck).
    """
    for a in range(6):
        if fx[12 + a] != 0.0:
            out[j, a] = out[j - 1, a]
        else:
            out[j, a] = _quantize(truth[a] + fx[a] + bias[i, a] + fx[6 + a] * white[i, a], lsb[a])


_IMU_ROWS = 512  # samples per IMU output block


class _Imu(_Sensor):
    """The 500 Hz path: each reading is computed by a kernel straight into a row of an output block.

    The message's accel_b and gyro_b are views of that row, which is written once and never again
    (a full block is replaced by a new one, not overwritten), so a delivered sample never changes.
    Row 0 of a block carries the last reading of the previous one: the value a stuck event repeats.
    """

    def __init__(
        self,
        plant: PlantReadings,
        cfg: ImuConfig,
        rate_hz: int,
        seed: int,
        timing: Timing,
        bias: Sequence[float] | None = None,
    ) -> None:
        super().__init__(plant, timing)
        self._noise = BiasedWhite(
            stream(seed, "sensor.imu"),
            white_sigma=[white_sigma(cfg.accel_noise_density, rate_hz)] * 3
            + [white_sigma(cfg.gyro_noise_density, rate_hz)] * 3,
            turn_on_sigma=[cfg.accel_turn_on_bias_sigma] * 3 + [cfg.gyro_turn_on_bias_sigma] * 3,
            rw_step=[random_walk_step(cfg.accel_bias_random_walk, rate_hz)] * 3
            + [random_walk_step(cfg.gyro_bias_random_walk, rate_hz)] * 3,
            bias_offset=bias,  # accel then gyro: a drawn constant bias on top of the turn-on bias
        )
        # quantization to the ADC LSB (an LSB of 0: not quantized)
        self._lsb = np.array([cfg.accel_lsb] * 3 + [cfg.gyro_lsb] * 3)
        self.rebind_truth()  # self._view: the true specific force and rates, (6,), if the plant offers a live view
        self._out = np.empty((_IMU_ROWS + 1, 6))
        self._j = 1  # the row the next reading goes to
        self._first_block = True

    def rebind_truth(self) -> None:
        """Take the plant's live (6,) view of the true specific force and rates, or None if it offers none
        (the readings are then built from its properties); again after a lockstep plant moved its data into a
        batch row."""
        view = getattr(self._plant, "imu_truth_view", None)
        self._view = view() if view is not None else None

    def _truth(self) -> np.ndarray:
        """The true specific force then rates, (6,): the plant's live view, or built from its properties."""
        view = self._view
        if view is not None:
            return view
        p = self._plant
        return np.concatenate((p.specific_force_b, p.gyro_b))

    def _next_block(self) -> None:
        """Start a new output block, carrying the last reading over to its row 0."""
        out = np.empty((_IMU_ROWS + 1, 6))
        out[0] = self._out[self._j - 1]
        self._out = out
        self._j = 1
        self._first_block = False

    def _clean(self, k: int) -> ImuSample:
        """The reading at sample tick k outside interference: truth + bias + white, quantized."""
        if self._j > _IMU_ROWS:
            self._next_block()
        j = self._j
        noise = self._noise
        i = noise.advance()  # first: it may draw a new block
        out = self._out
        view = self._view  # (`_truth` without its call, at 500 Hz)
        _imu_clean(noise.total, i, self._lsb, out, j, view if view is not None else self._truth())
        self._j = j + 1
        row = out[j]
        return ImuSample(k * self._dt, row[:3], row[3:])

    def _disturbed(self, k: int) -> tuple[ImuSample | None, int]:
        if self._j > _IMU_ROWS:
            self._next_block()
        j = self._j
        noise = self._noise
        i = noise.advance()
        fx = self._itf.effects(k, k * self._dt)
        if fx.dropped:
            return None, 0
        held = j > 1 or not self._first_block  # a reading to repeat exists
        packed = np.array(fx.offset + fx.scale + (fx.stuck if held else [False] * 6), dtype=np.float64)
        out = self._out
        _imu_effects(noise.bias, noise.white, i, self._lsb, packed, out, j, self._truth())
        self._j = j + 1
        row = out[j]
        return ImuSample(k * self._dt, row[:3], row[3:]), fx.extra_ticks


class _Mag(_Sensor):
    def __init__(self, plant: PlantReadings, cfg: MagConfig, rate_hz: int, seed: int, timing: Timing) -> None:
        super().__init__(plant, timing)
        self._noise = BiasedWhite(
            stream(seed, "sensor.mag"),
            white_sigma=[white_sigma(cfg.noise_density, rate_hz)] * 3,
            turn_on_sigma=[cfg.turn_on_bias_sigma] * 3,
            rw_step=[random_walk_step(cfg.bias_random_walk, rate_hz)] * 3,
        )

    def _clean(self, k: int) -> MagSample:
        noise = self._noise
        i = noise.advance()
        values = self._held = self._plant.mag_b + noise.total[i]  # a new array: truth + bias + white per axis
        return MagSample(k * self._dt, values)

    def _measure(self, t: float, fx: Effects) -> list[float]:
        noise = self._noise
        i = noise.advance()
        truth, bias, white = self._plant.mag_b.tolist(), noise.bias[i].tolist(), noise.white[i].tolist()
        return [x + o + b + s * w for x, o, b, s, w in zip(truth, fx.offset, bias, fx.scale, white, strict=True)]

    def _message(self, t: float, values: Sequence[float]) -> MagSample:
        return MagSample(t, np.asarray(values, dtype=np.float64))


class _Baro(_Sensor):
    """Height -> ISA pressure; white noise, drift and quantization in pressure; pressure -> height.

    The height is referenced so that the clean reading is the true world z: h = H_isa(p) − site
    altitude, which at t = 0 (drift 0) reads the start height.
    """

    def __init__(
        self, plant: PlantReadings, cfg: BaroConfig, rate_hz: int, seed: int, timing: Timing, bias_m: float = 0.0
    ) -> None:
        super().__init__(plant, timing)
        self._bias_m = bias_m  # a drawn constant height bias (uavctl.randomize), m
        self._site = cfg.site_altitude_m
        self._sigma = cfg.noise_pa
        self._ramp = cfg.drift_ramp_pa_s
        self._white = StandardNormals(stream(seed, "sensor.baro.white"), 1)
        self._drift = GaussMarkov(stream(seed, "sensor.baro.drift"), [cfg.drift_sigma_pa], cfg.drift_tau_s, rate_hz)
        self._lsb = cfg.lsb_pa

    def _height(self, z: float, w: float, t: float) -> float:
        """The height read at time t for true height z and white pressure noise w (Pa); advances the drift."""
        drift = self._drift.next()[0] + self._ramp * t
        return _baro_height(z, w, drift, self._site, self._lsb) + self._bias_m

    def _clean(self, k: int) -> BaroSample:
        t = k * self._dt
        h = self._height(self._plant.pos_w.item(2), self._white.next()[0] * self._sigma, t)
        self._held = [h]
        return BaroSample(t, h)

    def _measure(self, t: float, fx: Effects) -> list[float]:
        z = self._plant.pos_w.item(2) + fx.offset[0]
        w = self._white.next()[0] * self._sigma * fx.scale[0]
        return [self._height(z, w, t)]

    def _message(self, t: float, values: list[float]) -> BaroSample:
        return BaroSample(t, values[0])


class _Rtk(_Sensor):
    """The GNSS/RTK receiver: the true position plus the error of its fix state, from uavctl.gnss.

    The receiver model (uavctl/gnss/receiver.py) gives, per sample, the fix state (rtk_fixed,
    rtk_float, 3d, none) and the accuracy factor k from the C/N0 under the scenario's jammers and
    spoofers. The error is white noise of σ·k with an RTK fix; otherwise the standalone GNSS error (a
    Gauss–Markov process that runs all the time) scaled to the state's σ, plus white thermal noise of
    σ·√(k² − 1) (total σ·k); the velocity is the true one plus white noise of sAcc·k. While a spoofer
    holds the receiver, its drag-off offset and rate are added. The interference events compose:
    `rtk_fix_loss` caps the state (gnss: at 3d; none: no sample), noise factors scale the error,
    offsets add; the stated accuracy does not see them.
    """

    def __init__(
        self,
        plant: PlantReadings,
        cfg: RtkConfig,
        rate_hz: int,
        seed: int,
        timing: Timing,
        jammers: Sequence[JammerConfig] = (),
        spoofers: Sequence[SpooferConfig] = (),
    ) -> None:
        super().__init__(plant, timing)
        rx = cfg.receiver
        # the 1-sigma (horizontal per axis, vertical) of each fix state, before the C/N0 factor k
        self._sigma = {
            RTK_FIXED: (cfg.sigma_h_m, cfg.sigma_v_m),
            RTK_FLOAT: (rx.float_sigma_h_m, rx.float_sigma_v_m),
            FIX_3D: (cfg.gnss_sigma_h_m, cfg.gnss_sigma_v_m),
        }
        # the Gauss–Markov error's scale in each state without an RTK fix (its own σ is the 3D one)
        self._gm_ratio = {
            RTK_FLOAT: (rx.float_sigma_h_m / cfg.gnss_sigma_h_m, rx.float_sigma_v_m / cfg.gnss_sigma_v_m),
            FIX_3D: (1.0, 1.0),
        }
        self._sacc = rx.sacc_mps
        self._white = StandardNormals(stream(seed, "sensor.rtk.white"), 3)
        self._gnss = GaussMarkov(
            stream(seed, "sensor.rtk.gnss"),
            [cfg.gnss_sigma_h_m, cfg.gnss_sigma_h_m, cfg.gnss_sigma_v_m],
            cfg.gnss_tau_s,
            rate_hz,
            start="stationary",
        )
        self._vel_white = StandardNormals(stream(seed, "sensor.rtk.vel"), 3)
        self.receiver = Receiver(
            rx, jammers, spoofers, StandardNormals(stream(seed, "sensor.rtk.cn0"), 1), 1.0 / rate_hz
        )
        self.solution: Solution | None = None  # the newest receiver solution (its truths go to the log)
        self._extra: tuple = ()  # (fix, sigma_h, sigma_v, vel, status) of the sample being built
        self._has_vel = hasattr(plant, "vel_w")  # test doubles without a velocity read as at rest

    def _solve(self, t: float, fx: Effects | None) -> list[float] | None:
        """The position of the sample at t under the effects fx (None: clean); sets `_extra`."""
        pos = self._plant.pos_w.tolist()
        w = self._white.next()
        gnss = self._gnss.next()  # the standalone GNSS error runs all the time
        if fx is not None and fx.fix == "none":
            return None
        cap = FIX_3D if fx is not None and fx.fix == "gnss" else RTK_FIXED
        sol = self.solution = self.receiver.solve(t, (pos[0], pos[1], pos[2]), cap)
        vel = self._plant.vel_w.tolist() if self._has_vel else [0.0, 0.0, 0.0]
        vw = self._vel_white.next()
        state, k = sol.state, sol.k
        if state == NONE:
            status = GnssStatus("none", sol.cn0_dbhz, sol.agc_db, 0, math.inf)
            self._extra = ("none", math.inf, math.inf, None, status)
            return [math.nan, math.nan, math.nan]
        sh, sv = self._sigma[state]
        sh, sv = sh * k, sv * k
        if state == RTK_FIXED:
            err = [sh * w[0], sh * w[1], sv * w[2]]
        else:
            # the slow error (orbits, atmosphere, multipath) does not depend on C/N0; the thermal noise
            # that a lower C/N0 adds is white: σ_state·√(k² − 1) on top, so the total is σ_state·k
            rh, rv = self._gm_ratio[state]
            th = math.sqrt(k * k - 1.0) if k > 1.0 else 0.0
            bh, bv = self._sigma[state]
            err = [rh * gnss[0] + bh * th * w[0], rh * gnss[1] + bh * th * w[1], rv * gnss[2] + bv * th * w[2]]
        sacc = self._sacc * k
        off, rate = sol.offset, sol.rate
        v = np.array([vel[i] + rate[i] + sacc * vw[i] for i in range(3)])
        status = GnssStatus(FIX_NAMES[state], sol.cn0_dbhz, sol.agc_db, sol.n_sats, sacc)
        self._extra = ("rtk_fixed" if state == RTK_FIXED else "gnss", sh, sv, v, status)
        if fx is None:
            return [pos[i] + off[i] + err[i] for i in range(3)]
        return [pos[i] + off[i] + fx.offset[i] + fx.scale[i] * err[i] for i in range(3)]

    def _clean(self, k: int) -> GnssSample:
        t = k * self._dt
        values = self._held = self._solve(t, None)
        return self._message(t, values)

    def _measure(self, t: float, fx: Effects) -> list[float] | None:
        return self._solve(t, fx)

    def _message(self, t: float, values: list[float]) -> GnssSample:
        fix, sigma_h, sigma_v, vel, status = self._extra
        return GnssSample(t, np.array(values), fix, sigma_h, sigma_v, vel, status)


class _Ultrasonic(_Sensor):
    """Range along body −z with σ = sigma_m + sigma_rel·range; no echo or out of window gives nothing."""

    def __init__(self, plant: PlantReadings, cfg: UltrasonicConfig, seed: int, timing: Timing) -> None:
        super().__init__(plant, timing)
        self._sigma, self._rel = cfg.sigma_m, cfg.sigma_rel
        self._min, self._max = cfg.min_m, cfg.max_m
        self._white = StandardNormals(stream(seed, "sensor.ultrasonic"), 1)

    def _clean(self, k: int) -> RangeSample | None:
        r = self._plant.range_m
        w = self._white.next()[0]
        if r < 0.0:  # MuJoCo's rangefinder: -1 = no echo
            return None
        self._held = values = [r + (self._sigma + self._rel * r) * w]
        return self._message(k * self._dt, values)

    def _measure(self, t: float, fx: Effects) -> list[float] | None:
        r = self._plant.range_m
        w = self._white.next()[0]
        if r < 0.0:
            return None
        r += fx.offset[0]
        w *= fx.scale[0]
        return [r + (self._sigma + self._rel * r) * w]

    def _message(self, t: float, values: list[float]) -> RangeSample | None:
        r = values[0]
        if not self._min <= r <= self._max:
            return None
        return RangeSample(t, r)


_EMPTY = Measurements()


class SensorSuite:
    """All sensors of the vehicle; `poll(k)` at physics tick k returns the samples delivered then.

    The loop may call `poll` every tick, or only when k % tick_divisor == 0 (tick_divisor is the gcd
    of every sample period and latency in ticks, so no sample or delivery falls in between).
    """

    def __init__(
        self,
        plant: PlantReadings,
        config: SensorsConfig,
        rates: RatesConfig,
        events: Sequence[InterferenceEvent],
        seed: int,
        jammers: Sequence[JammerConfig] = (),
        spoofers: Sequence[SpooferConfig] = (),
        physical: PhysicalDraw | None = None,
    ) -> None:
        hz = int(plant.physics_hz)
        if rates.physics != hz:
            raise ValueError(
                f"rates_hz.physics: {rates.physics} Hz, but the model timestep gives {hz} Hz (allowed: {hz})"
            )
        self._events = list(events)
        itf = split_by_stream(self._events, seed, hz)
        dt = 1.0 / hz

        def timing(name: str, rate_name: str, latency_s: float) -> Timing:
            latency = whole_ticks(latency_s, hz, f"sensors.{name}.latency_s")
            return Timing(rates.period_ticks(rate_name), latency, itf[name], dt)

        c = config
        p = physical  # drawn constant biases, when the scenario randomizes (uavctl/randomize.py)
        imu_bias = None if p is None else p.accel_bias_mps2 + p.gyro_bias_rads
        self._imu = _Imu(plant, c.imu, rates.imu, seed, timing("imu", "imu", c.imu.latency_s), imu_bias)
        self._mag = _Mag(plant, c.mag, rates.mag, seed, timing("mag", "mag", c.mag.latency_s))
        baro_bias = 0.0 if p is None else p.baro_bias_m
        self._baro = _Baro(plant, c.baro, rates.baro, seed, timing("baro", "baro", c.baro.latency_s), baro_bias)
        self._rtk = _Rtk(
            plant, c.rtk, rates.gnss, seed, timing("rtk", "gnss", c.rtk.latency_s), jammers, spoofers
        )
        self._range = _Ultrasonic(
            plant,
            c.ultrasonic,
            seed,
            timing("ultrasonic", "ultrasonic", c.ultrasonic.latency_s),
        )
        sensors = (self._imu, self._mag, self._baro, self._rtk, self._range)
        self._sensors = sensors
        self._slow_next_k = 0  # min of next_k over the sensors other than the IMU
        ticks = [s.period for s in sensors] + [s.latency for s in sensors]
        ticks += [d for s in itf.values() for d in s.delay_ticks]
        self.tick_divisor = math.gcd(*ticks)

    def poll(self, k: int) -> Measurements:
        """The samples delivered at physics tick k (None where nothing is due or the sample is lost)."""
        s_imu, s_mag, s_baro, s_rtk, s_range = self._sensors
        imu = s_imu.poll(k) if k >= s_imu.next_k else None
        if k < self._slow_next_k:  # the common tick: none of the slower sensors has anything to do
            return _EMPTY if imu is None else Measurements(imu)
        mag = s_mag.poll(k) if k >= s_mag.next_k else None
        baro = s_baro.poll(k) if k >= s_baro.next_k else None
        gnss = s_rtk.poll(k) if k >= s_rtk.next_k else None
        rng = s_range.poll(k) if k >= s_range.next_k else None
        self._slow_next_k = min(s_mag.next_k, s_baro.next_k, s_rtk.next_k, s_range.next_k)
        if imu is None and mag is None and baro is None and gnss is None and rng is None:
            return _EMPTY
        return Measurements(imu, mag, baro, gnss, rng)  # type: ignore[arg-type]

    def rebind_truth(self) -> None:
        """Read the plant's live views again (after a lockstep plant moved its data into a batch row)."""
        self._imu.rebind_truth()

    def log_link(self, row: list) -> None:
        """The log's GNSS link truths (flightlog: gnss_js, gnss_ssr, gnss_spoofed) of the newest solution."""
        sol = self._rtk.solution
        if sol is not None:
            row[COL.gnss_js] = sol.js_db
            row[COL.gnss_ssr] = sol.ssr_db
            row[COL.gnss_spoofed] = float(sol.spoofed)

    def windows(self) -> list[tuple[str, str, float, float]]:
        """(kind, target, start_s, end_s) of every interference event, for the flight log."""
        return event_windows(self._events)
