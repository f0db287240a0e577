"""Fair tuning of the attitude controllers, and sensible height and cruise gains.

Attitude: the cascade PID, Han's ADRC and Gao's linear ADRC are tuned for one nominal objective on
an undisturbed 5° pitch step: the same 10-90% rise time (RISE_TARGET_S) and, at that rise time, the
smallest ITAE over 2 s. Each controller has one "speed" gain, solved by root finding so the rise
time is met exactly, and a few "shape" gains over which the ITAE is minimized (Nelder-Mead in log
space, within bounds). The step response comes from a `Simulator`, `simulate(kind, gains) ->
(t, theta)`; the one here is a single rigid axis I·θ̈ = τ with a 0.03 s first-order motor lag, the
controller at 500 Hz with a zero-order hold, physics at 1 kHz and a 2 ms measurement delay, no noise.
Another simulator (the MuJoCo flight loop) can be passed to `tune_attitude` instead.

Height (1 m step) and cruise (5 m step) gains are tuned on point-mass models for small ITAE with at
most 2% overshoot; the height objective includes a 10% mass error, so the integrators must remove
the steady-state error. The results go to uavctl/control/tuned_gains.yaml with the objective and the
numbers achieved.

Run from the repository root: `.venv/bin/python -m tools.tune` (about a few minutes on one core).
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy import optimize

from uavctl.config import Strict
from uavctl.control.adrc import eso_betas_for_bandwidth
from uavctl.control.attitude import make_attitude_controller
from uavctl.control.gains import (
    TUNED_GAINS_FILE,
    AdrcAxisGains,
    AdrcGains,
    HeightGains,
    LinearAdrcAxisGains,
    LinearAdrcGains,
    PidAttitudeGains,
    PidGains,
    PositionGains,
)
from uavctl.control.height import HeightController
from uavctl.control.position import PositionController
from uavctl.messages import AltitudeEstimate, AttitudeEstimate, HorizontalEstimate

Simulator = Callable[[str, Strict], tuple[np.ndarray, np.ndarray]]

STEP_RAD = math.radians(5.0)
RISE_TARGET_S = 0.20
ITAE_WINDOW_S = 2.0
INERTIA_B = np.array([0.025, 0.025, 0.045])  # kg·m², nominal F450-class values (DESIGN section 5)
MASS_KG = 1.5
G = 9.81
OVERSHOOT_MAX = 0.02
OUT_PATH = Path(__file__).resolve().parents[1] / "uavctl" / "control" / TUNED_GAINS_FILE


@dataclass(frozen=True)
class StepMetrics:
    """Step-response numbers: 10-90% rise time (s), overshoot (fraction of the step), ITAE (rad·s²
    or m·s²), 2% settling time (s) and the final error (fraction of the step)."""

    rise_s: float
    overshoot: float
    itae: float
    settle_s: float
    final_error: float


def step_metrics(t: np.ndarray, y: np.ndarray, step: float, t_window: float) -> StepMetrics:
    """Metrics of a response y(t) to a step of size `step` at t = 0 from y = 0."""
    yn = y / step
    rise = math.inf
    above10 = np.nonzero(yn >= 0.1)[0]
    above90 = np.nonzero(yn >= 0.9)[0]
    if above10.size and above90.size:
        rise = _crossing(t, yn, above90[0], 0.9) - _crossing(t, yn, above10[0], 0.1)
    w = t <= t_window
    err = np.abs(step - y[w])
    itae = float(np.trapezoid(t[w] * err, t[w]))
    outside = np.nonzero(np.abs(1.0 - yn) > 0.02)[0]
    settle = float(t[outside[-1] + 1]) if outside.size and outside[-1] + 1 < t.size else 0.0
    if outside.size and outside[-1] + 1 >= t.size:
        settle = math.inf
    return StepMetrics(rise, max(0.0, float(yn.max()) - 1.0), itae, settle, float(abs(1.0 - yn[-1])))


def _crossing(t: np.ndarray, yn: np.ndarray, k: int, level: float) -> float:
    """Time the normalized response crosses `level` between samples k−1 and k (linear interpolation)."""
    if k == 0:
        return float(t[0])
    y0, y1 = yn[k - 1], yn[k]
    return float(t[k - 1] + (t[k] - t[k - 1]) * (level - y0) / (y1 - y0))


@dataclass(frozen=True)
class AxisRun:
    """One single-axis run: time (s), angle (rad) and commanded torque (N·m) at the physics rate."""

    t: np.ndarray
    theta: np.ndarray
    torque: np.ndarray


def run_axis(
    kind: str,
    gains: Strict,
    *,
    axis: int = 1,
    step_rad: float = STEP_RAD,
    duration_s: float = ITAE_WINDOW_S,
    inertia_b: np.ndarray = INERTIA_B,
    physics_hz: int = 1000,
    control_hz: int = 500,
    delay_s: float = 0.002,
    motor_tau_s: float = 0.03,
    angle_noise_rad: float = 0.0,
    rate_noise_rps: float = 0.0,
    seed: int = 0,
) -> AxisRun:
    """Step response of one rigid axis I·θ̈ = τ under the attitude controller `kind`.

    The torque passes a first-order lag (the rotors' τ, exact for a held input); the controller
    sees the angle and rate `delay_s` old, plus white noise if asked, and its torque is held
    between its updates.
    """
    ctrl = make_attitude_controller(kind, gains, 1.0 / control_hz, inertia_b)
    rng = np.random.default_rng(seed)
    dt_s = 1.0 / physics_hz
    every = physics_hz // control_hz
    delay = round(delay_s * physics_hz)
    inertia = float(inertia_b[axis])
    lag = 1.0 - math.exp(-dt_s / motor_tau_s)
    n = round(duration_s * physics_hz) + 1
    theta = np.zeros(n)
    torque = np.zeros(n)
    th = om = tau = tau_cmd = 0.0
    past: deque[tuple[float, float]] = deque([(0.0, 0.0)] * (delay + 1), maxlen=delay + 1)
    sp = np.zeros(3)
    sp[axis] = step_rad
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    for k in range(n):
        theta[k] = th
        past.append((th, om))
        if k % every == 0:
            th_m, om_m = past[0]
            euler = np.zeros(3)
            omega = np.zeros(3)
            euler[axis] = th_m + angle_noise_rad * rng.standard_normal()
            omega[axis] = om_m + rate_noise_rps * rng.standard_normal()
            att = AttitudeEstimate(k * dt_s, quat, euler, omega, 0.0, "truth")
            tau_cmd = float(ctrl.update(sp, att)[axis])
        torque[k] = tau_cmd
        tau += lag * (tau_cmd - tau)
        acc = tau / inertia
        th += om * dt_s + 0.5 * acc * dt_s * dt_s
        om += acc * dt_s
    return AxisRun(np.arange(n) * dt_s, theta, torque)


def simulate_axis(kind: str, gains: Strict) -> tuple[np.ndarray, np.ndarray]:
    """The nominal `Simulator`: the undisturbed 5° pitch step of `run_axis`, over 2 s."""
    r = run_axis(kind, gains)
    return r.t, r.theta


def simulate_axis_perturbed(kind: str, gains: Strict) -> tuple[np.ndarray, np.ndarray]:
    """The robustness case, over 3 s: inertia +25%, motor lag ×1.5 (0.045 s) and a 4 ms delay that
    the controller does not know of."""
    r = run_axis(kind, gains, duration_s=3.0, inertia_b=1.25 * INERTIA_B, motor_tau_s=0.045, delay_s=0.004)
    return r.t, r.theta


ANGLE_NOISE_RAD = 0.5e-3  # attitude-estimate noise, 1σ per sample
RATE_NOISE_RPS = 5.4e-3  # gyro white noise at 500 Hz (DESIGN section 5: 3.4e-4 rad/s/√Hz)


def torque_jitter(kind: str, gains: Strict) -> float:
    """Standard deviation (N·m) of the torque command while holding the step (t >= 1 s) when the
    controller sees white angle and rate noise: how much sensor noise the gains pass to the rotors."""
    r = run_axis(kind, gains, angle_noise_rad=ANGLE_NOISE_RAD, rate_noise_rps=RATE_NOISE_RPS, seed=1)
    return float(r.torque[r.t >= 1.0].std())


ROBUST_OVERSHOOT_MAX = 0.10
TORQUE_JITTER_MAX_NM = 0.05  # ≈ 0.11 N of rotor-thrust noise on a 0.225 m arm, 3% of hover thrust


def settled(t: np.ndarray, m: StepMetrics) -> bool:
    """Whether the response stayed within 2% of the step for the last quarter of the run (at least):
    a slowly growing oscillation can sit inside the band at the very end by chance."""
    return m.settle_s <= 0.75 * float(t[-1])


@dataclass(frozen=True)
class Guards:
    """The constraints every attitude tuning must meet, the same for all controllers.

    sim: the nominal simulator (the objective). robust: simulators of a mismatched plant whose
    responses must settle with at most ROBUST_OVERSHOOT_MAX overshoot. jitter: torque noise under
    sensor noise, at most TORQUE_JITTER_MAX_NM. Without the last two the nominal ITAE rewards gains
    that live on the edge of stability or chatter between the torque limits (Han's ADRC does both).
    """

    sim: Simulator = simulate_axis
    robust: tuple[Simulator, ...] = (simulate_axis_perturbed,)
    jitter: Callable[[str, Strict], float] = torque_jitter

    def violation(self, kind: str, gains: Strict) -> tuple[float, StepMetrics, dict]:
        """(total constraint violation, nominal metrics, guard numbers); violation 0 means feasible."""
        t, y = self.sim(kind, gains)
        m = step_metrics(t, y, STEP_RAD, ITAE_WINDOW_S)
        v = 0.0 if settled(t, m) else 1.0
        robust = []
        for rs in self.robust:
            tr, yr = rs(kind, gains)
            mr = step_metrics(tr, yr, STEP_RAD, ITAE_WINDOW_S)
            robust.append(mr)
            v += (0.0 if settled(tr, mr) else 1.0) + max(0.0, mr.overshoot - ROBUST_OVERSHOOT_MAX)
        jit = self.jitter(kind, gains)
        v += max(0.0, jit / TORQUE_JITTER_MAX_NM - 1.0)
        return v, m, {"robust": robust, "torque_jitter_nm": jit}


@dataclass(frozen=True)
class Family:
    """A controller's tuning parametrization: gains(speed, shape), the speed bracket, the shape starts
    (one search from each) and bounds, in the units of the gains (the search runs on logarithms)."""

    kind: str
    build: Callable[[float, Sequence[float]], Strict]
    speed_bounds: tuple[float, float]
    shape_starts: tuple[tuple[float, ...], ...]
    shape_bounds: tuple[tuple[float, float], ...]
    shape_names: tuple[str, ...]
    speed_name: str


PX4_RATE_KI_OVER_KP = 0.2 / 0.15  # 1/s, PX4's MC_PITCHRATE_I / MC_PITCHRATE_P defaults
RATE_D_CUTOFF_HZ = 30.0  # PX4's IMU_DGYRO_CUTOFF default
ESO_DELTA = 0.01  # rad, linear zone of the nonlinear ESO's fal
LADRC_OMEGA_O_MAX = 250.0  # rad/s, the discrete linear ESO's limit 0.5/h at 500 Hz


def _pid(speed: float, shape: Sequence[float]) -> PidAttitudeGains:
    kp, kd = shape
    base = PidAttitudeGains()
    rate = PidGains(kp=kp, ki=kp * PX4_RATE_KI_OVER_KP, kd=kd, d_cutoff_hz=RATE_D_CUTOFF_HZ, i_limit=10.0)
    return base.model_copy(update={"angle_p_rp": speed, "rate_rp": rate})


def _ladrc(speed: float, shape: Sequence[float]) -> LinearAdrcGains:
    (ratio,) = shape
    omega_o = min(ratio * speed, LADRC_OMEGA_O_MAX)
    return LinearAdrcGains(axis=LinearAdrcAxisGains(omega_c=speed, omega_o=omega_o))


def adrc_family(eso_omega_o: float) -> Family:
    """Han's ADRC with its ESO's linear zone at the bandwidth eso_omega_o (rad/s); tuned: r0 (speed),
    k1, k2, α1, α2 (shape)."""

    def build(speed: float, shape: Sequence[float]) -> AdrcGains:
        return _adrc(speed, (*shape, eso_omega_o))

    starts = ((100.0, 20.0, 0.75, 0.75), (100.0, 20.0, 1.0, 1.0))
    return Family("adrc", build, (0.05, 1e4), starts,
                  ((1.0, 1e4), (0.5, 1e3), (0.3, 1.5), (0.3, 1.5)), ("k1", "k2", "alpha1", "alpha2"), "r0")


def _adrc(speed: float, shape: Sequence[float]) -> AdrcGains:
    k1, k2, alpha1, alpha2, omega_o = shape
    b1, b2, b3 = eso_betas_for_bandwidth(omega_o, ESO_DELTA)
    axis = AdrcAxisGains(r0=speed, k1=k1, k2=k2, alpha1=alpha1, alpha2=alpha2, eso_delta=ESO_DELTA,
                         beta01=b1, beta02=b2, beta03=b3)
    return AdrcGains(axis=axis)


FAMILIES = {
    "pid": Family("pid", _pid, (0.5, 100.0), ((40.0, 0.5),), ((2.0, 400.0), (1e-3, 20.0)),
                  ("rate_rp.kp", "rate_rp.kd"), "angle_p_rp"),
    # Gao's one-knob tuning: ωc from the rise time. The nominal ITAE hardly depends on ωo (the
    # observer starts at rest on a resting plant), so ωo/ωc is not minimized over but set as high
    # as the noise guard allows (in [2, 10]): the fastest observer rejects disturbances best.
    "ladrc": Family("ladrc", _ladrc, (1.0, 50.0), ((5.0,),), ((2.0, 10.0),), ("omega_o/omega_c",), "omega_c"),
}


def _rise(sim: Simulator, fam: Family, speed: float, shape: Sequence[float]) -> float:
    t, y = sim(fam.kind, fam.build(speed, shape))
    return step_metrics(t, y, STEP_RAD, ITAE_WINDOW_S).rise_s


def solve_speed(sim: Simulator, fam: Family, shape: Sequence[float], target_s: float) -> float | None:
    """The speed gain giving the target rise time (log-space root finding), or None if out of reach."""
    lo, hi = math.log(fam.speed_bounds[0]), math.log(fam.speed_bounds[1])

    def f(ls: float) -> float:
        r = _rise(sim, fam, math.exp(ls), shape)
        return (r if math.isfinite(r) else 10.0) - target_s

    if f(lo) < 0.0 or f(hi) > 0.0:
        return None
    return math.exp(optimize.brentq(f, lo, hi, xtol=1e-5, rtol=1e-8))


def tune_attitude(
    kind: str, guards: Guards = Guards(), target_s: float = RISE_TARGET_S, family: Family | None = None
) -> dict:
    """Tune `kind` for the rise time `target_s` and, subject to the guards, minimum nominal ITAE.

    For every candidate shape the speed gain is solved so that the rise time is met exactly; the
    shape minimizing the ITAE among the feasible ones is found by Nelder-Mead (an infeasible shape
    costs 1 + its violation, far above any feasible ITAE, so the search is pushed back).
    """
    fam = family or FAMILIES[kind]
    cache: dict[tuple[float, ...], float] = {}
    calls = [0]

    def evaluate(shape: tuple[float, ...]) -> tuple[float, float]:
        """(violation, ITAE) of a shape at its solved speed."""
        calls[0] += 1
        speed = solve_speed(guards.sim, fam, shape, target_s)
        if speed is None:
            return 10.0, math.inf
        v, m, _ = guards.violation(kind, fam.build(speed, shape))
        return v, m.itae

    def cost(x: np.ndarray) -> float:
        shape = tuple(float(c) for c in np.exp(x))
        if shape not in cache:
            v, itae = evaluate(shape)
            cache[shape] = itae if v == 0.0 else 1.0 + v
        return cache[shape]

    if kind == "ladrc":
        shape = _ladrc_ratio(fam, evaluate)
    else:
        bounds = [(math.log(a), math.log(b)) for a, b in fam.shape_bounds]
        opts = {"xatol": 1e-3, "fatol": 1e-7, "maxfev": 60 * len(fam.shape_bounds)}
        runs = [optimize.minimize(cost, np.log(x0), method="Nelder-Mead", bounds=bounds, options=opts)
                for x0 in fam.shape_starts]
        shape = tuple(float(c) for c in np.exp(min(runs, key=lambda r: r.fun).x))
    speed = solve_speed(guards.sim, fam, shape, target_s)
    if speed is None:
        raise RuntimeError(f"{kind}: the rise-time target {target_s} s is out of reach")
    gains = fam.build(speed, shape)
    v, m, guard = guards.violation(kind, gains)
    if v > 0.0:
        raise RuntimeError(f"{kind}: no tuning meets the guards (violation {v:.3g})")
    return {
        "gains": gains,
        "tuned": {fam.speed_name: speed, **dict(zip(fam.shape_names, shape, strict=True))},
        "metrics": m,
        "guards": guard,
        "evaluations": calls[0],
    }


def _ladrc_ratio(fam: Family, evaluate: Callable[[tuple[float, ...]], tuple[float, float]]) -> tuple[float]:
    """The largest ωo/ωc in the bounds whose tuning meets the guards (bisection in log space)."""
    lo, hi = (math.log(b) for b in fam.shape_bounds[0])
    if evaluate((math.exp(hi),))[0] == 0.0:
        return (math.exp(hi),)
    if evaluate((math.exp(lo),))[0] > 0.0:
        raise RuntimeError("ladrc: even the slowest observer fails the guards")
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if evaluate((math.exp(mid),))[0] == 0.0 else (lo, mid)
    return (math.exp(lo),)


def simulate_height(
    gains: HeightGains,
    *,
    step_m: float = 1.0,
    duration_s: float = 6.0,
    mass_kg: float = MASS_KG,
    model_mass_kg: float = MASS_KG,
    physics_hz: int = 1000,
    control_hz: int = 100,
    motor_tau_s: float = 0.03,
) -> tuple[np.ndarray, np.ndarray]:
    """Height response (relative to the start) of a point mass m·z̈ = T − m·g, hovering at t = 0,
    to a step of step_m; the controller assumes model_mass_kg and sees the true z, vz, az."""
    ctrl = HeightController(gains, 1.0 / control_hz, model_mass_kg, G)
    dt_s = 1.0 / physics_hz
    every = physics_hz // control_hz
    lag = 1.0 - math.exp(-dt_s / motor_tau_s)
    n = round(duration_s * physics_hz) + 1
    z_out = np.zeros(n)
    z = vz = az = 0.0
    thrust = thrust_cmd = mass_kg * G
    for k in range(n):
        z_out[k] = z
        if k % every == 0:
            est = AltitudeEstimate(k * dt_s, z, vz, az, 0.0, 0.0, "rtk")
            thrust_cmd = ctrl.update(step_m, est, 0.0, 0.0)
        thrust += lag * (thrust_cmd - thrust)
        az = thrust / mass_kg - G
        z += vz * dt_s + 0.5 * az * dt_s * dt_s
        vz += az * dt_s
    return np.arange(n) * dt_s, z_out


def _height_gains(x: Sequence[float]) -> HeightGains:
    pos_p, vel_p, vel_i, acc_i = x
    return HeightGains(
        pos=PidGains(kp=pos_p),
        vel=PidGains(kp=vel_p, ki=vel_i, i_limit=3.0),
        acc=PidGains(kp=0.5, ki=acc_i, i_limit=3.0),
    )


def _penalized(t: np.ndarray, y: np.ndarray, step: float, window: float) -> tuple[float, StepMetrics]:
    m = step_metrics(t, y, step, window)
    if not math.isfinite(m.settle_s):
        return 1e3, m
    return m.itae * (1.0 + 100.0 * max(0.0, m.overshoot - OVERSHOOT_MAX)), m


def tune_height() -> dict:
    """Height gains: minimum ITAE over 6 s, nominal plus a 10% heavier vehicle, <= 2% overshoot."""

    def cost(x: np.ndarray) -> float:
        g = _height_gains(np.exp(x))
        total = 0.0
        for mass in (MASS_KG, 1.1 * MASS_KG):
            total += _penalized(*simulate_height(g, mass_kg=mass), 1.0, 6.0)[0]
        return total

    start = np.log([1.2, 3.0, 1.0, 2.0])
    bounds = [(math.log(0.2), math.log(5.0)), (math.log(0.5), math.log(15.0)),
              (math.log(0.05), math.log(10.0)), (math.log(0.1), math.log(20.0))]
    res = optimize.minimize(cost, start, method="Nelder-Mead", bounds=bounds,
                            options={"xatol": 1e-3, "fatol": 1e-6, "maxfev": 250})
    gains = _height_gains(np.exp(res.x))
    nominal = step_metrics(*simulate_height(gains), 1.0, 6.0)
    heavy = step_metrics(*simulate_height(gains, mass_kg=1.1 * MASS_KG), 1.0, 6.0)
    return {"gains": gains, "metrics": nominal, "metrics_mass_plus_10pct": heavy, "evaluations": res.nfev}


def simulate_position(
    gains: PositionGains,
    *,
    step_m: float = 5.0,
    duration_s: float = 10.0,
    yaw_rad: float = 0.0,
    physics_hz: int = 1000,
    control_hz: int = 50,
    attitude_tau_s: float = 0.09,
) -> tuple[np.ndarray, np.ndarray]:
    """Distance flown toward a waypoint step_m ahead (along the yaw heading) by a point mass whose
    roll and pitch follow their setpoints with a first-order lag (the attitude loop, ~0.2 s rise) and
    whose thrust holds the height: ẍ, ÿ from eq. 9 (corrected) with T = m·g/(cosφ·cosθ)."""
    ctrl = PositionController(gains, 1.0 / control_hz, G)
    dt_s = 1.0 / physics_hz
    every = physics_hz // control_hz
    lag = 1.0 - math.exp(-dt_s / attitude_tau_s)
    n = round(duration_s * physics_hz) + 1
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    target = (step_m * cy, step_m * sy)
    out = np.zeros(n)
    x = y = vx = vy = roll = pitch = roll_sp = pitch_sp = 0.0
    for k in range(n):
        out[k] = x * cy + y * sy
        if k % every == 0:
            est = HorizontalEstimate(k * dt_s, np.array([x, y]), np.array([vx, vy]), 0.0)
            roll_sp, pitch_sp = ctrl.update(target, est, yaw_rad)
        roll += lag * (roll_sp - roll)
        pitch += lag * (pitch_sp - pitch)
        t_over_m = G / (math.cos(roll) * math.cos(pitch))
        sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
        ax = (cy * sp * cr + sy * sr) * t_over_m
        ay = (sy * sp * cr - cy * sr) * t_over_m
        x += vx * dt_s + 0.5 * ax * dt_s * dt_s
        y += vy * dt_s + 0.5 * ay * dt_s * dt_s
        vx += ax * dt_s
        vy += ay * dt_s
    return np.arange(n) * dt_s, out


def _position_gains(x: Sequence[float]) -> PositionGains:
    pos_p, vel_p, vel_i = x
    return PositionGains(pos_p=pos_p, vel_p=vel_p, vel_i=vel_i)


def tune_position() -> dict:
    """Cruise gains: minimum ITAE of a 5 m step over 10 s with <= 2% overshoot."""

    def cost(x: np.ndarray) -> float:
        return _penalized(*simulate_position(_position_gains(np.exp(x))), 5.0, 10.0)[0]

    start = np.log([1.0, 2.0, 0.4])
    bounds = [(math.log(0.2), math.log(5.0)), (math.log(0.5), math.log(10.0)), (math.log(0.01), math.log(5.0))]
    res = optimize.minimize(cost, start, method="Nelder-Mead", bounds=bounds,
                            options={"xatol": 1e-3, "fatol": 1e-6, "maxfev": 200})
    gains = _position_gains(np.exp(res.x))
    return {"gains": gains, "metrics": step_metrics(*simulate_position(gains), 5.0, 10.0),
            "evaluations": res.nfev}


def _metrics_dict(m: StepMetrics, unit: str) -> dict:
    return {
        "rise_time_s": round(m.rise_s, 5),
        "overshoot_pct": round(100.0 * m.overshoot, 4),
        f"itae_{unit}_s2": float(f"{m.itae:.6g}"),
        "settling_2pct_s": round(m.settle_s, 4),
        "final_error_pct": round(100.0 * m.final_error, 5),
    }


def _gains_dict(g: Strict) -> dict:
    """The gains as YAML data, floats rounded to 6 significant digits."""

    def r(v: object) -> object:
        if isinstance(v, float):
            return float(f"{v:.6g}")
        if isinstance(v, dict):
            return {k: r(x) for k, x in v.items()}
        return v

    return r(g.model_dump(exclude_none=True))


def write_yaml(results: dict[str, dict], path: Path = OUT_PATH) -> None:
    """Write the tuned gains with their objectives and achieved numbers (temp file, then rename)."""
    today = dt.date.today().isoformat()
    attitude_objective = (
        f"undisturbed {math.degrees(STEP_RAD):.0f} deg pitch step; 10-90% rise time {RISE_TARGET_S} s "
        f"(solved exactly), minimum ITAE over {ITAE_WINDOW_S} s"
    )
    attitude_sim = ("single rigid axis I*theta'' = tau, Iyy = 0.025 kg m^2, motor lag 0.03 s, control 500 Hz "
                    "(zero-order hold), physics 1 kHz, 2 ms measurement delay, no noise")
    doc: dict[str, dict] = {}
    for kind, res in results.items():
        if kind in FAMILIES:
            doc[kind] = {"date": today, "objective": attitude_objective, "simulator": attitude_sim,
                         "tuned": {k: float(f"{v:.6g}") for k, v in res["tuned"].items()},
                         "achieved": _metrics_dict(res["metrics"], "rad"),
                         "evaluations": res["evaluations"], "gains": _gains_dict(res["gains"])}
    if "height" in results:
        res = results["height"]
        doc["height"] = {
            "date": today,
            "objective": "1 m height step; minimum ITAE over 6 s summed over nominal mass and +10% mass "
                         "(the integrators must remove the hover-thrust error), overshoot <= 2%",
            "simulator": "point mass m*z'' = T - m*g, m = 1.5 kg, motor lag 0.03 s, control 100 Hz, "
                         "physics 1 kHz, exact z, vz, az",
            "achieved": _metrics_dict(res["metrics"], "m"),
            "achieved_mass_plus_10pct": _metrics_dict(res["metrics_mass_plus_10pct"], "m"),
            "evaluations": res["evaluations"],
            "gains": _gains_dict(res["gains"]),
        }
    if "position" in results:
        res = results["position"]
        doc["position"] = {
            "date": today,
            "objective": "5 m waypoint step; minimum ITAE over 10 s, overshoot <= 2%",
            "simulator": "point mass, thrust holding height, roll/pitch following setpoints with a "
                         "0.09 s first-order lag, control 50 Hz, physics 1 kHz",
            "achieved": _metrics_dict(res["metrics"], "m"),
            "evaluations": res["evaluations"],
            "gains": _gains_dict(res["gains"]),
        }
    header = ("# Written by tools/tune.py (python -m tools.tune); read by uavctl.control.gains.load_tuned_gains.\n"
              "# Each block: the objective it was tuned for, the simulator, the numbers achieved, the gains.\n")
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(header + yaml.safe_dump(doc, sort_keys=False, width=110), encoding="utf-8")
    tmp.replace(path)


def main(argv: Sequence[str] | None = None) -> None:
    """Tune everything (or the named parts) and write tuned_gains.yaml."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("parts", nargs="*", default=["pid", "adrc", "ladrc", "height", "position"])
    args = parser.parse_args(argv)
    results: dict[str, dict] = {}
    for part in args.parts:
        if part in FAMILIES:
            results[part] = tune_attitude(part)
        elif part == "height":
            results[part] = tune_height()
        elif part == "position":
            results[part] = tune_position()
        else:
            parser.error(f"unknown part {part!r}")
        m = results[part]["metrics"]
        print(f"{part}: rise {m.rise_s:.4f} s, overshoot {100 * m.overshoot:.3f}%, ITAE {m.itae:.5g}, "
              f"settling {m.settle_s:.3f} s, tuned {results[part].get('tuned', '')}")
    write_yaml(results)


if __name__ == "__main__":
    main()
