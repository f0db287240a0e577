"""A custom attitude controller: LQR on each axis's double integrator, as a uavctl plug-in.

Each axis is modelled as a double integrator, angle error e and its rate ė with the angular acceleration u
as input: x_{k+1} = A x_k + B u_k, A = [[1, dt], [0, 1]], B = [[dt²/2], [dt]]. The discrete LQR gain
K = (R + BᵀPB)⁻¹ BᵀPA, with P from the discrete algebraic Riccati equation, minimizes Σ xᵀQx + uᵀRu;
the torque is τ = I·(−K x), clipped to the limits. The model ignores the rotors' lag (about 0.03 s) and
the coupling between axes, and there is no integral action: a steady disturbance leaves an offset.
The Euler-angle rates are taken as the body rates (exact in level flight, close for small tilts).

Use it as `controller.attitude: examples.lqr_controller:Lqr` (run from the repository root) with its
settings under `controller.params`, or register it: `ATTITUDE_CONTROLLERS.register("lqr", Lqr)`.

`LqrMany` is the same law for n vehicles at once (the vectorized protocol, docs/plugins.md): a lockstep batch
flies all of its vehicles with one call per attitude tick. Its arithmetic is elementwise numpy only, so a
vehicle's torque does not depend on which other vehicles share the call. Its yaw wrap e − 2π·round(e/2π) is
numpy's, where `Lqr` takes `math.remainder` (they can differ in the last bit near ±π), so the two are not
bit for bit the same controller.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.linalg import solve_discrete_are

from uavctl.control.attitude import AttitudeEstimates
from uavctl.messages import AttitudeEstimate

# Continuous-time equivalent: natural frequency (q_angle/r)^(1/4) = 10 rad/s, damping ratio about 0.9.
DEFAULTS = {"q_angle": 1.0e4, "q_rate": 130.0, "r": 1.0, "torque_max_rp_nm": 1.5, "torque_max_yaw_nm": 0.2}


def _settings(params: Mapping[str, Any], dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The LQR gain K = [k_angle, k_rate] and the torque limits (3,), N·m, from the params."""
    unknown = set(params) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown params {sorted(unknown)}; allowed: {sorted(DEFAULTS)}")
    p = {**DEFAULTS, **params}
    a = np.array([[1.0, dt_s], [0.0, 1.0]])
    b = np.array([[0.5 * dt_s * dt_s], [dt_s]])
    q, r = np.diag([p["q_angle"], p["q_rate"]]), np.array([[p["r"]]])
    pp = solve_discrete_are(a, b, q, r)
    gain = (np.linalg.solve(r + b.T @ pp @ b, b.T @ pp @ a)).ravel()
    return gain, np.array([p["torque_max_rp_nm"], p["torque_max_rp_nm"], p["torque_max_yaw_nm"]])


class Lqr:
    """Per-axis discrete LQR on the attitude estimate; params: q_angle, q_rate, r, torque limits (N·m)."""

    def __init__(
        self, *, dt_s: float, inertia_kg_m2: np.ndarray, mass_kg: float, params: Mapping[str, Any], **kwargs: Any
    ) -> None:
        self.gain, self.limit = _settings(params, dt_s)
        self.inertia = np.asarray(inertia_kg_m2, dtype=float)

    def reset(self) -> None:
        """Nothing to forget: the law is static."""

    def update(self, setpoint_rad: np.ndarray, att: AttitudeEstimate) -> np.ndarray:
        """Roll, pitch, yaw setpoints (rad) -> body torque (3,), N·m."""
        e = att.euler_rad - setpoint_rad
        e[2] = math.remainder(e[2], 2.0 * math.pi)  # yaw error wrapped to [-π, π]
        u = -(self.gain[0] * e + self.gain[1] * att.omega_b)
        return np.clip(self.inertia * u, -self.limit, self.limit)


class LqrMany:
    """`Lqr` for n vehicles in one call (docs/plugins.md, the vectorized protocol): the gain is the same for
    all (one dt and params), the inertias are each vehicle's (row j of `inertia_kg_m2`, (n, 3))."""

    vectorized = True

    def __init__(
        self, *, dt_s: float, inertia_kg_m2: np.ndarray, mass_kg: np.ndarray, params: Mapping[str, Any],
        **kwargs: Any,
    ) -> None:
        self.gain, self.limit = _settings(params, dt_s)
        self.inertia = np.asarray(inertia_kg_m2, dtype=float)  # (n, 3)

    def reset(self) -> None:
        """Nothing to forget: the law is static."""

    def update_many(self, rows: np.ndarray, setpoint_rad: np.ndarray, att: AttitudeEstimates) -> np.ndarray:
        """Vehicles `rows`: setpoints (n, 3) rad and their estimates -> body torques (n, 3), N·m."""
        e = att.euler_rad - setpoint_rad
        e[:, 2] -= 2.0 * math.pi * np.round(e[:, 2] / (2.0 * math.pi))  # yaw error wrapped to [-π, π]
        u = -(self.gain[0] * e + self.gain[1] * att.omega_b)
        return np.clip(self.inertia[rows] * u, -self.limit, self.limit)
