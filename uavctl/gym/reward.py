"""The reward: minus a weighted cost of tracking error, effort and jitter against the scenario's setpoints.

Per control step of length Δt (s):

    r = −Δt·(w_att·|e_att|² + w_alt·e_z² + w_pos·|e_xy|² + w_effort·|a/a_max|²) − w_jitter·|Δa/a_max|²

e_att (rad, each angle wrapped to [−π, π): squared, either end may be open) is the true attitude minus
guidance's attitude setpoint (the scenario's schedule, or the position loop's command when it holds or flies a
route); e_z (m) the true height minus the altitude setpoint; e_xy (m) the horizontal position error, counted
only where the scenario holds a position or flies waypoints. a is the action, a_max the bound of its space on
each axis; Δa its change from the previous step. The tracking terms are integrated over time (Δt), so a return
does not depend on the control rate; the jitter term is per step. A crash or divergence costs w_crash per
second of the flight it cuts off, so ending early is never a way to stop paying.

The reward reads the true state, as the flight metrics do: it is the environment's judgement of the flight,
not something the agent observes.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from uavctl.config import Strict
from uavctl.flight import Flight

NonNeg = Annotated[float, Field(ge=0.0)]


class RewardWeights(Strict):
    """Weights of the reward's terms (each >= 0); units make each term a cost per second (or per step)."""

    attitude: NonNeg = 100.0  # per rad² per second
    altitude: NonNeg = 1.0  # per m² per second
    position: NonNeg = 1.0  # per m² per second (only where a position is held)
    effort: NonNeg = 0.01  # per normalised action² per second
    jitter: NonNeg = 0.01  # per normalised action change² per step
    crash: NonNeg = 100.0  # per second of flight lost to a crash or divergence


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [−π, π) (numpy's floored %, elementwise)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def step_reward(
    w: RewardWeights,
    flight: Flight,
    dt_s: float,
    action_n: np.ndarray,
    prev_action_n: np.ndarray,
) -> tuple[float, dict[str, float]]:
    """The reward of the step just flown, and its terms (costs, >= 0). `action_n` is a/a_max."""
    truth = flight.plant.truth()
    bus = flight.bus
    e_att = _wrap(truth.euler_rad - flight.guidance.reference)
    e_z = float(truth.pos_w[2]) - bus.z_sp
    e_xy = truth.pos_w[:2] - bus.sp_xy if flight.position_mode else np.zeros(2)
    terms = {
        "attitude": dt_s * w.attitude * float(e_att @ e_att),
        "altitude": dt_s * w.altitude * e_z * e_z,
        "position": dt_s * w.position * float(e_xy @ e_xy),
        "effort": dt_s * w.effort * float(action_n @ action_n),
        "jitter": w.jitter * float((action_n - prev_action_n) @ (action_n - prev_action_n)),
    }
    cost = sum(terms.values())
    # A non-finite state ends the flight as diverged; its cost is the crash penalty, not an infinite step.
    return (-cost if math.isfinite(cost) else 0.0), terms


def crash_penalty(w: RewardWeights, duration_s: float, outcome_time_s: float) -> float:
    """The cost of the flight time a crash or divergence cut off (s lost × w_crash)."""
    return w.crash * max(0.0, duration_s - outcome_time_s)
