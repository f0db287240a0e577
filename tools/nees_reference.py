"""What a consistent altitude EKF scores on the campaign's NEES metric, flight by flight.

The truth is drawn from the EKF's own model (white jerk into az, accelerometer = az + b3 + white noise, b3 a
random walk; RTK at 10 Hz, ultrasonic at 25 Hz and barometer at 50 Hz with the sigmas the EKF is told), so
the filter is consistent by construction; each "flight" is 7 s after a 1 s rest, as a campaign flight after
its hold. The per-flight fraction of steps with the (z, vz) NEES inside the 95 % chi2(2) band
(uavctl/estimator_metrics.py) then scatters widely around 0.95, because the errors are correlated over a
second or more and a 7 s flight holds only a few independent samples of them:

    python tools/nees_reference.py [--flights 100]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from uavctl.estimation.altitude_ekf import AltitudeEkf
from uavctl.estimator_metrics import NEES2_BAND
from uavctl.messages import HeightSample
from uavctl.rng import stream

DT = 0.01  # s, the estimator step
REST_S = 1.0  # s, at rest first (the EKF's at-rest alignment)
FLIGHT_S = 8.0
# (source, period in steps, 1-sigma m): what the flight's sensors deliver (uavctl/sensors.py defaults)
SOURCES = (("rtk", 10, 0.02), ("ultrasonic", 4, 0.04), ("baro", 2, 0.3))


def flight(seed: int) -> tuple[float, float]:
    """(fraction of steps inside the band, mean NEES) of one flight drawn from the EKF's model."""
    rng = stream(seed, "nees_reference")
    ekf = AltitudeEkf()
    cfg = ekf.config
    ekf.reset(3.0)
    z, vz, az = 3.0, 0.0, 0.0
    b3 = rng.normal(0.0, cfg.init_accel_bias_std_mps2)
    b1 = rng.normal(0.0, cfg.init_baro_bias_std_m)
    # one step of the white-jerk triple [z, vz, az] (the EKF's Q) as a Cholesky factor
    q = cfg.jerk_psd * np.array([[DT**5 / 20, DT**4 / 8, DT**3 / 6], [DT**4 / 8, DT**3 / 3, DT**2 / 2],
                                 [DT**3 / 6, DT**2 / 2, DT]])
    chol = np.linalg.cholesky(q)
    nees = []
    for k in range(round(FLIGHT_S / DT)):
        t = k * DT
        if t > REST_S:
            w = chol @ rng.normal(size=3)
            z, vz, az = z + vz * DT + 0.5 * az * DT * DT + w[0], vz + az * DT + w[1], az + w[2]
            b3 += rng.normal(0.0, cfg.accel_bias_rw * math.sqrt(DT))
        heights = [HeightSample(t, src, z + (b1 if src == "baro" else 0.0) + rng.normal(0.0, sigma), sigma)
                   for src, period, sigma in SOURCES if k % period == 0]
        est = ekf.step(t, az + b3 + rng.normal(0.0, cfg.accel_noise_mps2), heights)
        if t >= REST_S:
            e = np.array([est.z_m - z, est.vz_mps - vz])
            nees.append(float(e @ np.linalg.solve(ekf.covariance[:2, :2], e)))
    n = np.array(nees)
    return float(np.mean((n >= NEES2_BAND[0]) & (n <= NEES2_BAND[1]))), float(np.mean(n))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=100)
    args = ap.parse_args()
    res = np.array([flight(seed) for seed in range(args.flights)])
    inside = res[:, 0]
    print(f"{args.flights} flights of a consistent EKF: fraction inside the band pooled {inside.mean():.3f}, "
          f"mean NEES {res[:, 1].mean():.2f} (chi2(2): 2); per flight lowest {inside.min():.3f}, "
          f"5th percentile {np.percentile(inside, 5):.3f}, below 0.9: {np.mean(inside < 0.9):.0%} of flights")


if __name__ == "__main__":
    main()
