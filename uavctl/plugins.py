"""Building attitude controllers and altitude estimators by name, checked before the flight (docs/plugins.md).

Each part is constructed with the documented keywords and given one dry call on a second instance (the
flight's own instance is untouched): a class that cannot be built, lacks a method or returns the wrong
shape is a `PluginError` naming it before anything flies. A plug-in (any class that is not a built-in) is
also wrapped so that an exception or a wrong shape during the flight is a `PluginError` too, which the
flight records as the outcome `error`; the built-ins are called directly, at no cost.

A vectorized attitude controller (`vectorized = True`) serves n vehicles in one instance from (n, ...)
arrays: `VectorizedController` checks its calls, and a flight flies one row of it (`VectorRow`), alone
(n = 1) or in a lockstep group's shared instance (uavctl.lockstep.group), with the same calls.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from uavctl.control.attitude import AttitudeEstimates
from uavctl.messages import AltitudeEstimate, AttitudeEstimate, HeightSample
from uavctl.registry import ALTITUDE_ESTIMATORS, ATTITUDE_CONTROLLERS, TRUTH, PluginError, Registry, is_vectorized

_LEVEL = AttitudeEstimate(0.0, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), 0.0, "ahrs")


def _why(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _construct(registry: Registry, name: str, cls: type, kwargs: dict[str, Any]) -> Any:
    try:
        return cls(**kwargs)
    except PluginError:
        raise
    except Exception as exc:
        raise PluginError(
            f"{registry.kind} {name!r}: construction with {', '.join(kwargs)} failed: {_why(exc)}"
        ) from None


def _torque(name: str, out: Any, what: str) -> np.ndarray:
    """`out` as a (3,) float array, or a PluginError naming the controller."""
    try:
        torque = np.asarray(out, dtype=float)
    except (TypeError, ValueError):
        torque = None
    if torque is None or torque.shape != (3,):
        shape = getattr(torque, "shape", type(out).__name__)
        raise PluginError(f"attitude controller {name!r}: {what} returned {shape}, expected a (3,) body torque (N·m)")
    return torque


def build_attitude_controller(
    name: str, *, dt_s: float, inertia_kg_m2: np.ndarray, mass_kg: float, params: Any = None
) -> Any:
    """The attitude controller `name` (short name or module:Class), checked with a dry update; a vectorized
    one as its instance for this one vehicle (a `VectorRow`)."""
    cls = ATTITUDE_CONTROLLERS.get(name)
    if is_vectorized(cls):
        return _build_vectorized(name, cls, dt_s, inertia_kg_m2, mass_kg, params)
    kwargs = {
        "dt_s": float(dt_s),
        "inertia_kg_m2": np.array(inertia_kg_m2, dtype=float).reshape(3),
        "mass_kg": float(mass_kg),
        "params": {} if params is None else params,
    }
    ctrl = _construct(ATTITUDE_CONTROLLERS, name, cls, kwargs)
    probe = _construct(ATTITUDE_CONTROLLERS, name, cls, dict(kwargs, inertia_kg_m2=kwargs["inertia_kg_m2"].copy()))
    try:
        out = probe.update(np.zeros(3), _LEVEL)
        probe.reset()
        if callable(getattr(probe, "applied", None)):
            probe.applied(np.zeros(3))
    except Exception as exc:
        raise PluginError(f"attitude controller {name!r}: a dry update raised {_why(exc)}") from None
    _torque(name, out, "update(setpoint_rad, att)")
    if ATTITUDE_CONTROLLERS.is_builtin(name):
        return ctrl
    return CheckedObserverController(name, ctrl) if callable(getattr(ctrl, "applied", None)) else CheckedController(
        name, ctrl
    )


class CheckedController:
    """A plug-in attitude controller whose failures during the flight are PluginErrors naming it."""

    def __init__(self, name: str, inner: Any) -> None:
        self.name, self.inner = name, inner
        self._update = inner.update

    def update(self, setpoint_rad: np.ndarray, att: AttitudeEstimate) -> np.ndarray:
        try:
            out = self._update(setpoint_rad, att)
        except Exception as exc:
            raise PluginError(f"attitude controller {self.name!r}: update raised {_why(exc)}") from None
        return _torque(self.name, out, "update")

    def reset(self) -> None:
        self.inner.reset()


class CheckedObserverController(CheckedController):
    """A checked plug-in that also takes the applied torque (stages.control.AppliedTorqueObserver)."""

    def applied(self, torque_b: np.ndarray) -> None:
        try:
            self.inner.applied(torque_b)
        except Exception as exc:
            raise PluginError(f"attitude controller {self.name!r}: applied raised {_why(exc)}") from None


# --- vectorized attitude controllers: one instance for n vehicles -------------------------------------------


def _build_vectorized(name: str, cls: type, dt_s: float, inertia_kg_m2: Any, mass_kg: float, params: Any) -> VectorRow:
    """Vehicle 0 of a one-vehicle instance, after a dry call of a second instance for two vehicles (which
    catches a plug-in that ignores n or returns the wrong shape)."""
    inertia = np.array(inertia_kg_m2, dtype=float).reshape(1, 3)
    mass = np.array([mass_kg], dtype=float)
    ctrl = VectorizedController(name, cls, dt_s, inertia, mass, params)
    probe = VectorizedController(name, cls, dt_s, np.repeat(inertia, 2, axis=0), np.repeat(mass, 2), params)
    rows, level = np.arange(2), AttitudeEstimates.stack([_LEVEL, _LEVEL])
    try:
        out = probe.inner.update_many(rows, np.zeros((2, 3)), level)
        probe.inner.reset()
        if probe.observer:
            probe.inner.applied_many(rows, np.zeros((2, 3)))
    except Exception as exc:
        raise PluginError(f"attitude controller {name!r}: a dry update_many raised {_why(exc)}") from None
    probe.torques(out, 2)
    return ctrl.row(0)


class VectorizedController:
    """A vectorized plug-in's instance for n vehicles (rows 0 to n-1: `inertia_kg_m2` (n, 3), `mass_kg`
    (n,)), its calls checked: an exception or a wrong shape is a PluginError naming it (for every vehicle of
    the call: it cannot be laid on one), a non-finite torque row a PluginError for that vehicle alone.

    `key` is equal for instances that one shared instance may replace: the same plug-in, period and params.
    """

    def __init__(
        self, name: str, cls: type, dt_s: float, inertia_kg_m2: np.ndarray, mass_kg: np.ndarray, params: Any
    ) -> None:
        self.name, self.cls, self.dt_s = name, cls, float(dt_s)
        self.params = {} if params is None else params
        self.inertia_kg_m2, self.mass_kg = inertia_kg_m2, mass_kg
        kwargs = {"dt_s": self.dt_s, "inertia_kg_m2": inertia_kg_m2.copy(), "mass_kg": mass_kg.copy(),
                  "params": self.params}
        self.inner = _construct(ATTITUDE_CONTROLLERS, name, cls, kwargs)
        self._update_many = self.inner.update_many
        self.observer = callable(getattr(self.inner, "applied_many", None))
        self.key = (name, self.dt_s, json.dumps(self.params, sort_keys=True, default=repr))

    def row(self, j: int) -> VectorRow:
        """Vehicle j of this instance as a flight's attitude controller."""
        return (ObserverVectorRow if self.observer else VectorRow)(self, j)

    def update(
        self, rows: np.ndarray, setpoint_rad: np.ndarray, att: AttitudeEstimates
    ) -> tuple[np.ndarray, np.ndarray]:
        """The torques (n, 3) of the vehicles `rows` and, for each, whether its row is finite."""
        try:
            out = self._update_many(rows, setpoint_rad, att)
        except Exception as exc:
            raise PluginError(f"attitude controller {self.name!r}: update_many raised {_why(exc)}") from None
        torque = self.torques(out, len(rows))
        return torque, np.isfinite(torque).all(axis=1)

    def applied(self, rows: np.ndarray, torque_b: np.ndarray) -> None:
        """Tell the vehicles `rows` the torques (n, 3) their saturated rotors produce (`applied_many`)."""
        try:
            self.inner.applied_many(rows, torque_b)
        except Exception as exc:
            raise PluginError(f"attitude controller {self.name!r}: applied_many raised {_why(exc)}") from None

    def torques(self, out: Any, n: int) -> np.ndarray:
        """`out` as a fresh (n, 3) float array, or a PluginError naming the controller."""
        try:
            torque = np.array(out, dtype=float)
        except (TypeError, ValueError):
            torque = None
        if torque is None or torque.shape != (n, 3):
            shape = getattr(torque, "shape", type(out).__name__)
            raise PluginError(
                f"attitude controller {self.name!r}: update_many returned {shape} for {n} vehicles, "
                f"expected ({n}, 3) body torques (N·m)"
            )
        return torque

    def not_finite(self, torque_b: np.ndarray) -> PluginError:
        """The error of a vehicle whose torque row is not finite."""
        return PluginError(
            f"attitude controller {self.name!r}: update_many returned a non-finite torque {torque_b.tolist()} "
            "for this vehicle"
        )


class VectorRow:
    """Vehicle `row` of a VectorizedController as a flight's attitude controller: `update` is the vectorized
    call for this vehicle alone (n = 1), the call a lockstep group makes for many (stages.control.step_many).
    `bind` moves it into another instance (a group's shared one) before the flight's first update."""

    def __init__(self, ctrl: VectorizedController, row: int) -> None:
        self.bind(ctrl, row)

    def bind(self, ctrl: VectorizedController, row: int) -> None:
        self.ctrl, self.row = ctrl, row
        self.rows = np.array([row])

    @property
    def inner(self) -> Any:
        """The plug-in's instance (shared by every vehicle of `ctrl`)."""
        return self.ctrl.inner

    def update(self, setpoint_rad: np.ndarray, att: AttitudeEstimate) -> np.ndarray:
        torque, finite = self.ctrl.update(self.rows, np.array([setpoint_rad], dtype=float),
                                          AttitudeEstimates.stack([att]))
        if not finite[0]:
            raise self.ctrl.not_finite(torque[0])
        return torque[0]

    def reset(self) -> None:
        """Forget all state: of every vehicle of the instance (the plug-in's `reset`)."""
        self.ctrl.inner.reset()


class ObserverVectorRow(VectorRow):
    """A VectorRow of a plug-in with `applied_many` (stages.control.AppliedTorqueObserver)."""

    def applied(self, torque_b: np.ndarray) -> None:
        self.ctrl.applied(self.rows, np.array([torque_b], dtype=float))


def build_altitude_estimator(name: str, params: Any = None, z0_m: float = 0.0) -> Any:
    """The altitude estimator `name`, reset to height z0_m, checked with a dry step."""
    cls = ALTITUDE_ESTIMATORS.get(name)
    kwargs = {"params": {} if params is None else params}
    est = _construct(ALTITUDE_ESTIMATORS, name, cls, kwargs)
    probe = _construct(ALTITUDE_ESTIMATORS, name, cls, kwargs)
    for attr in ("kind", "sensor_names"):
        if not hasattr(est, attr):
            raise PluginError(f"altitude estimator {name!r}: no attribute {attr!r} (AltitudeEstimator protocol)")
    try:
        probe.reset(z0_m)
        out = probe.step(0.0, 0.0, [HeightSample(0.0, "baro", z0_m, 0.3)])
        last = probe.estimate()
    except Exception as exc:
        raise PluginError(f"altitude estimator {name!r}: a dry step raised {_why(exc)}") from None
    for what, value in (("step", out), ("estimate", last)):
        _estimate(name, value, what)
    est.reset(z0_m)
    return est if ALTITUDE_ESTIMATORS.is_builtin(name) else CheckedEstimator(name, est)


def _estimate(name: str, out: Any, what: str) -> AltitudeEstimate:
    if not isinstance(out, AltitudeEstimate):
        raise PluginError(
            f"altitude estimator {name!r}: {what} returned {type(out).__name__}, "
            "expected a uavctl.messages.AltitudeEstimate"
        )
    return out


class CheckedEstimator:
    """A plug-in altitude estimator whose failures during the flight are PluginErrors naming it."""

    def __init__(self, name: str, inner: Any) -> None:
        self.name, self.inner = name, inner
        self.kind = name
        self.sensor_names: tuple[str, ...] = tuple(inner.sensor_names)

    def reset(self, z0: float) -> None:
        self._call("reset", z0)

    def estimate(self) -> AltitudeEstimate:
        return _estimate(self.name, self._call("estimate"), "estimate")

    def step(self, t_s: float, accel_up_mps2: float | None, heights: Sequence[HeightSample]) -> AltitudeEstimate:
        return _estimate(self.name, self._call("step", t_s, accel_up_mps2, heights), "step")

    def _call(self, method: str, *args: Any) -> Any:
        try:
            return getattr(self.inner, method)(*args)
        except Exception as exc:
            raise PluginError(f"altitude estimator {self.name!r}: {method} raised {_why(exc)}") from None


def params_of(section: Any, name: str, registry: Registry) -> Any:
    """A part's settings: a built-in's own block of the scenario section (`controller.adrc`) when it has one,
    else the section's `params` mapping (a plug-in's)."""
    if registry.is_builtin(name):
        return getattr(section, name, None)
    params = getattr(section, "params", None)
    return dict(params) if isinstance(params, Mapping) else {}


def check_parts(scn: Any, controller: str, estimator: str) -> None:
    """Before flights: a scenario's plug-in controller and estimator build and take their dry calls
    (PluginError naming the one that does not). Built-ins are not checked again."""
    plugin = not ATTITUDE_CONTROLLERS.is_builtin(controller) or (
        estimator != TRUTH and not ALTITUDE_ESTIMATORS.is_builtin(estimator)
    )
    if plugin:
        from uavctl.flight import Flight

        Flight(scn, controller, estimator, None)
