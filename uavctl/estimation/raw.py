""" "No filter": what a drone flying on raw data sees.

The height is the latest sample of the highest-priority available source, the vertical speed
its finite difference over consecutive samples of that source, the acceleration the mean
accelerometer reading. Stds are the sample's own sigma and what the difference makes of it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from uavctl.config import Strict
from uavctl.estimation.heights import SOURCE_PRIORITY, ReferenceConfig, ReferenceSelector
from uavctl.messages import AltitudeEstimate, HeightSample
from uavctl.registry import settings

_ALL_HEALTHY = dict.fromkeys(SOURCE_PRIORITY, True)


class RawConfig(Strict):
    """Raw-data estimator parameters."""

    reference: ReferenceConfig = ReferenceConfig()
    """Which sources count as available for the height reference."""


class RawHeight:
    """The raw data the paper plots beside its filters: the active reference's latest height, unfiltered
    (the AltitudeEstimator protocol: `step(t_s, accel_up_mps2, heights)`, `reset(z0)`)."""

    kind = "raw"
    sensor_names: tuple[str, ...] = SOURCE_PRIORITY

    def __init__(self, params: RawConfig | Mapping | None = None, **kwargs: object) -> None:
        """`params`: the settings (or a mapping of them; None: defaults), as for any plug-in (docs/plugins.md)."""
        self.config = settings(RawConfig, params, "RawHeight")
        self._ref = ReferenceSelector(self.config.reference)
        self.reset(0.0)

    def reset(self, z0: float) -> None:
        """Start again at height z0 (m), at rest."""
        self._z = z0
        self._vz = 0.0
        self._az = 0.0
        self._z_std = math.nan
        self._vz_std = math.nan
        self._last: HeightSample | None = None
        self._ref.clear()
        self._healthy = dict(_ALL_HEALTHY)  # every estimate's health (a fresh dict per reset)
        self._est = AltitudeEstimate(0.0, z0, 0.0, 0.0, math.nan, math.nan, "none", self._healthy)

    def estimate(self) -> AltitudeEstimate:
        """The latest estimate (at z0 before the first step)."""
        return self._est

    def step(self, t_s: float, accel_up_mps2: float | None, heights: Sequence[HeightSample]) -> AltitudeEstimate:
        """Take the newest sample of the active source; hold the last values when none arrived."""
        source, new = self._ref.newest_of_active(t_s, heights)
        if new is not None:
            last = self._last
            if last is not None and last.source == new.source and new.t_s > last.t_s:
                dt = new.t_s - last.t_s
                self._vz = (new.z_m - last.z_m) / dt
                self._vz_std = math.sqrt(last.sigma_m**2 + new.sigma_m**2) / dt
            self._z, self._z_std, self._last = new.z_m, new.sigma_m, new
        if accel_up_mps2 is not None:
            self._az = accel_up_mps2
        self._est = est = AltitudeEstimate(
            t_s, self._z, self._vz, self._az, self._z_std, self._vz_std, source, self._healthy
        )
        return est
