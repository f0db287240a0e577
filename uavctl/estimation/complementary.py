"""Third-order complementary height filter: the baseline the paper compares its EKF with.

ArduPilot's old AP_InertialNav (z axis): the world vertical acceleration is integrated twice, and
the height error e = z_ref − z feeds back through gains k1 = 3/τ, k2 = 3/τ², k3 = 1/τ³ into the
height, the speed and an accelerometer correction, placing all three poles at s = −1/τ. The
height reference is the same priority source the EKF uses (ultrasonic → RTK → baro → GNSS).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Annotated

from pydantic import Field

from uavctl.config import Strict
from uavctl.estimation.heights import SOURCE_PRIORITY, ReferenceConfig, ReferenceSelector
from uavctl.messages import AltitudeEstimate, HeightSample, HeightSource
from uavctl.registry import settings

# "accel" False: the step had no accelerometer data (an IMU gap, a frozen accelerometer), az is not measured
_ALL_HEALTHY = {**dict.fromkeys(SOURCE_PRIORITY, True), "accel": True}
_NO_ACCEL = {**_ALL_HEALTHY, "accel": False}


class ComplementaryConfig(Strict):
    """Complementary filter parameters."""

    tau_s: Annotated[float, Field(gt=0.0, le=100.0)] = 5.0
    """s, the filter's time constant (ArduPilot INAV_TC_Z default 5 s); (0, 100]."""
    align_s: Annotated[float, Field(ge=0.0, le=60.0)] = 1.0
    """s, after `reset` the vehicle is at rest this long, as for the EKF; 0 disables; [0, 60]."""
    reference: ReferenceConfig = ReferenceConfig()
    """Which sources count as available for the height reference."""


class ComplementaryFilter:
    """The complementary filter the paper compares its EKF with (the AltitudeEstimator protocol:
    `step(t_s, accel_up_mps2, heights)`, `reset(z0)`). It carries no covariance: its stds are NaN.
    """

    kind = "complementary"
    sensor_names: tuple[str, ...] = SOURCE_PRIORITY

    def __init__(self, params: ComplementaryConfig | Mapping | None = None, **kwargs: object) -> None:
        """`params`: the settings (or a mapping of them; None: defaults), as for any plug-in (docs/plugins.md)."""
        self.config = cfg = settings(ComplementaryConfig, params, "ComplementaryFilter")
        tau = cfg.tau_s
        self._k1, self._k2, self._k3 = 3.0 / tau, 3.0 / tau**2, 1.0 / tau**3
        self._ref = ReferenceSelector(cfg.reference)
        self.reset(0.0)

    def reset(self, z0: float) -> None:
        """Start again at height z0 (m), at rest."""
        self._pos_base = z0
        self._pos_corr = 0.0
        self._vel = 0.0
        self._acc_corr = 0.0
        self._err = 0.0
        self._t: float | None = None
        self._align_until: float | None = None
        self._align_acc = [0.0, 0]  # sum, count
        self._align_z = [0.0, 0]
        self._ref.clear()
        # the health of every estimate, with and without accelerometer data (fresh dicts per reset; an estimate
        # holds one of them, as the EKF's hold its health until it changes)
        self._healthy, self._no_accel = dict(_ALL_HEALTHY), dict(_NO_ACCEL)
        self._est = AltitudeEstimate(0.0, z0, 0.0, 0.0, math.nan, math.nan, "none", self._healthy)

    def estimate(self) -> AltitudeEstimate:
        """The latest estimate (at z0 before the first step)."""
        return self._est

    def step(self, t_s: float, accel_up_mps2: float | None, heights: Sequence[HeightSample]) -> AltitudeEstimate:
        """Integrate the acceleration to t_s, then correct with the active source's latest height."""
        source, new_ref = self._ref.newest_of_active(t_s, heights)

        t_last = self._t
        if t_last is None:
            self._align_until = t_s + self.config.align_s if self.config.align_s > 0.0 else None
            dt = 0.0
        else:
            dt = t_s - t_last
            dt = 0.0 if dt < 0.0 else dt  # max(dt, 0.0), NaN and -0.0 included
        self._t = t_s
        has_accel = accel_up_mps2 is not None
        acc = accel_up_mps2 if has_accel else 0.0

        if self._align_until is not None:
            if t_s <= self._align_until:
                self._est = self._align(t_s, accel_up_mps2, new_ref, source)
                return self._est
            self._end_alignment()

        # AP_InertialNav::update: velocity increase from the corrected acceleration, then the
        # trapezoidal height step (on locals: this runs at the estimator rate).
        acc_corr, vel, pos_corr = self._acc_corr, self._vel, self._pos_corr
        dv = (acc + acc_corr) * dt if has_accel else acc_corr * dt
        pos_base = self._pos_base + (vel + 0.5 * dv) * dt
        vel += dv
        # The height error is refreshed when the reference delivers and held in between (as the
        # original holds the baro error between baro samples); it is zero with no reference.
        if source == "none":
            self._err = 0.0
        elif new_ref is not None:
            self._err = new_ref.z_m - (pos_base + pos_corr)
        e = self._err
        acc_corr += e * self._k3 * dt
        vel += e * self._k2 * dt
        pos_corr += e * self._k1 * dt
        self._acc_corr, self._vel, self._pos_corr, self._pos_base = acc_corr, vel, pos_corr, pos_base
        self._est = est = AltitudeEstimate(
            t_s, pos_base + pos_corr, vel, acc + acc_corr, math.nan, math.nan, source,
            self._healthy if has_accel else self._no_accel,
        )
        return est

    def _align(
        self, t_s: float, accel_up: float | None, new_ref: HeightSample | None, source: HeightSource
    ) -> AltitudeEstimate:
        """At-rest alignment (not in AP_InertialNav, given so the comparison with the EKF is fair):
        average the accelerometer (its reading at rest is its bias) and the reference height."""
        if accel_up is not None:
            self._align_acc[0] += accel_up
            self._align_acc[1] += 1
        if new_ref is not None:
            self._align_z[0] += new_ref.z_m
            self._align_z[1] += 1
        z = self._align_z[0] / self._align_z[1] if self._align_z[1] else self._pos_base
        return AltitudeEstimate(t_s, z, 0.0, 0.0, math.nan, math.nan, source, self._healthy)

    def _end_alignment(self) -> None:
        """Start the filter from the alignment averages: bias-corrected accelerometer, mean height."""
        self._align_until = None
        if self._align_acc[1]:
            self._acc_corr = -self._align_acc[0] / self._align_acc[1]
        if self._align_z[1]:
            self._pos_base = self._align_z[0] / self._align_z[1]
        self._pos_corr = 0.0
        self._vel = 0.0
