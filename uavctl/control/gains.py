"""Gain sets of the flight controllers, as plain validated data (the scenario's `controller:` block).

Every model is a frozen `Strict` pydantic model with units and ranges in its docstring and Field
ranges, so a bad value in a scenario is an error naming the field. The controllers copy the values
into plain floats when they are built: nothing here is touched in the per-step code.
`load_tuned_gains()` reads the gains that `uavctl tune` found (tuned_gains.yaml next to this file,
with the objective, guards and search each was tuned with); the models' defaults are those values
rounded, as tuned for models/quad_plus.xml (Ixx = Iyy = 0.0175 kg·m², 1.5 kg; attitude on 2026-12-17,
height and cruise on 2026-12-13), so a model built from scratch flies.
The attitude gains are in angular-acceleration units (torque = I·...), so they carry over to another
inertia passed to the controller.
"""

from __future__ import annotations

import functools
from importlib import resources
from typing import Annotated

import yaml
from pydantic import Field

from uavctl.config import Strict

Pos = Annotated[float, Field(gt=0.0)]
NonNeg = Annotated[float, Field(ge=0.0)]


class AttitudeLimits(Strict):
    """Output and setpoint limits shared by all attitude controllers.

    torque_max_rp_nm: roll and pitch torque limit, N·m, (0, 20]; about ±1.6 N·m of authority near
      hover on the 1.5 kg "+" frame (2 rotors × 8 N × 0.225 m, half of it kept for the collective).
    torque_max_yaw_nm: yaw torque limit, N·m, (0, 5]; the rotors' reaction torque gives about ±0.2.
    rate_limit_rp_rps, rate_limit_yaw_rps: the fastest a setpoint may move (ADRC, linear ADRC) or
      the largest body-rate setpoint (cascade PID), rad/s, (0, 20].
    """

    torque_max_rp_nm: Annotated[float, Field(gt=0.0, le=20.0)] = 1.5
    torque_max_yaw_nm: Annotated[float, Field(gt=0.0, le=5.0)] = 0.2
    rate_limit_rp_rps: Annotated[float, Field(gt=0.0, le=20.0)] = 3.5
    rate_limit_yaw_rps: Annotated[float, Field(gt=0.0, le=20.0)] = 2.0


class EsoInput(AttitudeLimits):
    """Limits (as AttitudeLimits) plus the model of the torque the ESO is told was applied.

    actuator_tau_s: first-order lag of the rotors, s, [0, 0.5]. The ESO's input is the limited
      torque command passed through this lag, i.e. the torque actually acting (docs/design.md section 5:
      τ = 0.03 s). 0 feeds the command itself, as the paper does; then the ESO attributes the lag
      to the disturbance, and cancelling it destabilizes the loop beyond ωc ≈ 12 rad/s here.
    """

    actuator_tau_s: Annotated[float, Field(ge=0.0, le=0.5)] = 0.03


class AdrcAxisGains(Strict):
    """Han's ADRC on one axis (eq. 13-15; docs/design.md section 8).

    r0: TD acceleration bound, rad/s², (0, 1e5]: a step of A rad is reached in 2·√(A/r0).
    h0_s: TD filter factor, s, (0, 1]; None uses the control period.
    k1: NLSEF angle gain, rad/s² per rad^α1, (0, 1e6]. k2: NLSEF rate gain, rad/s² per (rad/s)^α2, (0, 1e4].
    alpha1, alpha2: NLSEF exponents, (0, 2]; Han's form has 0 < α1 < 1 < α2.
    delta: NLSEF linear zone of fal, rad, (0, 1]. eso_delta: ESO linear zone of fal, rad, (0, 1].
    beta01 (1/s), beta02, beta03: ESO gains, > 0; None uses Han's 1/h, 1/(1.6 h^1.5), 1/(8.6 h^2.2)
      (≈150 rad/s of observer bandwidth at 500 Hz: noisy). The defaults put the linear zone at 32.5 rad/s
      (`adrc.eso_betas_for_bandwidth`).
    b0_scale: b0 = b0_scale / I, dimensionless, [0.1, 10]; 1 means the inertia is known.
    """

    r0: Annotated[float, Field(gt=0.0, le=1e5)] = 2.76
    h0_s: Annotated[float, Field(gt=0.0, le=1.0)] | None = 0.0371
    k1: Annotated[float, Field(gt=0.0, le=1e6)] = 34.9
    k2: Annotated[float, Field(gt=0.0, le=1e4)] = 144.0
    alpha1: Annotated[float, Field(gt=0.0, le=2.0)] = 0.385
    alpha2: Annotated[float, Field(gt=0.0, le=2.0)] = 1.23
    delta: Annotated[float, Field(gt=0.0, le=1.0)] = 0.00692
    eso_delta: Annotated[float, Field(gt=0.0, le=1.0)] = 0.01
    beta01: Pos | None = 97.5
    beta02: Pos | None = 317.0
    beta03: Pos | None = 1080.0
    b0_scale: Annotated[float, Field(ge=0.1, le=10.0)] = 1.0


class AdrcGains(EsoInput):
    """Han's ADRC attitude: `axis` is shared by roll, pitch and yaw (the paper uses the same gains on
    all channels); `roll`, `pitch`, `yaw`, when given, replace it on that axis. Limits and ESO input
    as EsoInput."""

    axis: AdrcAxisGains = AdrcAxisGains()
    roll: AdrcAxisGains | None = None
    pitch: AdrcAxisGains | None = None
    yaw: AdrcAxisGains | None = None

    def for_axis(self, i: int) -> AdrcAxisGains:
        """The gains of axis i (0 roll, 1 pitch, 2 yaw)."""
        return (self.roll, self.pitch, self.yaw)[i] or self.axis


class LinearAdrcAxisGains(Strict):
    """Gao's linear ADRC on one axis.

    omega_c: closed-loop bandwidth, rad/s, (0, 200]: kp = ωc², kd = 2ωc.
    omega_o: observer bandwidth, rad/s, (0, 1000]: ESO gains 3ωo, 3ωo², ωo³; at most 0.5/h
      for the discrete observer (checked when the controller is built), commonly 3-10 ωc.
    b0_scale: b0 = b0_scale / I, dimensionless, [0.1, 10].
    """

    omega_c: Annotated[float, Field(gt=0.0, le=200.0)] = 16.5
    omega_o: Annotated[float, Field(gt=0.0, le=1000.0)] = 101.0
    b0_scale: Annotated[float, Field(ge=0.1, le=10.0)] = 0.911


class LinearAdrcGains(EsoInput):
    """Linear ADRC attitude: `axis` shared by all axes, `roll`/`pitch`/`yaw` per-axis replacements.
    Limits and ESO input as EsoInput."""

    axis: LinearAdrcAxisGains = LinearAdrcAxisGains()
    roll: LinearAdrcAxisGains | None = None
    pitch: LinearAdrcAxisGains | None = None
    yaw: LinearAdrcAxisGains | None = None

    def for_axis(self, i: int) -> LinearAdrcAxisGains:
        """The gains of axis i (0 roll, 1 pitch, 2 yaw)."""
        return (self.roll, self.pitch, self.yaw)[i] or self.axis


class PidGains(Strict):
    """One PID loop (paper eq. 27 with e(k) the error and Kp, Ki, Kd the P, I, D gains).

    Continuous-time gains: the controller integrates e·dt and differentiates by /dt, so eq. 27's
    discrete Ki and Kd are ki·dt and kd/dt. Units are those of the loop: output per error (kp),
    per error·s (ki), per error/s (kd).
    kp, ki, kd: >= 0. d_cutoff_hz: first-order low-pass on the derivative, Hz, (0, 1000]; None: unfiltered.
    i_limit: bound on the integral term, output units, >= 0; None: only the output limit.
    """

    kp: NonNeg = 0.0
    ki: NonNeg = 0.0
    kd: NonNeg = 0.0
    d_cutoff_hz: Annotated[float, Field(gt=0.0, le=1000.0)] | None = None
    i_limit: NonNeg | None = None


class PidAttitudeGains(AttitudeLimits):
    """Cascade PID attitude (PX4 mc_att_control): angle P -> body-rate PID -> torque.

    angle_p_rp, angle_p_yaw: angle loop gains, 1/s (rad/s of rate setpoint per rad), (0, 100].
    rate_rp, rate_yaw: body-rate PIDs in angular-acceleration units (rad/s² per rad/s); the torque is
      I·output, so one set fits axes of different inertia. Limits as AttitudeLimits (the rate limits
      bound the body-rate setpoints).
    """

    angle_p_rp: Annotated[float, Field(gt=0.0, le=100.0)] = 4.96
    angle_p_yaw: Annotated[float, Field(gt=0.0, le=100.0)] = 3.0
    rate_rp: PidGains = PidGains(kp=20.5, ki=207.0, kd=0.734, d_cutoff_hz=5.06, i_limit=10.0)
    rate_yaw: PidGains = PidGains(kp=15.0, ki=5.0, kd=0.0, i_limit=5.0)


class HeightGains(Strict):
    """Three-loop height cascade (ArduPilot AC_PosControl z): height PD -> vertical-speed PI ->
    vertical-acceleration PID -> collective thrust.

    pos: height loop, m/s per m (kp, 1/s) and m/s per m/s (kd); ki should be 0 (the paper's PD).
    vel: vertical-speed loop, m/s² per m/s (kp, 1/s), per m (ki, 1/s²), per m/s² (kd, s).
    acc: vertical-acceleration loop, m/s² per m/s² (kp), per m/s (ki, 1/s), per m/s³ (kd, s); its
      output corrects the commanded acceleration, which is fed forward.
    vz_max_up_mps (0, 10], vz_max_down_mps (0, 10]: speed setpoint limits, m/s.
    az_max_mps2 (0, 20], az_min_mps2 [-9.81, 0): acceleration setpoint limits, m/s², up positive.
    thrust_min_n [0, 100), thrust_max_n (0, 100]: collective limits, N (4 rotors × 0..8 N).
    tilt_comp_max_rad (0, 1.4]: the tilt compensation 1/(cosφ·cosθ) stops growing beyond this tilt, rad.
    """

    pos: PidGains = PidGains(kp=2.0)
    vel: PidGains = PidGains(kp=6.0, ki=0.001, i_limit=3.0)
    acc: PidGains = PidGains(kp=0.5, ki=5.51, i_limit=3.0)
    vz_max_up_mps: Annotated[float, Field(gt=0.0, le=10.0)] = 2.5
    vz_max_down_mps: Annotated[float, Field(gt=0.0, le=10.0)] = 1.5
    az_max_mps2: Annotated[float, Field(gt=0.0, le=20.0)] = 5.0
    az_min_mps2: Annotated[float, Field(ge=-9.81, lt=0.0)] = -5.0
    thrust_min_n: Annotated[float, Field(ge=0.0, lt=100.0)] = 0.0
    thrust_max_n: Annotated[float, Field(gt=0.0, le=100.0)] = 32.0
    tilt_comp_max_rad: Annotated[float, Field(gt=0.0, le=1.4)] = 0.7854


class PositionGains(Strict):
    """Horizontal cruise: position P -> velocity PI -> desired acceleration -> tilt setpoints.

    pos_p: m/s per m, 1/s, (0, 20]. vel_p: m/s² per m/s, 1/s, (0, 50]. vel_i: m/s² per m, 1/s², [0, 50].
    vel_i_limit: bound on the integral term, m/s², [0, 10].
    vel_i_zone_m: the integral only runs within this distance of the setpoint, m, (0, 1000] (integral
      separation: far away it holds its value, so it does not wind up while accelerating and braking).
    vel_max_mps: horizontal speed limit, m/s, (0, 20].
    acc_max_mps2: horizontal acceleration limit, m/s², (0, 20]; 2 m/s² (about 11° of tilt) keeps the
      attitude commands within what the attitude loops follow quickly: Han's ADRC, whose tracking
      differentiator is tuned for 5° steps, takes 0.8 s for a 20° change, and with 4 m/s² the hold
      oscillated at ±22° after a 1 m GNSS jump (paper_fig5_jamming_hold, RTK back at 22.5 s).
    tilt_max_rad: tilt limit, rad, (0, 1.2].
    """

    pos_p: Annotated[float, Field(gt=0.0, le=20.0)] = 0.94
    vel_p: Annotated[float, Field(gt=0.0, le=50.0)] = 3.16
    vel_i: Annotated[float, Field(ge=0.0, le=50.0)] = 1.96
    vel_i_limit: Annotated[float, Field(ge=0.0, le=10.0)] = 2.0
    vel_i_zone_m: Annotated[float, Field(gt=0.0, le=1000.0)] = 0.28
    vel_max_mps: Annotated[float, Field(gt=0.0, le=20.0)] = 3.0
    acc_max_mps2: Annotated[float, Field(gt=0.0, le=20.0)] = 2.0
    tilt_max_rad: Annotated[float, Field(gt=0.0, le=1.2)] = 0.5236


GAIN_MODELS: dict[str, type[Strict]] = {
    "adrc": AdrcGains,
    "ladrc": LinearAdrcGains,
    "pid": PidAttitudeGains,
    "height": HeightGains,
    "position": PositionGains,
}
TUNED_GAINS_FILE = "tuned_gains.yaml"


def load_tuned_gains() -> dict[str, Strict]:
    """The gains in tuned_gains.yaml (written by `uavctl tune`), validated; keys as GAIN_MODELS.

    The file is read once per process; the models are frozen, the dict is a fresh copy each call.
    """
    return dict(_read_tuned_gains())


@functools.cache
def _read_tuned_gains() -> dict[str, Strict]:
    text = resources.files("uavctl.control").joinpath(TUNED_GAINS_FILE).read_text(encoding="utf-8")
    # our own file: libyaml's C loader (safe, 10x faster than the pure-Python one; every run reads this file)
    data = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    return {key: model.model_validate(data[key]["gains"]) for key, model in GAIN_MODELS.items()}
