"""The PID loop: terms, derivative on measurement and its filter, limits, anti-windup, reset."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from uavctl.control.gains import PidGains
from uavctl.control.pid import Pid


def test_proportional_and_integral_terms_use_continuous_time_gains():
    pid = Pid(kp=2.0, ki=0.5, kd=0.0, dt_s=0.01)
    # first step: P = 2·1, I = 0.5·1·0.01
    assert pid.update(1.0, 0.0) == pytest.approx(2.0 + 0.005)
    for _ in range(99):
        out = pid.update(1.0, 0.0)
    assert out == pytest.approx(2.0 + 0.5 * 1.0 * 1.0)  # 100 steps of 0.01 s: ∫e dt = 1


def test_setpoint_step_gives_no_derivative_kick():
    pid = Pid(kp=0.0, ki=0.0, kd=3.0, dt_s=0.01)
    pid.update(0.0, 0.0)
    assert pid.update(10.0, 0.0) == 0.0


def test_derivative_acts_on_minus_the_measurement_rate_through_the_low_pass():
    dt, fc, kd = 0.002, 20.0, 0.7
    pid = Pid(kp=0.0, ki=0.0, kd=kd, dt_s=dt, d_cutoff_hz=fc)
    pid.update(0.0, 0.0)
    alpha = 1.0 - math.exp(-2.0 * math.pi * fc * dt)
    slope = 3.0  # measurement ramp, units/s
    first = pid.update(0.0, slope * dt)
    assert first == pytest.approx(-kd * slope * alpha)
    for k in range(2, 500):
        out = pid.update(0.0, slope * k * dt)
    assert out == pytest.approx(-kd * slope, rel=1e-6)


def test_output_limits_hold():
    pid = Pid(kp=100.0, ki=10.0, kd=0.0, dt_s=0.01, out_min=-1.0, out_max=2.0)
    assert pid.update(1.0, 0.0) == 2.0
    assert pid.update(-1.0, 0.0) == -1.0


def _first_order_plant_step(pid: Pid, steps: int, dt: float, u_max: float) -> tuple[list[float], list[float]]:
    """ẏ = u − 0.2·y with the actuator limited to ±u_max; setpoint 1."""
    y, ys, us = 0.0, [], []
    for _ in range(steps):
        u = min(max(pid.update(1.0, y), -u_max), u_max)
        y += dt * (u - 0.2 * y)
        ys.append(y)
        us.append(u)
    return ys, us


class NaivePid:
    """The textbook discrete PID without anti-windup: the integral always integrates."""

    def __init__(self, kp: float, ki: float, dt: float) -> None:
        self.kp, self.ki, self.dt, self.i = kp, ki, dt, 0.0

    def update(self, sp: float, y: float) -> float:
        e = sp - y
        self.i += self.ki * e * self.dt
        return self.kp * e + self.i


def test_anti_windup_leaves_the_limit_without_the_windup_overshoot():
    dt, u_max = 0.01, 0.5
    ours, ours_u = _first_order_plant_step(Pid(2.0, 1.5, 0.0, dt, -u_max, u_max), 3000, dt, u_max)
    naive, naive_u = _first_order_plant_step(NaivePid(2.0, 1.5, dt), 3000, dt, u_max)
    overshoot_ours = max(ours) - 1.0
    overshoot_naive = max(naive) - 1.0
    assert overshoot_naive > 0.1  # the saturated climb winds the naive integral up
    assert overshoot_ours < 0.02
    # ours comes off the limit before the naive loop does
    off_ours = next(k for k, u in enumerate(ours_u) if u < u_max)
    off_naive = next(k for k, u in enumerate(naive_u) if u < u_max)
    assert off_ours < off_naive
    assert ours[-1] == pytest.approx(1.0, abs=1e-3)


def test_a_saturated_later_stage_freezes_the_integral_in_that_direction_only():
    pid = Pid(kp=0.0, ki=1.0, kd=0.0, dt_s=0.1)
    pid.update(1.0, 0.0, saturated=1)
    assert pid.integral == 0.0
    pid.update(-1.0, 0.0, saturated=1)
    assert pid.integral == pytest.approx(-0.1)


def test_integral_limit_and_reset():
    pid = Pid(kp=0.0, ki=10.0, kd=1.0, dt_s=0.1, i_limit=0.3)
    for _ in range(10):
        pid.update(1.0, 0.0)
    assert pid.integral == pytest.approx(0.3)
    pid.reset(integral=0.1)
    assert pid.integral == 0.1
    # no derivative from the forgotten measurement; the integral runs to its limit
    assert pid.update(0.0, 5.0) == pytest.approx(-0.3)


def test_from_gains_and_bad_gains_name_the_field():
    pid = Pid.from_gains(PidGains(kp=1.0, ki=2.0, kd=0.1, d_cutoff_hz=50.0, i_limit=1.0), 0.01, -5.0, 5.0)
    assert (pid.kp, pid.ki, pid.kd, pid.i_limit) == (1.0, 2.0, 0.1, 1.0)
    with pytest.raises(ValidationError, match="kp"):
        PidGains(kp=-1.0)
    with pytest.raises(ValueError, match="out_min < out_max"):
        Pid(1.0, 0.0, 0.0, 0.01, out_min=1.0, out_max=1.0)


@given(
    st.lists(st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)), min_size=1, max_size=50),
    st.floats(0.0, 1e3),
    st.floats(0.0, 1e3),
    st.floats(0.0, 10.0),
)
def test_pid_output_is_finite_and_within_limits(samples, kp, ki, kd):
    pid = Pid(kp, ki, kd, 0.002, -3.0, 3.0, d_cutoff_hz=30.0, i_limit=2.0)
    for sp, y in samples:
        out = pid.update(sp, y)
        assert math.isfinite(out)
        assert -3.0 <= out <= 3.0
