"""The mixer: allocation from the model, round trip, and saturation priority."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from uavctl.control.mixer import Mixer, allocation_matrix
from uavctl.plant import Plant


@pytest.fixture(scope="module")
def mixer() -> Mixer:
    return Mixer.from_plant(Plant())


def test_allocation_matches_the_plus_layout(mixer):
    arm, k = 0.225, 0.016
    expected = np.array(
        [
            [1, 1, 1, 1],
            [arm, 0, -arm, 0],
            [0, -arm, 0, arm],
            [-k, k, -k, k],
        ]
    )
    assert pytest.approx(expected, abs=1e-12) == mixer.B


def test_x_layout_mixes_too():
    a = 0.225 / np.sqrt(2)
    pos = np.array([[a, -a, 0], [-a, a, 0], [a, a, 0], [-a, -a, 0]])
    gear = np.array([[0, 0, 1, 0, 0, s] for s in (0.016, 0.016, -0.016, -0.016)])
    m = Mixer(pos, gear, 8.0)
    t = m.mix(14.0, np.array([0.1, -0.2, 0.02]))
    assert m.unmix(t) == pytest.approx([14.0, 0.1, -0.2, 0.02])
    assert allocation_matrix(pos, gear).shape == (4, 4)


@given(
    st.floats(4.0, 28.0),
    st.floats(-0.5, 0.5),
    st.floats(-0.5, 0.5),
    st.floats(-0.05, 0.05),
)
def test_mix_then_unmix_is_identity_when_unsaturated(collective, tx, ty, tz):
    m = Mixer(*_plus())
    wrench = np.array([collective, tx, ty, tz])
    t = m.mix(collective, wrench[1:])
    ideal = m.B_inv @ wrench  # the exact allocation, before any saturation handling
    if np.all(ideal >= 0.0) and np.all(ideal <= 8.0):
        assert m.unmix(t) == pytest.approx(wrench, abs=1e-9)
        assert t == pytest.approx(ideal, abs=1e-9)
    assert np.all(t >= -1e-12) and np.all(t <= 8 + 1e-12)


def _plus():
    arm = 0.225
    pos = np.array([[0, arm, 0], [arm, 0, 0], [0, -arm, 0], [-arm, 0, 0]])
    gear = np.array([[0, 0, 1, 0, 0, s] for s in (-0.016, 0.016, -0.016, 0.016)])
    return pos, gear, 8.0


def test_yaw_gives_way_first(mixer):
    """Near full thrust, a big yaw request is cut while roll/pitch and collective are kept."""
    t = mixer.mix(28.0, np.array([0.3, 0.0, 0.2]))
    w = mixer.unmix(t)
    assert w[1] == pytest.approx(0.3, abs=1e-9)
    assert w[0] == pytest.approx(28.0, abs=1e-9)
    assert 0 <= w[3] < 0.2


def test_collective_gives_way_before_roll(mixer):
    t = mixer.mix(31.0, np.array([1.2, 0.0, 0.0]))
    w = mixer.unmix(t)
    assert w[1] == pytest.approx(1.2, abs=1e-9)
    assert w[0] < 31.0
    assert t.max() == pytest.approx(8.0)


def test_roll_pitch_scaled_only_when_their_spread_exceeds_the_range(mixer):
    t = mixer.mix(16.0, np.array([3.0, 1.5, 0.0]))  # needs ±6.7 N on rotors 1/3: more than 8 N of spread
    w = mixer.unmix(t)
    assert w[2] / w[1] == pytest.approx(0.5)  # direction of the roll/pitch request kept
    assert t.max() - t.min() == pytest.approx(8.0)


def test_x_model_allocation_comes_from_its_sites():
    m = Mixer.from_plant(Plant("scene_x.xml"))
    a = 0.225 / np.sqrt(2)
    assert m.B[1] == pytest.approx([-a, a, a, -a], abs=1e-6)  # roll: y of each rotor
    assert m.B[2] == pytest.approx([-a, a, -a, a], abs=1e-6)  # pitch: -x of each rotor
    assert m.B[3] == pytest.approx([-0.016, -0.016, 0.016, 0.016])


@given(st.floats(-5.0, 40.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-0.3, 0.3))
def test_mix_with_applied_is_mix_and_unmix_in_one_call(collective, tx, ty, tz):
    m = Mixer(*_plus())
    torque = np.array([tx, ty, tz])
    thrusts, applied = m.mix_with_applied(collective, torque)
    assert thrusts.tobytes() == m.mix(collective, torque).tobytes()
    assert applied.tobytes() == m.unmix(thrusts)[1:].tobytes()
    assert m.unmix(thrusts) == pytest.approx(m.B @ thrusts, rel=1e-14, abs=1e-14)
