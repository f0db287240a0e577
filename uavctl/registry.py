"""One registry per kind of exchangeable part: attitude controllers, altitude estimators (sensors and
interference kinds can get theirs the same way).

A registry maps a name to a class, or to the `module:Class` that holds it (imported on first use, so that
listing the names imports nothing). The built-ins register exactly as a user's class may, at the end of
this file (a built-in is a class shipped in the uavctl package), and every list of names (scenario
validation, CLI choices, log columns, reports) is read from the registries. A name is a registered short
name, a short name published by an installed package under the registry's entry-point group, or
`module:Class`. A class that cannot be used is a `PluginError` naming it (docs/plugins.md).
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import re
import sys
from collections.abc import Iterable, Iterator, Mapping
from importlib import metadata
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from pydantic import BaseModel

M = TypeVar("M", bound="BaseModel")

SHORT_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")  # module.path:Class


class PluginError(ValueError):
    """A plug-in that cannot be used (not importable, no such class, missing method, bad output).

    Raised before a flight where the check can be made (the command line exits 2), or inside one (the run's
    outcome is then `error` with this message).
    """


class Registry:
    """Named classes of one kind: `required` are the methods every class must have; a class with a true
    `vectorized` attribute must have `vectorized_required` instead (its (N, ...) protocol, docs/plugins.md)."""

    def __init__(
        self, kind: str, group: str, required: Iterable[str], vectorized_required: Iterable[str] | None = None
    ) -> None:
        self.kind = kind  # "attitude controller"
        self.group = group  # entry-point group
        self.required = tuple(required)
        self.vectorized_required = None if vectorized_required is None else tuple(vectorized_required)
        self._registered: dict[str, type | str] = {}  # name -> class, or its "module:Class" (not yet imported)
        self._loaded: dict[str, type] = {}  # imported classes by name (registered, module:Class, entry points)
        self._entry_points: dict[str, metadata.EntryPoint] | None = None

    def register(self, name: str, cls: type | str | None = None) -> Any:
        """Register a class, or the `module:Class` string that names it, under `name`; also a class
        decorator (`@REGISTRY.register("lqr")`)."""

        def add(c: type | str) -> type | str:
            if not SHORT_NAME.match(name):
                raise PluginError(f"{self.kind} name {name!r}: use letters, digits and _ (start with a letter)")
            if isinstance(c, str) and not SPEC.match(c):
                raise PluginError(f"{self.kind} {name!r}: {c!r} is not module:Class")
            known = self._registered.get(name)
            if known is not None and known is not c and known != c:
                raise PluginError(f"{self.kind} {name!r} is already registered ({_qualname(known)})")
            if not isinstance(c, str):
                self.check_class(c, name)
                self._loaded[name] = c
            self._registered[name] = c
            return c

        return add if cls is None else add(cls)

    def names(self) -> tuple[str, ...]:
        """Built-ins first (in registration order), then other registered names, then entry points."""
        out = list(self.builtins())
        out += [n for n in self._registered if n not in out]
        out += [n for n in self._eps() if n not in out]
        return tuple(out)

    def builtins(self) -> tuple[str, ...]:
        """The registered classes shipped in the uavctl package, in registration order."""
        return tuple(n for n in self._registered if self.is_builtin(n))

    def is_builtin(self, name: str) -> bool:
        c = self._registered.get(name)
        module = c if isinstance(c, str) else getattr(c, "__module__", "")
        return c is not None and module.split(".")[0] == "uavctl"

    def known(self, name: str) -> bool:
        """A registered or published short name, or a well-formed `module:Class` (not imported here)."""
        return name in self._registered or bool(SPEC.match(name)) or name in self._eps()

    def allowed(self, extra: Iterable[str] = ()) -> str:
        """The allowed values, for error messages; `extra`: other values the caller takes (truth)."""
        return f"{', '.join([*self.names(), *extra])}, or module:Class"

    def get(self, name: str) -> type:
        """The class for `name` (a short name or `module:Class`); PluginError naming it if there is none."""
        cls = self._loaded.get(name)
        if cls is not None:
            return cls
        spec = self._registered.get(name, name)
        if isinstance(spec, str) and SPEC.match(spec):
            cls = _import_class(self.kind, spec, name)
        else:
            ep = self._eps().get(name)
            if ep is None:
                raise PluginError(f"{self.kind} {name!r} is unknown (allowed: {self.allowed()})")
            try:
                cls = ep.load()
            except Exception as exc:  # an installed package's import failure: name it, no traceback
                raise PluginError(
                    f"{self.kind} {name!r} (entry point {ep.value} in group {self.group}): cannot be loaded: "
                    f"{type(exc).__name__}: {exc}"
                ) from None
        self.check_class(cls, name)
        self._loaded[name] = cls
        return cls

    def check_class(self, cls: Any, name: str) -> None:
        """A class with every required method, or a PluginError naming what is missing."""
        if not isinstance(cls, type):
            raise PluginError(f"{self.kind} {name!r}: {_qualname(cls)} is not a class")
        required = self.vectorized_required if is_vectorized(cls) and self.vectorized_required else self.required
        missing = [m for m in required if not callable(getattr(cls, m, None))]
        if missing:
            raise PluginError(f"{self.kind} {name!r} ({_qualname(cls)}): missing method {', '.join(missing)}")

    def _eps(self) -> dict[str, metadata.EntryPoint]:
        if self._entry_points is None:
            self._entry_points = {ep.name: ep for ep in metadata.entry_points(group=self.group)}
        return self._entry_points


def is_vectorized(cls: Any) -> bool:
    """Whether a class declares the vectorized protocol: a class attribute `vectorized = True`."""
    return getattr(cls, "vectorized", False) is True


def _qualname(obj: Any) -> str:
    if isinstance(obj, str):  # a module:Class not imported yet
        return obj
    return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', repr(obj))}"


_plugin_dir: str | None = None  # within plugins_from: a batch driver's current directory


@contextlib.contextmanager
def plugins_from(directory: str | None) -> Iterator[None]:
    """Within the block, import module:Class plug-ins from `directory` instead of the current directory.

    A batch worker flies its run within the driver's directory, so that it imports the module the driver
    checked even where it runs in another folder (a Dask worker, on a filesystem it shares with the driver).
    """
    global _plugin_dir
    before, _plugin_dir = _plugin_dir, directory
    try:
        yield
    finally:
        _plugin_dir = before


def _import_module(module_name: str) -> Any:
    """Import a plug-in's module, the plug-in directory searched first, as `python -m uavctl.cli` does.

    The plug-in directory is the current one (or the batch driver's, plugins_from). The `uavctl`
    console script's sys.path starts with its own bin folder, not the current directory, so
    `examples.lqr_controller` would import with `python -m` and not with `uavctl` without this.
    Built-ins (uavctl.*) are imported as they are.
    """
    if module_name.split(".")[0] != "uavctl":
        where = os.path.abspath(_plugin_dir or os.curdir)
        if not any(os.path.abspath(p or os.curdir) == where for p in sys.path):
            sys.path.insert(0, where)
            importlib.invalidate_caches()
    return importlib.import_module(module_name)


def _import_class(kind: str, spec: str, name: str) -> type:
    """The class `spec` (module:Class) names; errors name the plug-in (`name`, and its spec if different)."""
    label = f"{kind} {name!r}" + (f" ({spec})" if name != spec else "")
    module_name, _, attr = spec.partition(":")
    try:
        obj: Any = _import_module(module_name)
    except Exception as exc:  # ImportError, or whatever the module raised while importing: name it
        why = f"{type(exc).__name__}: {exc}"
        raise PluginError(f"{label}: cannot import module {module_name!r}: {why}") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise PluginError(f"{label}: module {module_name!r} has no {attr!r}")
        obj = getattr(obj, part)
    return obj


ATTITUDE_CONTROLLERS = Registry(
    "attitude controller", "uavctl.attitude_controllers", ("update", "reset"), ("update_many", "reset")
)
"""Attitude controllers: constructed with keywords dt_s, inertia_kg_m2, mass_kg, params (docs/plugins.md); a
vectorized one (`vectorized = True`) serves N vehicles with `update_many`."""

ALTITUDE_ESTIMATORS = Registry("altitude estimator", "uavctl.altitude_estimators", ("reset", "estimate", "step"))
"""Altitude estimators: constructed with the keyword params; the AltitudeEstimator protocol."""

TRUTH = "truth"
"""The labelled estimator mode that hands the controllers the true state (not a registered class)."""


def settings(model: type[M], params: Any, owner: str) -> M:
    """A built-in's settings from its `params`: an instance of `model` as is, a mapping validated into it
    (errors name the field), None or {} for the model's defaults."""
    from pydantic import BaseModel

    if isinstance(params, model):
        return params
    if isinstance(params, BaseModel):
        raise TypeError(f"{owner} needs {model.__name__}, got {type(params).__name__}")
    if not params:
        return model()
    if not isinstance(params, Mapping):
        raise TypeError(f"{owner}: params must be a mapping or {model.__name__}, got {type(params).__name__}")
    return model.model_validate_json(json.dumps(dict(params)))  # as JSON: ints are taken for floats


# --- the built-ins, registered as any class may be (by module:Class, imported when first used) ----------

ATTITUDE_CONTROLLERS.register("adrc", "uavctl.control.adrc:AdrcAttitude")  # Han's ADRC
ATTITUDE_CONTROLLERS.register("ladrc", "uavctl.control.adrc:LinearAdrcAttitude")  # Gao's linear ADRC
ATTITUDE_CONTROLLERS.register("pid", "uavctl.control.attitude:PidAttitude")  # cascade PID
ALTITUDE_ESTIMATORS.register("ekf", "uavctl.estimation.altitude_ekf:AltitudeEkf")  # the paper's EKF, made consistent
ALTITUDE_ESTIMATORS.register("complementary", "uavctl.estimation.complementary:ComplementaryFilter")
ALTITUDE_ESTIMATORS.register("raw", "uavctl.estimation.raw:RawHeight")  # the active height source, unfiltered
