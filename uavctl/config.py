"""Shared base for every configuration block read from a scenario file.

All config classes derive from `Strict`: unknown keys are errors, values are frozen after
validation, ints/floats are not silently parsed from strings ("3" is rejected), and NaN and infinity are
not numbers (a NaN setpoint or an infinite start time would pass validation and break the flight).
"""

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field


class Strict(BaseModel):
    """A frozen pydantic model that forbids unknown keys."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False, defer_build=True)


class RatesConfig(Strict):
    """Loop and sensor rates in Hz. Each must divide the physics rate (checked by `period_ticks`).

    Defaults follow docs/design.md section 4, except the altitude estimator, which runs at 100 Hz as
    PX4 EKF2 does (it averages the IMU samples in between), keeping Python work per tick small.
    physics: [1, 10000] (MuJoCo's step at 10 kHz is 0.1 ms; a faster one only costs time).
    """

    physics: Annotated[int, Field(ge=1, le=10000)] = 1000
    imu: int = 500
    mag: int = 50
    attitude: int = 500
    estimator: int = 100
    height: int = 100
    position: int = 50
    baro: int = 50
    gnss: int = 10
    ultrasonic: int = 20
    log: int = 100

    def period_ticks(self, name: str) -> int:
        """Physics ticks between two updates of `name`; raises ValueError if the rate does not divide."""
        rate = getattr(self, name)
        if rate <= 0 or self.physics % rate != 0:
            raise ValueError(
                f"rates_hz.{name}: {rate} Hz does not divide the physics rate {self.physics} Hz "
                f"(allowed: a positive divisor of {self.physics})"
            )
        return self.physics // rate
