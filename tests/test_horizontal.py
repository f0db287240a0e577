"""The horizontal [p, v] Kalman filters on synthetic GNSS/RTK and world acceleration (seeded)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from kernel_check import compiled_and_interpreted
from pydantic import ValidationError

from uavctl.estimation import HorizontalConfig, HorizontalEstimator
from uavctl.messages import GnssSample

DT = 0.01


def cruise(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x accelerates at 1 m/s² from 2 to 4 s, then cruises at 2 m/s; y holds 3 m. pos, vel, acc (N, 2)."""
    a = np.zeros((len(t), 2))
    a[(t >= 2.0) & (t < 4.0), 0] = 1.0
    v = np.cumsum(a, axis=0) * DT
    p = np.cumsum(v, axis=0) * DT + (0.0, 3.0)
    return p, v, a


def run(est: HorizontalEstimator, t, p, a, seed: int, sigma=0.02, drop=None, offset=None):
    rng = np.random.default_rng(seed)
    out = []
    for k, tk in enumerate(t):
        gnss = None
        noise = rng.normal(0.0, sigma, 2)  # drawn every step, so dropping a sample changes no other
        if k % 10 == 0 and not (drop is not None and drop[k]):
            pos = np.array([*(p[k] + noise), 1.0])
            if offset is not None:
                pos[:2] += offset[k]
            gnss = GnssSample(float(tk), pos, "rtk_fixed", sigma, sigma)
        acc = a[k] + rng.normal(0.0, 0.1, 2)
        out.append(est.step(float(tk), acc, gnss))
    return (
        np.array([o.pos_xy_m for o in out]),
        np.array([o.vel_xy_mps for o in out]),
        np.array([o.pos_std_m for o in out]),
    )


def test_tracks_a_cruise_with_rtk() -> None:
    t = np.arange(0, 12, DT)
    p, v, a = cruise(t)
    est = HorizontalEstimator(pos_xy0=p[0])
    pe, ve, std = run(est, t, p, a, 1)
    m = t >= 1.0
    # The receiver's own 2-D error is 0.02·√2 = 0.028 m RMS; the filter beats it
    assert np.sqrt(np.mean(np.sum((pe - p)[m] ** 2, axis=1))) < 0.02 * math.sqrt(2)
    assert np.sqrt(np.mean(np.sum((ve - v)[m] ** 2, axis=1))) < 0.1
    assert np.mean(np.abs(pe - p)[m] <= 3 * std[m, None]) > 0.95


def test_gnss_loss_grows_the_std_and_recovers() -> None:
    t = np.arange(0, 15, DT)
    p, _, a = cruise(t)
    drop = (t >= 5.0) & (t < 10.0)
    est = HorizontalEstimator(pos_xy0=p[0])
    pe, _, std = run(est, t, p, a, 2, drop=drop)
    i0, i1, i2 = np.searchsorted(t, [4.99, 9.99, 12.0])
    assert std[i1] > 10 * std[i0]
    assert np.all(np.abs(pe - p)[i0:i1] <= 4 * std[i0:i1, None])
    assert std[i2] < 1.5 * std[i0]


def test_an_outlier_is_rejected_and_a_persistent_jump_is_finally_accepted() -> None:
    t = np.arange(0, 14, DT)
    p, _, a = np.full((len(t), 2), 1.0), None, np.zeros((len(t), 2))
    spike = np.zeros((len(t), 2))
    spike[300] = (5.0, -5.0)
    clean, _, _ = run(HorizontalEstimator(pos_xy0=(1.0, 1.0)), t, p, a, 3, drop=np.arange(len(t)) == 300)
    spiked, _, _ = run(HorizontalEstimator(pos_xy0=(1.0, 1.0)), t, p, a, 3, offset=spike)
    np.testing.assert_allclose(spiked, clean, atol=1e-12)
    # A jump that persists (a re-referenced receiver) is rejected at first, and followed in the end:
    # without accepted fixes the predicted std grows until the gate admits it
    jump = np.zeros((len(t), 2))
    jump[t >= 4.0] = (3.0, 0.0)
    pe, _, _ = run(HorizontalEstimator(pos_xy0=(1.0, 1.0)), t, p, a, 3, offset=jump)
    assert abs(pe[np.searchsorted(t, 4.5), 0] - 1.0) < 0.1
    assert abs(pe[-1, 0] - 4.0) < 0.1
    # With little process noise the gate stays narrow: the position is reset to it after reset_after_s
    cfg = HorizontalConfig(accel_noise_density=0.01)
    pe, _, _ = run(HorizontalEstimator(cfg, (1.0, 1.0)), t, p, a, 3, offset=jump)
    i_reset = np.searchsorted(t, 4.0 + cfg.reset_after_s)
    assert abs(pe[i_reset - 20, 0] - 1.0) < 0.5  # dead-reckoned, not jumped
    assert abs(pe[i_reset + 20, 0] - 4.0) < 0.1


def test_estimate_before_the_first_step_and_no_fix() -> None:
    est = HorizontalEstimator(pos_xy0=(2.0, -1.0))
    np.testing.assert_allclose(est.estimate().pos_xy_m, [2.0, -1.0])
    e = est.step(0.0, None, GnssSample(0.0, np.array([9.0, 9.0, 1.0]), "none", 99.0, 99.0))
    np.testing.assert_allclose(e.pos_xy_m, [2.0, -1.0])
    assert e.pos_std_m == pytest.approx(HorizontalConfig().init_pos_std_m)
    with pytest.raises(ValidationError, match="gate_sigma"):
        HorizontalConfig(gate_sigma=0.0)


_JIT_SCRIPT = """
import numpy as np
from uavctl.estimation import HorizontalEstimator
from uavctl.messages import GnssSample
rng = np.random.default_rng(8)
est = HorizontalEstimator()
out = []
for k in range(900):
    t = k * 0.01
    gnss = None
    if k % 10 == 0:
        jump = 3.0 if 300 <= k < 900 else 0.0  # rejected, then accepted by the reset after 5 s
        pos = np.array([jump + 0.02 * rng.normal(), 0.02 * rng.normal(), 1.0])
        gnss = GnssSample(t - 0.05, pos, "rtk_fixed", 0.02, 0.03)
    e = est.step(t, rng.normal(0.0, 0.1, 2), gnss)
    out += [*e.pos_xy_m, *e.vel_xy_mps, e.pos_std_m]
print(np.array(out).tobytes().hex())
"""


def test_compiled_kernels_equal_interpreted() -> None:
    # GIVEN predictions, late fixes, rejections and a reset: numba's kernels and NUMBA_DISABLE_JIT=1 agree
    compiled, interpreted = compiled_and_interpreted(_JIT_SCRIPT)
    assert compiled == interpreted


def test_a_reset_to_a_late_fix_carries_it_to_now() -> None:
    """At 2 m/s a fix taken 0.1 s ago lies 0.2 m behind: the reset after a persistent jump puts the
    position at the fix plus the distance flown since it was taken, not at the fix."""
    t = np.arange(0, 12, DT)
    p, _, a = cruise(t)
    cfg = HorizontalConfig(accel_noise_density=0.01)  # a narrow gate: the jump ends in a reset
    est = HorizontalEstimator(cfg, p[0])
    rng = np.random.default_rng(5)
    age, lag = 0.1, round(0.1 / DT)
    err = []
    for k, tk in enumerate(t):
        gnss = None
        if k % 10 == 0 and k >= lag:
            jump = 3.0 if tk >= 6.0 else 0.0  # the receiver re-referenced: a persistent 3 m step in x
            pos = np.array([p[k - lag, 0] + jump + rng.normal(0.0, 0.02), p[k - lag, 1], 1.0])
            gnss = GnssSample(float(tk - age), pos, "rtk_fixed", 0.02, 0.02)
        e = est.step(float(tk), a[k], gnss)
        err.append(e.pos_xy_m[0] - (p[k, 0] + (3.0 if tk >= 6.0 else 0.0)))
    i_reset = np.searchsorted(t, 6.0 + cfg.reset_after_s)
    assert abs(err[i_reset - 20]) > 1.0  # dead-reckoned through the jump until the reset
    assert max(abs(e) for e in err[i_reset + 10 : i_reset + 50]) < 0.05
