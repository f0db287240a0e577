"""The three-loop height cascade: step following, tilt compensation, limits, anti-windup."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavctl.control.gains import HeightGains, PidGains, load_tuned_gains
from uavctl.control.height import HeightController
from uavctl.control.pid import Pid
from uavctl.messages import AltitudeEstimate

G = 9.81
MASS = 1.5


def est(z: float, vz: float = 0.0, az: float = 0.0) -> AltitudeEstimate:
    return AltitudeEstimate(0.0, z, vz, az, 0.01, 0.01, "rtk")


def climb(gains: HeightGains, z_sp: float, duration_s: float, mass_kg: float = MASS) -> dict[str, np.ndarray]:
    """A point mass m·z̈ = T − m·g at 1 kHz, hovering at z = 0 at the start, rotor lag 0.03 s, the
    controller (which assumes 1.5 kg) at 100 Hz on the exact z, vz, az."""
    ctrl = HeightController(gains, 0.01, MASS, G)
    dt = 0.001
    lag = 1.0 - math.exp(-dt / 0.03)
    z = vz = az = 0.0
    thrust = cmd = mass_kg * G
    zs, vzs, cmds, integrals = [], [], [], []
    for k in range(round(duration_s / dt)):
        if k % 10 == 0:
            cmd = ctrl.update(z_sp, est(z, vz, az), 0.0, 0.0)
            integrals.append(ctrl.integrals[1:])  # the speed and acceleration loops
        thrust += lag * (cmd - thrust)
        az = thrust / mass_kg - G
        z += vz * dt + 0.5 * az * dt * dt
        vz += az * dt
        zs.append(z)
        vzs.append(vz)
        cmds.append(cmd)
    return {
        "z": np.array(zs),
        "vz": np.array(vzs),
        "thrust": np.array(cmds),
        "integrals": np.array(integrals),
    }


@pytest.fixture(scope="module")
def tuned() -> HeightGains:
    return load_tuned_gains()["height"]


@pytest.mark.parametrize("mass", [MASS, 1.1 * MASS, 0.9 * MASS])
def test_one_metre_step_without_steady_state_error(tuned, mass):
    z = climb(tuned, 1.0, 10.0, mass)["z"]
    assert abs(z[-1000:].mean() - 1.0) < 0.005  # the integrators remove a ±10% hover-thrust error
    assert z.max() < 1.05


def test_climb_speed_and_thrust_stay_within_their_limits(tuned):
    run = climb(tuned, 10.0, 8.0)
    assert run["vz"].max() <= tuned.vz_max_up_mps * 1.02
    assert run["thrust"].max() <= tuned.thrust_max_n
    assert run["thrust"].min() >= tuned.thrust_min_n


def test_tilt_compensation_and_its_cap():
    g = HeightGains()
    hover = MASS * G
    thrust = HeightController(g, 0.01, MASS).update(1.0, est(1.0), math.radians(30.0), 0.0)
    assert thrust == pytest.approx(hover / math.cos(math.radians(30.0)))
    thrust = HeightController(g, 0.01, MASS).update(1.0, est(1.0), math.radians(20.0), math.radians(25.0))
    assert thrust == pytest.approx(hover / (math.cos(math.radians(20.0)) * math.cos(math.radians(25.0))))
    thrust = HeightController(g, 0.01, MASS).update(1.0, est(1.0), math.radians(80.0), 0.0)
    assert thrust == pytest.approx(hover / math.cos(g.tilt_comp_max_rad))


def test_saturated_thrust_does_not_wind_up_the_integrators():
    """With barely more thrust than hover a 5 m climb saturates for seconds; meanwhile the speed and
    acceleration integrals must not grow, or the vehicle would shoot past the target afterwards."""
    gains = HeightGains(
        pos=PidGains(kp=1.5),
        vel=PidGains(kp=4.0, ki=3.0, i_limit=3.0),
        acc=PidGains(kp=0.5, ki=2.0, i_limit=3.0),
        thrust_max_n=MASS * G * 1.05,
    )
    run = climb(gains, 5.0, 15.0)
    saturated = run["thrust"][::10] >= gains.thrust_max_n
    first = int(np.argmax(saturated))
    last = first + int(np.argmin(saturated[first:]))  # the first sample off the limit
    assert (last - first) * 0.01 > 3.0  # pinned at the limit for more than 3 s
    during = run["integrals"][first + 1 : last]
    assert np.all(during <= run["integrals"][first] + 1e-12)  # neither integral grew
    assert run["z"].max() < 5.0 * 1.03


@settings(max_examples=80, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(-100, 100),
            st.floats(-20, 20),
            st.floats(-30, 30),
            st.floats(-1.5, 1.5),
            st.floats(-1.5, 1.5),
        ),
        min_size=1,
        max_size=40,
    ),
    st.floats(-50, 50),
)
def test_thrust_is_finite_and_within_limits(samples, z_sp):
    g = HeightGains()
    ctrl = HeightController(g, 0.01, MASS)
    for z, vz, az, roll, pitch in samples:
        thrust = ctrl.update(z_sp, est(z, vz, az), roll, pitch)
        assert math.isfinite(thrust)
        assert g.thrust_min_n <= thrust <= g.thrust_max_n


def test_cascade_kernel_equals_three_pid_loops_bit_for_bit():
    # GIVEN random estimates around hover, saturating both ways: the kernel is the cascade of Pid.update
    g = HeightGains(
        pos=PidGains(kp=1.5, ki=0.2, kd=0.1, d_cutoff_hz=5.0, i_limit=0.5),
        vel=PidGains(kp=4.0, ki=3.0, i_limit=3.0),
        acc=PidGains(kp=0.5, ki=2.0, kd=0.05, d_cutoff_hz=10.0, i_limit=3.0),
    )
    ctrl = HeightController(g, 0.01, MASS, G)
    span = g.az_max_mps2 - g.az_min_mps2
    pos = Pid.from_gains(g.pos, 0.01, -g.vz_max_down_mps, g.vz_max_up_mps)
    vel = Pid.from_gains(g.vel, 0.01, g.az_min_mps2, g.az_max_mps2)
    acc = Pid.from_gains(g.acc, 0.01, -span, span)
    cos_min = math.cos(g.tilt_comp_max_rad)
    rng = np.random.default_rng(5)
    sat = 0
    for k in range(3000):
        scale = (0.01, 0.3, 3.0, 30.0)[k % 4]
        z_sp, z, vz, az = (float(v) for v in rng.normal(size=4) * scale)
        roll, pitch = (float(v) for v in rng.normal(size=2) * 0.5)
        thrust = ctrl.update(z_sp, est(z, vz, az), roll, pitch)
        vz_sp = pos.update(z_sp, z)
        az_sp = vel.update(vz_sp, vz, sat)
        a_cmd = min(max(az_sp + acc.update(az_sp, az, sat), -G), g.az_max_mps2)
        ref = MASS * (G + a_cmd) / max(math.cos(roll) * math.cos(pitch), cos_min)
        ref, sat = (
            (g.thrust_max_n, 1)
            if ref >= g.thrust_max_n
            else ((g.thrust_min_n, -1) if ref <= g.thrust_min_n else (ref, 0))
        )
        assert (thrust, ctrl.saturated) == (ref, sat)
        assert ctrl.integrals == (pos.integral, vel.integral, acc.integral)
        if k % 500 == 499:
            ctrl.reset()
            pos.reset(), vel.reset(), acc.reset()
            sat = 0
