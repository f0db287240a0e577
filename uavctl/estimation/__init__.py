"""State estimation from measurements only: attitude (AHRS), height (EKF, complementary, raw), horizontal.

Every altitude estimator follows one protocol, called at the estimator rate (100 Hz by default):
`step(t_s, accel_up_mps2, heights) -> AltitudeEstimate` with the mean AHRS vertical acceleration
since the last step (None without IMU data) and the height samples that arrived since then, and
`reset(z0)`; `estimate()` returns the latest estimate. `make_altitude_estimator(kind, config)`
builds one by name, `make_altitude_estimators(config, z0)` all three side by side.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, Protocol

from uavctl.estimation.altitude_ekf import AltitudeEkf, EkfConfig
from uavctl.estimation.attitude import Ahrs, AhrsConfig, TruthAttitude, make_ahrs
from uavctl.estimation.complementary import ComplementaryConfig, ComplementaryFilter
from uavctl.estimation.heights import RangeToHeight, ReferenceConfig
from uavctl.estimation.horizontal import HorizontalConfig, HorizontalEstimator
from uavctl.estimation.raw import RawConfig, RawHeight
from uavctl.messages import AltitudeEstimate, HeightSample

AltitudeKind = Literal["ekf", "complementary", "raw"]

__all__ = [
    "Ahrs",
    "AhrsConfig",
    "AltitudeEkf",
    "AltitudeEstimator",
    "AltitudeKind",
    "ComplementaryConfig",
    "ComplementaryFilter",
    "EkfConfig",
    "HorizontalConfig",
    "HorizontalEstimator",
    "RangeToHeight",
    "RawConfig",
    "RawHeight",
    "ReferenceConfig",
    "TruthAttitude",
    "make_ahrs",
    "make_altitude_estimator",
    "make_altitude_estimators",
]


class AltitudeEstimator(Protocol):
    """What the flight loop calls on any altitude estimator."""

    kind: str
    sensor_names: tuple[str, ...]

    def reset(self, z0: float) -> None: ...

    def estimate(self) -> AltitudeEstimate: ...

    def step(
        self, t_s: float, accel_up_mps2: float | None, heights: Sequence[HeightSample]
    ) -> AltitudeEstimate: ...


_KINDS: dict[str, tuple[type, type]] = {
    "ekf": (AltitudeEkf, EkfConfig),
    "complementary": (ComplementaryFilter, ComplementaryConfig),
    "raw": (RawHeight, RawConfig),
}


def make_altitude_estimator(
    kind: str, config: EkfConfig | ComplementaryConfig | RawConfig | None = None
) -> AltitudeEstimator:
    """The altitude estimator `kind` ("ekf", "complementary" or "raw") with `config` (defaults if None)."""
    if kind not in _KINDS:
        raise ValueError(f"estimator kind {kind!r} is unknown (allowed: {', '.join(_KINDS)})")
    cls, cfg_cls = _KINDS[kind]
    if config is not None and not isinstance(config, cfg_cls):
        raise TypeError(f"estimator kind {kind!r} takes a {cfg_cls.__name__}, not {type(config).__name__}")
    return cls(config)


class EstimatorConfigs(Protocol):
    """What `make_altitude_estimators` reads (the scenario's estimator section has these fields)."""

    @property
    def ekf(self) -> EkfConfig: ...

    @property
    def complementary(self) -> ComplementaryConfig: ...


def make_altitude_estimators(config: EstimatorConfigs, z0: float) -> dict[str, AltitudeEstimator]:
    """The EKF, the complementary filter and the raw estimator, each reset to height z0 (m)."""
    out: dict[str, AltitudeEstimator] = {
        "ekf": AltitudeEkf(config.ekf),
        "complementary": ComplementaryFilter(config.complementary),
        "raw": RawHeight(),
    }
    for est in out.values():
        est.reset(z0)
    return out
