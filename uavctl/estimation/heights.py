"""Height observations: barometer, GNSS/RTK and ultrasonic samples as `HeightSample`; the reference.

Every height is the world z of the body origin, with flat ground at z = 0. The active height
reference is chosen by priority, as PX4's EKF2_HGT_REF fallback does: the ultrasonic near the
ground, then RTK with a fix, then the barometer, then m-level GNSS (unbiased but noisier than the
barometer over seconds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated

import numpy as np
from pydantic import Field

from uavctl.config import Strict
from uavctl.messages import BaroSample, GnssSample, HeightSample, HeightSource, RangeSample

SOURCE_PRIORITY: tuple[HeightSource, ...] = ("ultrasonic", "rtk", "baro", "gnss")
"""Height reference priority, first wins."""

UNBIASED_SOURCES: frozenset[str] = frozenset({"ultrasonic", "rtk", "gnss"})
"""Sources that measure z itself; the barometer measures z plus a bias."""

BARO_SIGMA_M = 0.3  # m, MS5611 1-sigma (docs/design.md section 5; the real log shows 0.27-0.33 m)
RANGE_NOISE_FLOOR_M = 0.01  # m, HC-SR04 1-sigma at zero range (docs/design.md section 5)
RANGE_NOISE_FRAC = 0.01  # ultrasonic 1-sigma growth per metre of range (1 %)


class ReferenceConfig(Strict):
    """When a source counts as available for the height reference."""

    ultrasonic_max_height_m: Annotated[float, Field(gt=0.0, le=10.0)] = 3.5
    """m, the ultrasonic is the reference only below this height (sensor valid to 4 m); (0, 10]."""
    source_timeout_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.5
    """s, a source without a sample for this long is lost; (0, 10]."""


def from_baro(sample: BaroSample, sigma_m: float = BARO_SIGMA_M) -> HeightSample:
    """The barometric height as a "baro" observation (z + baro bias) with the assumed 1-sigma."""
    return HeightSample(sample.t_s, "baro", sample.height_m, sigma_m)


def from_gnss(sample: GnssSample) -> HeightSample | None:
    """The receiver's height: "rtk" with an RTK fix, "gnss" at m level, None without a fix."""
    if sample.fix == "rtk_fixed":
        source: HeightSource = "rtk"
    elif sample.fix == "gnss":
        source = "gnss"
    else:
        return None
    return HeightSample(sample.t_s, source, float(sample.pos_w[2]), sample.sigma_v_m)


def from_range(
    sample: RangeSample,
    roll_rad: float,
    pitch_rad: float,
    site_z_b_m: float,
    noise_floor_m: float = RANGE_NOISE_FLOOR_M,
    noise_frac: float = RANGE_NOISE_FRAC,
) -> HeightSample:
    """Body-origin height from a range along body -z over flat ground, with the *estimated* tilt.

    With R = Rz(ψ)Ry(θ)Rx(φ) the ray R·(0, 0, -1) falls at cosφ·cosθ = R[2,2] to the vertical, so the
    site is range·cosφ·cosθ above the ground; the site sits at (0, 0, site_z_b) in the body, which
    puts it (R·p_site)_z = site_z_b·cosφ·cosθ above the origin. Hence
    z = (range − site_z_b)·cosφ·cosθ; for the model's site 6 cm below the origin, level, z = range + 0.06.
    """
    cc = math.cos(roll_rad) * math.cos(pitch_rad)
    z = (sample.range_m - site_z_b_m) * cc
    sigma = (noise_floor_m + noise_frac * sample.range_m) * cc
    return HeightSample(sample.t_s, "ultrasonic", z, sigma)


class RangeToHeight:
    """`from_range` with the rangefinder's mounting and noise fixed: call with (sample, euler_rad)."""

    def __init__(
        self,
        site_z_b_m: float,
        noise_floor_m: float = RANGE_NOISE_FLOOR_M,
        noise_frac: float = RANGE_NOISE_FRAC,
    ) -> None:
        """`site_z_b_m`: m, the rangefinder site's z in the body frame (the model's sonar: -0.06)."""
        self._site_z = site_z_b_m
        self._floor = noise_floor_m
        self._frac = noise_frac

    def __call__(self, sample: RangeSample, euler_rad: np.ndarray) -> HeightSample:
        roll, pitch, _ = euler_rad.tolist()
        return from_range(sample, roll, pitch, self._site_z, self._floor, self._frac)


class ReferenceSelector:
    """Remembers when each source last delivered and picks the active reference by priority."""

    def __init__(self, config: ReferenceConfig | None = None) -> None:
        cfg = config or ReferenceConfig()
        self._timeout = cfg.source_timeout_s  # the config is frozen: read once
        self._us_max = cfg.ultrasonic_max_height_m
        self._last_t: dict[str, float] = {}
        self._last_z: dict[str, float] = {}

    def clear(self) -> None:
        """Forget every source (on reset)."""
        self._last_t.clear()
        self._last_z.clear()

    def note(self, sample: HeightSample) -> None:
        """Record that `sample` arrived."""
        self._last_t[sample.source] = sample.t_s
        self._last_z[sample.source] = sample.z_m

    def newest_of_active(self, t_s: float, heights: Sequence[HeightSample]) -> tuple[HeightSource, HeightSample | None]:
        """Note `heights`, then return the active source and its newest sample among them (if any)."""
        if not heights:
            return self.active(t_s), None
        last_t, last_z = self._last_t, self._last_z
        for t, source, z, _ in heights:  # note(sample)
            last_t[source] = t
            last_z[source] = z
        source = self.active(t_s)
        for sample in reversed(heights):
            if sample.source == source:
                return source, sample
        return source, None

    def active(self, t_s: float, healthy: dict[str, bool] | None = None) -> HeightSource:
        """The highest-priority available (and healthy, if `healthy` is given) source, or "none".

        A source is available if it delivered within the timeout and, for the ultrasonic, reads low enough.
        """
        last_t, timeout = self._last_t, self._timeout
        for source in SOURCE_PRIORITY:
            last = last_t.get(source)
            if last is None or t_s - last > timeout:
                continue
            if source == "ultrasonic" and not self._last_z[source] <= self._us_max:
                continue
            if healthy is None or healthy[source]:
                return source
        return "none"
