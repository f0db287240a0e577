"""Active disturbance rejection control: Han's nonlinear ADRC (paper eq. 13-15) and Gao's linear ADRC.

Per axis the plant is taken as ÿ = f + b0·u, with y the measured angle, u the torque and f the
"total disturbance" (unmodelled dynamics, coupling, external torques) that the extended state
observer (ESO) estimates as z3 and the control law cancels. The TD is an explicit Euler step at
the control period h from the old values; the ESOs predict over the step, then correct with the new
measurement (see NonlinearEso).

fhan and fal are kernels (uavctl.jit) that the controllers' kernels call; fsg and the TD and ESO classes
are the scalar reference for the ESO and TD steps, which the controllers' kernels write out, one call
for the three axes per tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from uavctl.control.gains import AdrcAxisGains, AdrcGains, LinearAdrcAxisGains, LinearAdrcGains
from uavctl.jit import kernel, wrap_pi
from uavctl.messages import AttitudeEstimate
from uavctl.registry import settings


def _sign(x: float) -> float:
    """sign(x) with sign(0) = 0, as eq. 14 needs (math.copysign would give ±1 at 0)."""
    return (x > 0.0) - (x < 0.0)


def fsg(x: float, d: float) -> float:
    """fsg(x, d) = (sign(x + d) − sign(x − d)) / 2 (eq. 14): 1 inside (−d, d), 1/2 at ±d, 0 outside."""
    return (_sign(x + d) - _sign(x - d)) * 0.5


@kernel
def fhan(x1: float, x2: float, r: float, h: float) -> float:
    """Han's time-optimal control synthesis function fhan(x1, x2, r, h) (eq. 14).

    x1 is the position error (v1 − v), x2 the velocity, r the acceleration bound, h the filter
    factor. Eq. 14 with d = r·h², λ0 = h·x2, y = x1 + λ0, evaluated in closed form (3× faster):
    λ = (λ0 + y)·fsg(y, d) + λ2·(1 − fsg(y, d)) is λ0 + y for |y| < d, λ2 for |y| > d and their
    mean at |y| = d; fhan = −r·(λ/d)·fsg(λ, d) − r·sign(λ)·(1 − fsg(λ, d)) is −r·λ/d for |λ| ≤ d
    (at |λ| = d both terms give −r·sign(λ)/2) and −r·sign(λ) outside. Note fsg(λ, d), not
    fsg(y, d), in the last line: the latter is a common bug.
    """
    d = r * h * h
    a0 = h * x2
    y = x1 + a0
    ay = abs(y)
    if ay < d:
        a = a0 + y
    else:
        # λ2 = λ0 + sign(y)·(λ1 − d)/2 with λ1 = √(d·(d + 8|y|)) >= d.
        a2 = a0 + math.copysign((math.sqrt(d * (d + 8.0 * ay)) - d) * 0.5, y)
        a = a2 if ay > d else 0.5 * (a0 + y + a2)
    if abs(a) <= d:
        return -r * a / d
    return -math.copysign(r, a)


def fal(e: float, alpha: float, delta: float) -> float:
    """fal(e, α, δ) = |e|^α·sign(e) for |e| > δ, e / δ^(1−α) inside (eq. 15); odd, continuous at δ."""
    return _fal(e, alpha, delta, delta ** (1.0 - alpha))


@kernel
def _fal(e: float, alpha: float, delta: float, div: float) -> float:
    """fal with its linear-zone divisor div = δ^(1−α) given (the controllers compute it once)."""
    if abs(e) > delta:
        return math.copysign(abs(e) ** alpha, e)
    return e / div


class TrackingDifferentiator:
    """Han's TD: v1 follows the input v as fast as the acceleration bound r0 allows; v2 = dv1/dt.

    v1 += h·v2; v2 += h·fhan(v1 − v, v2, r0, h0), both from the old values (eq. 13, first lines).
    A step of size A is reached in 2·√(A/r0) without overshoot, with peak rate √(A·r0).
    """

    __slots__ = ("h", "h0", "r0", "v1", "v2")

    def __init__(self, r0: float, h0: float, h: float) -> None:
        self.r0 = r0
        self.h0 = h0
        self.h = h
        self.v1 = 0.0
        self.v2 = 0.0

    def reset(self, v1: float = 0.0, v2: float = 0.0) -> None:
        """Start from the value v1 moving at rate v2."""
        self.v1 = v1
        self.v2 = v2

    def update(self, v: float) -> tuple[float, float]:
        """One step towards the input v; returns (v1, v2)."""
        v1, v2 = self.v1, self.v2
        self.v1 = v1 + self.h * v2
        self.v2 = v2 + self.h * fhan(v1 - v, v2, self.r0, self.h0)
        return self.v1, self.v2


class NonlinearEso:
    """Han's third-order nonlinear ESO for ÿ = f + b0·u (eq. 13 with the errata of docs/design.md section 12).

    Continuous form: e = z1 − y; ż1 = z2 − β01·e; ż2 = z3 − β02·fal(e, 0.5, δ) + b0·u;
    ż3 = −β03·fal(e, 0.25, δ). The paper prints "ż1 = z − β11·e" and fal(e, a1/a2, δ) with tunable
    exponents; we follow Han's ESO (z2 in the first line, the exponents 0.5 and 0.25).
    z1 estimates y, z2 its rate, z3 the total disturbance f.

    Discretized as a "current" estimator (Miklosovic, Radke, Gao 2006) rather than plain forward
    Euler: each step first predicts over the step just ended with the input that acted on it
    (exactly, for a constant acceleration z3 + b0·u), then corrects with the measurement just
    taken, e being the prediction's error. The estimate is then for the present sample and the
    input's timing is exact; forward Euler fed the previous input lags one sample and leaves a
    bias in z3 whenever u changes.
    """

    __slots__ = ("b0", "beta01", "beta02", "beta03", "delta", "h", "z1", "z2", "z3")

    def __init__(self, beta01: float, beta02: float, beta03: float, b0: float, delta: float, h: float) -> None:
        self.beta01 = beta01
        self.beta02 = beta02
        self.beta03 = beta03
        self.b0 = b0
        self.delta = delta
        self.h = h
        self.z1 = self.z2 = self.z3 = 0.0

    def reset(self, z1: float = 0.0, z2: float = 0.0, z3: float = 0.0) -> None:
        """Set the estimates of y, ẏ and f."""
        self.z1, self.z2, self.z3 = z1, z2, z3

    def update(self, y: float, u: float) -> tuple[float, float, float]:
        """One step: u is the input applied since the last call, y the new measurement; returns z."""
        h, d = self.h, self.delta
        acc = self.z3 + self.b0 * u
        z1 = self.z1 + h * (self.z2 + 0.5 * h * acc)
        z2 = self.z2 + h * acc
        e = z1 - y
        self.z1 = z1 - h * self.beta01 * e
        self.z2 = z2 - h * self.beta02 * fal(e, 0.5, d)
        self.z3 -= h * self.beta03 * fal(e, 0.25, d)
        return self.z1, self.z2, self.z3


class LinearEso:
    """Gao's linear ESO: the nonlinear one with fal replaced by e, gains 3ωo, 3ωo², ωo³ (poles at −ωo);
    discretized the same way (predict, then correct)."""

    __slots__ = ("b0", "beta1", "beta2", "beta3", "h", "z1", "z2", "z3")

    def __init__(self, omega_o: float, b0: float, h: float) -> None:
        if omega_o * h > 0.5:
            # The predict-correct observer's error dynamics (I − L·C)·A have spectral radius < 1
            # only up to ωo·h ≈ 0.55.
            raise ValueError(f"omega_o·h = {omega_o * h:.3f} > 0.5: observer too fast for the step {h} s")
        self.beta1 = 3.0 * omega_o
        self.beta2 = 3.0 * omega_o * omega_o
        self.beta3 = omega_o**3
        self.b0 = b0
        self.h = h
        self.z1 = self.z2 = self.z3 = 0.0

    def reset(self, z1: float = 0.0, z2: float = 0.0, z3: float = 0.0) -> None:
        """Set the estimates of y, ẏ and f."""
        self.z1, self.z2, self.z3 = z1, z2, z3

    def update(self, y: float, u: float) -> tuple[float, float, float]:
        """One step: u is the input applied since the last call, y the new measurement; returns z."""
        h = self.h
        acc = self.z3 + self.b0 * u
        z1 = self.z1 + h * (self.z2 + 0.5 * h * acc)
        z2 = self.z2 + h * acc
        e = z1 - y
        self.z1 = z1 - h * self.beta1 * e
        self.z2 = z2 - h * self.beta2 * e
        self.z3 -= h * self.beta3 * e
        return self.z1, self.z2, self.z3


def han_eso_betas(h: float) -> tuple[float, float, float]:
    """Han's ESO gains for the step h: β01 = 1/h, β02 = 1/(1.6·h^1.5), β03 = 1/(8.6·h^2.2).

    Near zero error they act like a linear ESO of bandwidth ≈ 150-170 rad/s at h = 2 ms, δ = 0.01.
    """
    return 1.0 / h, 1.0 / (1.6 * h**1.5), 1.0 / (8.6 * h**2.2)


def eso_betas_for_bandwidth(omega_o: float, delta: float) -> tuple[float, float, float]:
    """Nonlinear-ESO gains whose linear zone (|e| <= δ) is Gao's linear ESO of bandwidth ωo.

    Inside the zone fal(e, 0.5, δ) = e/δ^0.5 and fal(e, 0.25, δ) = e/δ^0.75, so β01 = 3ωo,
    β02 = 3ωo²·δ^0.5, β03 = ωo³·δ^0.75 put all three observer poles at −ωo for small errors.
    """
    return 3.0 * omega_o, 3.0 * omega_o**2 * delta**0.5, omega_o**3 * delta**0.75


# One axis lives in two float64 rows the kernels below work on: its constants (`params`) and its
# state (`state`, updated in place). Columns of `params`, shared by both kinds of axis:
H, B0, U_MAX, STEP_MAX, WRAP, LAG_KEEP, LAG_MEAN = range(7)
# ... then Han's ADRC (TD, nonlinear ESO with its fal exponents and linear-zone divisors δ^(1 − α), NLSEF):
R0, H0, BETA01, BETA02, BETA03, ESO_DELTA, ESO_ALPHA1, ESO_ALPHA2, ESO_DIV1, ESO_DIV2 = range(7, 17)
K1, K2, ALPHA1, ALPHA2, DELTA, DIV1, DIV2 = range(17, 24)
N_ADRC_PARAMS = 24
# ... or Gao's linear ADRC (linear ESO gains, PD gains):
BETA1, BETA2, BETA3, KP, KD = range(7, 12)
N_LADRC_PARAMS = 12
# Columns of `state`: started flag, rate-limited setpoint (rad), last limited command and the modelled
# torque acting now (N·m), the ESO's z1..z3 and the TD's v1, v2 (unused by the linear ADRC).
STARTED, SP, U, U_ACT, Z1, Z2, Z3, V1, V2 = range(9)
N_STATE = 9


@kernel
def _eso_input(p: np.ndarray, s: np.ndarray, y: float) -> tuple[float, float]:
    """Start on the first call, unwrap y on a wrapped axis and step the actuator lag; returns the
    measurement and the input for this step's ESO update (see _AxisBase)."""
    if s[STARTED] == 0.0:
        s[STARTED] = 1.0
        s[SP] = y
        s[Z1], s[Z2], s[Z3] = y, 0.0, 0.0
        s[V1], s[V2] = y, 0.0
    if p[WRAP] != 0.0:
        z1 = s[Z1]
        y = z1 + wrap_pi(y - z1)
        if z1 > math.pi or z1 <= -math.pi:
            shift = z1 - wrap_pi(z1)
            s[Z1] = z1 - shift
            s[SP] -= shift
            y -= shift
            s[V1] -= shift
    u, du = s[U], s[U_ACT] - s[U]
    s[U_ACT] = u + du * p[LAG_KEEP]
    return y, u + du * p[LAG_MEAN]


@kernel
def _eso_predict(p: np.ndarray, s: np.ndarray, y: float, u: float) -> tuple[float, float, float]:
    """The ESO's prediction over the step (exact for a constant acceleration z3 + b0·u) and its error
    e = z1 − y against the new measurement: (z1, z2, e), for the correction that follows."""
    h = p[H]
    acc = s[Z3] + p[B0] * u
    z1 = s[Z1] + h * (s[Z2] + 0.5 * h * acc)
    z2 = s[Z2] + h * acc
    return z1, z2, z1 - y


@kernel
def _limit_setpoint(p: np.ndarray, s: np.ndarray, sp: float) -> float:
    """Move the internal setpoint towards sp by at most rate_limit·h (the short way on a wrapped axis)."""
    d = sp - s[SP]
    if p[WRAP] != 0.0:
        d = wrap_pi(d)
    m = p[STEP_MAX]
    s[SP] += m if d > m else (-m if d < -m else d)
    return s[SP]


@kernel
def _adrc_axis(p: np.ndarray, s: np.ndarray, setpoint: float, y: float) -> float:
    """One control step of Han's ADRC axis: setpoint and measured angle (rad) -> torque (N·m), limited.

    NonlinearEso.update and TrackingDifferentiator.update are written out here around fhan and fal,
    each line the reference's expression in the same order, so the result is bit-identical
    (tests/test_adrc.py checks it). The ESO's fal exponents 0.5 and 0.25 are read from `p`: as
    compile-time constants LLVM would turn x**0.5 into sqrt(x), which does not always round like
    libm's pow.
    """
    y, u_eso = _eso_input(p, s, y)
    h = p[H]
    z1, z2, e = _eso_predict(p, s, y, u_eso)
    fal05 = _fal(e, p[ESO_ALPHA1], p[ESO_DELTA], p[ESO_DIV1])  # fal(e, 0.5, δ)
    fal025 = _fal(e, p[ESO_ALPHA2], p[ESO_DELTA], p[ESO_DIV2])  # fal(e, 0.25, δ)
    s[Z1] = z1 = z1 - h * p[BETA01] * e
    s[Z2] = z2 = z2 - h * p[BETA02] * fal05
    s[Z3] = z3 = s[Z3] - h * p[BETA03] * fal025
    # TD (eq. 13): v1 += h·v2, v2 += h·fhan(v1 − sp, v2, r0, h0), both from the old values.
    sp = _limit_setpoint(p, s, setpoint)
    v1, v2 = s[V1], s[V2]
    fh = fhan(v1 - sp, v2, p[R0], p[H0])
    s[V1] = v1 = v1 + h * v2
    s[V2] = v2 = v2 + h * fh
    # NLSEF (eq. 13): u0 = k1·fal(e1, α1, δ) + k2·fal(e2, α2, δ), u = (u0 − z3)/b0.
    e1, e2, d = v1 - z1, v2 - z2, p[DELTA]
    fal1 = _fal(e1, p[ALPHA1], d, p[DIV1])
    fal2 = _fal(e2, p[ALPHA2], d, p[DIV2])
    u = (p[K1] * fal1 + p[K2] * fal2 - z3) / p[B0]
    m = p[U_MAX]
    s[U] = u = m if u > m else (-m if u < -m else u)
    return u


@kernel
def _ladrc_axis(p: np.ndarray, s: np.ndarray, setpoint: float, y: float) -> float:
    """One control step of Gao's linear ADRC axis: setpoint and measured angle (rad) -> torque (N·m),
    limited. LinearEso.update is written out here (bit-identical, as in _adrc_axis)."""
    y, u_eso = _eso_input(p, s, y)
    h = p[H]
    z1, z2, e = _eso_predict(p, s, y, u_eso)
    s[Z1] = z1 = z1 - h * p[BETA1] * e
    s[Z2] = z2 = z2 - h * p[BETA2] * e
    s[Z3] = z3 = s[Z3] - h * p[BETA3] * e
    r = _limit_setpoint(p, s, setpoint)
    u = (p[KP] * (r - z1) - p[KD] * z2 - z3) / p[B0]
    m = p[U_MAX]
    s[U] = u = m if u > m else (-m if u < -m else u)
    return u


@kernel
def _adrc_attitude(params: np.ndarray, state: np.ndarray, setpoint: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """Han's ADRC on the three axes (rows of params and state): out = torques (N·m)."""
    for i in range(3):
        out[i] = _adrc_axis(params[i], state[i], setpoint[i], y[i])


@kernel
def _ladrc_attitude(
    params: np.ndarray, state: np.ndarray, setpoint: np.ndarray, y: np.ndarray, out: np.ndarray
) -> None:
    """Gao's linear ADRC on the three axes (rows of params and state): out = torques (N·m)."""
    for i in range(3):
        out[i] = _ladrc_axis(params[i], state[i], setpoint[i], y[i])


class _AxisBase:
    """Shared plumbing of one ADRC axis: first-call start, setpoint rate limit, wrap, output limit,
    and the torque the ESO is told was applied.

    The ESO input is the limited command passed through the actuator's first-order lag (time
    constant actuator_tau; 0 passes the command as eq. 13 does): over one step the lag moves the
    torque from ũ towards u as ũ' = u + (ũ − u)·e^(−h/τ), and the ESO gets its mean over the step,
    u + (ũ − u)·(τ/h)(1 − e^(−h/τ)).

    On a wrapped (yaw) axis the setpoint and measurement are unwrapped next to the internal states
    (x → s + wrap(x − s)), so the TD and ESO work on a continuous angle; all angle states are moved
    by 2π together whenever the observer's angle leaves (−π, π].

    The constants and the state are float64 rows (`params`, `state`, columns named by this module's
    constants) that the kernels update in place; in a 3-axis controller they are rows of its arrays.
    """

    n_params: int

    def __init__(self, h: float, b0: float, u_max: float, rate_limit: float, actuator_tau: float, wrap: bool) -> None:
        if not (h > 0.0 and b0 > 0.0 and u_max > 0.0 and rate_limit > 0.0 and actuator_tau >= 0.0):
            raise ValueError("h, b0, u_max and rate_limit must be positive, actuator_tau not negative")
        self.h = h
        self.b0 = b0
        self.u_max = u_max
        self.wrap = wrap
        lag_keep = math.exp(-h / actuator_tau) if actuator_tau > 0.0 else 0.0
        p = self.params = np.zeros(self.n_params)
        p[H], p[B0], p[U_MAX], p[STEP_MAX], p[WRAP] = h, b0, u_max, rate_limit * h, float(wrap)
        # The lag's factors: ũ' = u + (ũ − u)·e^(−h/τ), and its mean over the step, (τ/h)(1 − e^(−h/τ)).
        p[LAG_KEEP], p[LAG_MEAN] = lag_keep, actuator_tau / h * (1.0 - lag_keep)
        self.state = np.zeros(N_STATE)

    @property
    def sp(self) -> float:
        """The rate-limited setpoint, rad."""
        return float(self.state[SP])

    @property
    def u(self) -> float:
        """The last limited command, N·m."""
        return float(self.state[U])

    @property
    def u_act(self) -> float:
        """The modelled torque acting now, N·m."""
        return float(self.state[U_ACT])

    @property
    def z(self) -> tuple[float, float, float]:
        """The ESO's estimates of the angle, its rate and the total disturbance f."""
        return float(self.state[Z1]), float(self.state[Z2]), float(self.state[Z3])

    def reset(self) -> None:
        """Forget all state; the next update starts from its measurement."""
        self.state[STARTED] = 0.0
        self.state[U] = self.state[U_ACT] = 0.0

    def applied(self, u: float) -> None:
        """Replace the last command by what was actually commanded (e.g. after the mixer's saturation)."""
        self.state[U] = u


class AdrcAxis(_AxisBase):
    """One channel of Han's ADRC (eq. 13): TD on the setpoint, nonlinear ESO on the angle, NLSEF.

    u0 = k1·fal(e1, α1, δ) + k2·fal(e2, α2, δ) with e1 = v1 − z1, e2 = v2 − z2, and
    u = (u0 − z3)/b0. Eq. 13 writes u = u0 − z3/b0; dividing u0 by b0 as well (Han's and Gao's
    form) makes k1, k2 angular-acceleration gains, so one gain set fits axes of different inertia
    as the paper's "same parameters on all channels" intends. It equals eq. 13 with k_i → k_i/b0.
    The ESO is fed the output after the torque limit, so saturation is not mistaken for disturbance.
    """

    n_params = N_ADRC_PARAMS

    def __init__(
        self,
        gains: AdrcAxisGains,
        h: float,
        b0: float,
        u_max: float,
        rate_limit: float,
        actuator_tau: float = 0.0,
        wrap: bool = False,
    ) -> None:
        super().__init__(h, b0, u_max, rate_limit, actuator_tau, wrap)
        betas = han_eso_betas(h)
        self.beta01 = gains.beta01 if gains.beta01 is not None else betas[0]
        self.beta02 = gains.beta02 if gains.beta02 is not None else betas[1]
        self.beta03 = gains.beta03 if gains.beta03 is not None else betas[2]
        self.r0 = gains.r0
        self.h0 = gains.h0_s if gains.h0_s is not None else h
        self.eso_delta = gains.eso_delta
        self.k1, self.k2 = gains.k1, gains.k2
        self.alpha1, self.alpha2, self.delta = gains.alpha1, gains.alpha2, gains.delta
        p = self.params
        p[R0], p[H0], p[BETA01], p[BETA02], p[BETA03] = self.r0, self.h0, self.beta01, self.beta02, self.beta03
        # Han's ESO exponents, and fal's linear-zone divisors δ^(1 − α) (the expression `fal` computes).
        p[ESO_DELTA], p[ESO_ALPHA1], p[ESO_ALPHA2] = self.eso_delta, 0.5, 0.25
        p[ESO_DIV1], p[ESO_DIV2] = self.eso_delta ** (1.0 - 0.5), self.eso_delta ** (1.0 - 0.25)
        p[K1], p[K2], p[ALPHA1], p[ALPHA2], p[DELTA] = self.k1, self.k2, self.alpha1, self.alpha2, self.delta
        p[DIV1], p[DIV2] = self.delta ** (1.0 - self.alpha1), self.delta ** (1.0 - self.alpha2)

    @property
    def v(self) -> tuple[float, float]:
        """The TD's tracked setpoint and its rate."""
        return float(self.state[V1]), float(self.state[V2])

    def update(self, setpoint: float, y: float) -> float:
        """One control step: setpoint and measured angle (rad) -> torque (N·m), limited."""
        return _adrc_axis(self.params, self.state, setpoint, y)


class LinearAdrcAxis(_AxisBase):
    """One channel of Gao's linear ADRC: u = (kp·(r − z1) − kd·z2 − z3)/b0, kp = ωc², kd = 2ωc.

    With b0 equal to the plant's b, no actuator lag and a fast observer the loop is (s + ωc)²: no
    overshoot and a 2% settling time of about 5.8/ωc. r is the rate-limited setpoint.
    """

    n_params = N_LADRC_PARAMS

    def __init__(
        self,
        gains: LinearAdrcAxisGains,
        h: float,
        b0: float,
        u_max: float,
        rate_limit: float,
        actuator_tau: float = 0.0,
        wrap: bool = False,
    ) -> None:
        super().__init__(h, b0, u_max, rate_limit, actuator_tau, wrap)
        eso = LinearEso(gains.omega_o, b0, h)  # checks ωo·h and gives the gains 3ωo, 3ωo², ωo³
        self.beta1, self.beta2, self.beta3 = eso.beta1, eso.beta2, eso.beta3
        self.kp = gains.omega_c**2
        self.kd = 2.0 * gains.omega_c
        p = self.params
        p[BETA1], p[BETA2], p[BETA3], p[KP], p[KD] = self.beta1, self.beta2, self.beta3, self.kp, self.kd

    def update(self, setpoint: float, y: float) -> float:
        """One control step: setpoint and measured angle (rad) -> torque (N·m), limited."""
        return _ladrc_axis(self.params, self.state, setpoint, y)


class _AttitudeBase:
    """Three independent channels (roll, pitch, yaw) on the estimated Euler angles (eq. 10-12: the
    virtual control splits the attitude loop into three channels; coupling is left to the ESO).
    b0 = b0_scale / I per axis; the yaw axis wraps its angle errors to (−π, π].

    The axes' rows are stacked into (3, n) `params` and `state` arrays, so that one kernel call runs
    all three; `axes[i]` works on row i of them.
    """

    axis_class: type[AdrcAxis] | type[LinearAdrcAxis]
    gains_class: type[AdrcGains] | type[LinearAdrcGains]
    kernel: Callable  # (params, state, setpoint, euler, out): the three axes in one call

    def __init__(
        self,
        params: AdrcGains | LinearAdrcGains | Mapping | None,
        dt_s: float,
        inertia_kg_m2: np.ndarray,
        mass_kg: float | None = None,
        **kwargs: object,
    ) -> None:
        """The plug-in contract's keywords (docs/plugins.md); `params` is the gains (or a mapping of them)."""
        gains = settings(self.gains_class, params, type(self).__name__)
        inertia = np.asarray(inertia_kg_m2, dtype=float).tolist()
        if len(inertia) != 3 or min(inertia) <= 0.0:
            raise ValueError(f"inertia_kg_m2 must be three positive moments of inertia, got {inertia}")
        axes = []
        for i in range(3):
            g = gains.for_axis(i)
            u_max, rate = (
                (gains.torque_max_rp_nm, gains.rate_limit_rp_rps)
                if i < 2
                else (gains.torque_max_yaw_nm, gains.rate_limit_yaw_rps)
            )
            b0 = g.b0_scale / inertia[i]
            axes.append(self.axis_class(g, dt_s, b0, u_max, rate, gains.actuator_tau_s, wrap=i == 2))
        self.axes = tuple(axes)
        self.params = np.stack([a.params for a in axes])
        self.state = np.stack([a.state for a in axes])
        for i, a in enumerate(axes):
            a.params, a.state = self.params[i], self.state[i]

    def update(self, setpoint_rad: np.ndarray, att: AttitudeEstimate) -> np.ndarray:
        """Roll, pitch, yaw setpoints (rad) and the attitude estimate -> body torque (3,), N·m."""
        out = np.empty(3)
        self.kernel(self.params, self.state, setpoint_rad, att.euler_rad, out)
        return out

    def applied(self, torque_b: np.ndarray | tuple[float, float, float]) -> None:
        """Tell the observers the torque the mixer actually commanded, if it had to saturate further."""
        self.state[:, U] = torque_b

    def reset(self) -> None:
        """Forget all state; the next update starts from its measurement."""
        for axis in self.axes:
            axis.reset()


class AdrcAttitude(_AttitudeBase):
    """Han's ADRC on roll, pitch and yaw (AdrcGains)."""

    axis_class = AdrcAxis
    gains_class = AdrcGains
    kernel = staticmethod(_adrc_attitude)


class LinearAdrcAttitude(_AttitudeBase):
    """Gao's linear ADRC on roll, pitch and yaw (LinearAdrcGains)."""

    axis_class = LinearAdrcAxis
    gains_class = LinearAdrcGains
    kernel = staticmethod(_ladrc_attitude)
