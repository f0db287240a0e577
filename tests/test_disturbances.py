"""Disturbances: Dryden turbulence statistics, MIL-F-8785C scales, gusts, pushes, payload, bad config."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from uavctl.disturbances import Disturbances, DisturbancesConfig, TurbulenceConfig
from uavctl.plant import Plant


class RecordingPlant:
    """Records what the disturbances set (the part of Plant's API they use)."""

    def __init__(self) -> None:
        self.wind: list[np.ndarray] = []
        self.pushes: list[tuple[np.ndarray, np.ndarray]] = []
        self.payload: list[float] = []

    def set_wind(self, wind_w: np.ndarray) -> None:
        self.wind.append(np.array(wind_w, dtype=float))

    def push(self, force_w: np.ndarray, torque_w: np.ndarray) -> None:
        self.pushes.append((np.array(force_w, dtype=float), np.array(torque_w, dtype=float)))

    def set_payload(self, extra_mass_kg: float) -> None:
        self.payload.append(extra_mass_kg)


def winds(config: dict, seconds: float, seed: int = 0, hz: int = 1000) -> np.ndarray:
    d = Disturbances(DisturbancesConfig.model_validate(config), seed, hz)
    p = RecordingPlant()
    for k in range(0, round(seconds * hz) + 1, d.tick_divisor):
        d.apply(p, k)
    return np.array(p.wind)


# --- Dryden turbulence --------------------------------------------------------------------------


def test_mil_f_8785c_scales_at_the_ends_of_the_low_altitude_range():
    # at 1000 ft the three scale lengths are h and the three intensities are 0.1·W20
    top = TurbulenceConfig(wind20_mps=15.0, altitude_m=304.8)
    assert top.lengths() == pytest.approx((304.8, 304.8, 304.8))
    assert top.sigmas() == pytest.approx((1.5, 1.5, 1.5))
    # at 10 ft: L_u = 10/(0.177 + 0.00823)^1.2 ft = 75.64 ft, σ_u = σ_w/0.18523^0.4 = 1.963·σ_w
    low = TurbulenceConfig(wind20_mps=10.0, altitude_m=3.048)
    assert low.lengths() == pytest.approx((23.055, 23.055, 3.048), rel=1e-3)
    assert low.sigmas() == pytest.approx((1.963, 1.963, 1.0), rel=1e-3)
    # below 10 ft the 10 ft values are used
    assert TurbulenceConfig(wind20_mps=10.0, altitude_m=1.0).lengths() == pytest.approx(low.lengths())


def test_dryden_wind_has_the_configured_std_and_correlation():
    """Long run, short scale lengths (τ = L/V = 1 s) so that 2000 s hold ~1000 independent stretches."""
    sigma = (1.2, 0.8, 0.5)
    cfg = {
        "wind": {
            "mean_mps": [5.0, 0.0, 0.0],
            "turbulence": {"sigma_mps": list(sigma), "length_m": [5.0, 5.0, 5.0]},
        }
    }
    w = winds(cfg, 2000.0)
    assert len(w) == 200_001  # 100 Hz
    turb = w - np.array([5.0, 0.0, 0.0])
    n_eff = 2000.0 / (2 * 1.0)  # T / (2τ): independent samples of a correlated series
    for axis in range(3):
        assert turb[:, axis].std() == pytest.approx(sigma[axis], rel=4 / math.sqrt(2 * n_eff))
        assert abs(turb[:, axis].mean()) < 4 * sigma[axis] / math.sqrt(n_eff)
    # u is first order: autocorrelation exp(-V·lag/L) = exp(-1) at lag 1 s (100 wind samples)
    u = turb[:, 0]
    rho = np.corrcoef(u[:-100], u[100:])[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.08)


def test_turbulence_axes_follow_the_mean_wind_direction():
    """With the mean wind along +y, the longitudinal (u, larger σ) component is along y."""
    cfg = {
        "wind": {
            "mean_mps": [0.0, 5.0, 0.0],
            "turbulence": {"sigma_mps": [2.0, 0.2, 0.2], "length_m": [5, 5, 5]},
        }
    }
    turb = winds(cfg, 300.0) - np.array([0.0, 5.0, 0.0])
    assert turb[:, 1].std() > 5 * turb[:, 0].std()


def test_turbulence_is_deterministic_per_seed():
    cfg = {"wind": {"turbulence": {"wind20_mps": 10.0}}}
    assert np.array_equal(winds(cfg, 5.0, seed=1), winds(cfg, 5.0, seed=1))
    assert not np.array_equal(winds(cfg, 5.0, seed=1), winds(cfg, 5.0, seed=2))


def test_turbulence_is_the_same_whether_the_loop_visits_every_tick_or_every_wind_period():
    cfg = DisturbancesConfig.model_validate({"wind": {"turbulence": {"wind20_mps": 10.0}}})
    a, b = RecordingPlant(), RecordingPlant()
    da, db = Disturbances(cfg, 3, 1000), Disturbances(cfg, 3, 1000)
    for k in range(0, 2001):
        da.apply(a, k)
        if k % db.tick_divisor == 0:
            db.apply(b, k)
    assert np.array_equal(np.array(a.wind), np.array(b.wind))


def test_no_turbulence_no_gusts_sets_the_mean_wind_once():
    w = winds({"wind": {"mean_mps": [1.0, 2.0, 0.0]}}, 10.0)
    assert w.tolist() == [[1.0, 2.0, 0.0]]


# --- gusts, pushes, payload ---------------------------------------------------------------------------


def test_one_minus_cosine_gust_peaks_mid_window_and_ends():
    cfg = {
        "wind": {
            "mean_mps": [1.0, 0.0, 0.0],
            "gusts": [{"start_s": 2.0, "duration_s": 1.0, "peak_mps": [0, 4, -2]}],
        }
    }
    w = winds(cfg, 4.0)
    t = np.arange(len(w)) / 100.0
    at = {round(ti, 2): wi for ti, wi in zip(t, w, strict=True)}
    assert at[1.99] == pytest.approx([1.0, 0.0, 0.0])
    assert at[2.5] == pytest.approx([1.0, 4.0, -2.0])
    assert at[2.25] == pytest.approx([1.0, 2.0, -1.0])  # (1 − cos(π/2))/2 = 1/2
    assert at[3.0] == pytest.approx([1.0, 0.0, 0.0])


def test_pushes_start_and_stop_on_their_ticks_and_overlapping_ones_add():
    cfg = DisturbancesConfig.model_validate(
        {
            "pushes": [
                {"start_s": 1.0, "duration_s": 1.0, "force_n": [2, 0, 0]},
                {"start_s": 1.5, "duration_s": 1.0, "force_n": [0, 1, 0], "torque_nm": [0, 0, 0.1]},
            ]
        }
    )
    d = Disturbances(cfg, 0, 1000)
    assert d.tick_divisor == 10  # wind 100 Hz and the boundaries 1000, 1500, 2000, 2500
    force = {}
    p = RecordingPlant()
    for k in range(0, 3001, d.tick_divisor):
        n = len(p.pushes)
        d.apply(p, k)
        if len(p.pushes) > n:
            force[k] = p.pushes[-1]
    assert sorted(force) == [0, 1000, 1500, 2000, 2500]
    assert force[1000][0].tolist() == [2, 0, 0]
    assert force[1500][0].tolist() == [2, 1, 0] and force[1500][1].tolist() == [0, 0, 0.1]
    assert force[2000][0].tolist() == [0, 1, 0]
    assert force[2500][0].tolist() == [0, 0, 0] and force[2500][1].tolist() == [0, 0, 0]


def test_payload_changes_at_its_times():
    cfg = DisturbancesConfig.model_validate(
        {"payload": [{"t_s": 2.0, "extra_mass_kg": 0.0}, {"t_s": 1.0, "extra_mass_kg": 0.5}]}
    )
    d = Disturbances(cfg, 0, 1000)
    p = RecordingPlant()
    seen = []
    for k in range(0, 3001, 10):
        d.apply(p, k)
        seen.append((k, p.payload[-1]))
    assert (
        dict(seen)[990] == 0.0
        and dict(seen)[1000] == 0.5
        and dict(seen)[1990] == 0.5
        and dict(seen)[2000] == 0.0
    )


# --- on the real plant ------------------------------------------------------------------------------


def _fly(config: dict, seconds: float) -> Plant:
    plant = Plant()
    d = Disturbances(DisturbancesConfig.model_validate(config), 0, plant.physics_hz)
    plant.apply(np.full(4, plant.hover_thrust_n))
    for k in range(round(seconds * plant.physics_hz)):
        d.apply(plant, k)
        plant.step()
    return plant


def test_a_push_moves_the_vehicle():
    """1 N along x for 1 s on the 1.5 kg hovering vehicle: x = ½·(F/m)·t² = 0.333 m (drag is small)."""
    p0 = Plant().pos_w
    plant = _fly({"pushes": [{"start_s": 0.0, "duration_s": 1.0, "force_n": [1.0, 0.0, 0.0]}]}, 1.0)
    dx = plant.pos_w - p0
    assert dx[0] == pytest.approx(0.5 * (1.0 / plant.mass_kg) * 1.0**2, rel=0.02)
    assert abs(dx[1]) < 1e-3 and abs(dx[2]) < 1e-2


def test_a_payload_makes_the_hovering_vehicle_sink():
    """+0.5 kg at hover thrust: a = −g·0.5/2.0, so z drops ½·a·t² = 0.307 m in 0.5 s."""
    p0 = Plant().pos_w
    plant = _fly({"payload": [{"t_s": 0.0, "extra_mass_kg": 0.5}]}, 0.5)
    assert plant.pos_w[2] - p0[2] == pytest.approx(-0.5 * plant.gravity * 0.5 / 2.0 * 0.25, rel=0.02)


def test_mean_wind_drags_the_vehicle_downwind():
    p0 = Plant().pos_w
    plant = _fly({"wind": {"mean_mps": [0.0, -5.0, 0.0]}}, 1.0)
    assert plant.pos_w[1] - p0[1] < -0.05
    assert abs(plant.pos_w[0] - p0[0]) < 1e-3


# --- bad configuration ------------------------------------------------------------------------------


def test_wind_rate_must_divide_the_physics_rate():
    with pytest.raises(ValueError, match=r"disturbances\.wind\.rate_hz"):
        Disturbances(DisturbancesConfig.model_validate({"wind": {"rate_hz": 300}}), 0, 1000)


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"pushes": [{"start_s": 1.0, "duration_s": -1.0}]}, r"pushes\.0\.duration_s"),
        ({"wind": {"mean_mps": [1.0, 2.0]}}, r"wind\.mean_mps\n.*3 finite numbers"),
        ({"wind": {"turbulence": {"altitude_m": 500.0}}}, r"turbulence\.altitude_m"),
        ({"wind": {"turbulence": {"sigma_mps": [1.0, -1.0, 1.0]}}}, r"sigma_mps"),
        ({"wind": {"gusts": [{"start_s": 1.0, "duration_s": 1.0}]}}, r"gusts\.0\.peak_mps\n.*Field required"),
        (
            {"payload": [{"t_s": 1.0, "extra_mass_kg": 0.2}, {"t_s": 1.0, "extra_mass_kg": 0.3}]},
            r"payload: two",
        ),
        ({"wind": {"turbulance": {}}}, r"wind\.turbulance\n.*Extra inputs"),
    ],
)
def test_bad_disturbance_config_names_the_field(config, match):
    with pytest.raises(ValidationError, match=match):
        DisturbancesConfig.model_validate(config)
