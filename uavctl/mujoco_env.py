"""MuJoCo as uavctl imports it: without its OpenGL stack, and with its warnings as Python warnings.

- uavctl never renders with MuJoCo (the Rerun viewer draws the flight), so MUJOCO_GL defaults to
  "disable": importing mujoco then skips glfw and its renderer (about 0.3 s).
- MuJoCo's default warning handler prints each warning and appends it to MUJOCO_LOG.TXT in the current
  folder (the user's, wherever uavctl is run). Installing a handler with `mujoco.set_mju_user_warning`
  replaces both: a warning becomes a `MujocoWarning`, shown once per message by Python's default filter
  (the "Time = ..." MuJoCo appends is cut, so that a diverging flight does not print one per step). A
  flight that goes unstable is still a result: the plant reports it (NaN state, crash), not this handler.
"""

from __future__ import annotations

import os
import warnings

import numpy as np

os.environ.setdefault("MUJOCO_GL", "disable")

import mujoco  # after MUJOCO_GL is set


class MujocoWarning(RuntimeWarning):
    """A warning from MuJoCo's C library (a NaN or huge state, a too-small buffer, ...)."""


def _warn(message: str) -> None:
    warnings.warn(f"MuJoCo: {message.split(' Time = ')[0]}", MujocoWarning, stacklevel=2)


mujoco.set_mju_user_warning(_warn)

def principal_axes(model: mujoco.MjModel, body_id: int) -> np.ndarray:
    """R (3x3) whose column i is the body's principal inertia axis i in body axes (MuJoCo's body_iquat)."""
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[body_id])
    return rot.reshape(3, 3)


def body_inertia_diag(model: mujoco.MjModel, body_id: int) -> np.ndarray:
    """(3,) kg·m², the diagonal Ixx, Iyy, Izz of the body's inertia about its CoM in body axes:
    diag(R·diag(I_principal)·Rᵀ), MuJoCo storing the principal moments in the frame body_iquat."""
    r = principal_axes(model, body_id)
    return np.diag(r @ np.diag(model.body_inertia[body_id]) @ r.T).copy()


__all__ = ["MujocoWarning", "body_inertia_diag", "mujoco", "principal_axes"]
