"""The batch's input: a sweep file (scenarios x controllers x estimators x seeds x parameter overrides) or
scenario files, validated and expanded into `RunSpec`s, one per flight, each with a stable id.

Everything is checked before the first run starts (uavctl.batch flies the runs): the sweep file, every
scenario with every override set; an error names the file and the key path.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from pydantic import AfterValidator, Field, ValidationError

from uavctl.config import Strict
from uavctl.registry import ALTITUDE_ESTIMATORS, ATTITUDE_CONTROLLERS, TRUTH
from uavctl.safe_yaml import InputError, read_yaml
from uavctl.scenario import Scenario, ScenarioError, load_scenario

MAX_ERROR_LINES = 20  # validation errors shown before "... and N more"


class SweepError(ScenarioError):
    """A batch that cannot start: a bad sweep file (named, with the key path), scenario, or option.

    A ScenarioError, so that the command line reports it as bad input (exit code 2).
    """


# --- the sweep file ---------------------------------------------------------------------------------


def _controller(name: str) -> str:
    if not ATTITUDE_CONTROLLERS.known(name):
        raise ValueError(f"unknown attitude controller {name!r}; allowed: {ATTITUDE_CONTROLLERS.allowed()}")
    return name


def _estimator(name: str) -> str:
    if name != TRUTH and not ALTITUDE_ESTIMATORS.known(name):
        raise ValueError(f"unknown altitude estimator {name!r}; allowed: {ALTITUDE_ESTIMATORS.allowed((TRUTH,))}")
    return name


class SweepSpec(Strict):
    """A batch sweep: what to fly, how many times, with which parameter overrides.

    scenarios: scenario files, relative to the sweep file (at least one).
    controllers: attitude controllers (registered names such as adrc | ladrc | pid, or module:Class);
      empty: each scenario's own.
    estimators: altitude estimators (registered names such as ekf | complementary | raw, truth, or
      module:Class); empty: each scenario's own.
    seeds: a count n >= 1 (the scenario's seed, +1, ..., +n-1; at most 10000) or an explicit list of
      seeds >= 0. `uavctl batch --seeds N` replaces it with a count.
    overrides: key path -> value applied to every run (`duration_s: 3.0`, `controller.pid.roll.kp: 5`).
    grid: key path -> list of values (at least one); every combination is flown.
    cases: a list of override sets (key path -> value), each flown, crossed with the grid.
      Grid and case values replace `overrides` for the same key path.
    recording: write a Rerun recording per run (`--no-recording` turns it off).
    run_timeout_s: wall-clock seconds before a run is abandoned as a failure, > 0; null: no limit.
    """

    name: str = ""
    description: str = ""
    scenarios: Annotated[list[str], Field(min_length=1)]
    controllers: list[Annotated[str, AfterValidator(_controller)]] = Field(default_factory=list)
    estimators: list[Annotated[str, AfterValidator(_estimator)]] = Field(default_factory=list)
    seeds: Annotated[int, Field(ge=1, le=10000)] | list[Annotated[int, Field(ge=0)]] = 1
    overrides: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(default_factory=dict)
    cases: list[dict[str, Any]] = Field(default_factory=list)
    recording: bool = True
    run_timeout_s: Annotated[float, Field(gt=0.0)] | None = None


def _loc_path(loc: tuple, raw: Any) -> str:
    """`grid.duration_s[1]` from pydantic's loc, dropping the union-member tags it inserts ("int", ...)."""
    out, node = "", raw
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            node = node[part] if isinstance(node, list) and part < len(node) else None
        elif isinstance(node, dict) and part in node:
            out += f".{part}" if out else str(part)
            node = node[part]
        elif not out or isinstance(node, dict):  # a key that is missing or unknown
            out += f".{part}" if out else str(part)
            node = None
    return out


def _format_sweep_error(source: Path, exc: ValidationError, raw: dict) -> str:
    lines = []
    for err in exc.errors():
        path = _loc_path(tuple(err["loc"]), raw) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = f"unknown key; allowed keys: {', '.join(SweepSpec.model_fields)}"
        elif "input" in err and err["type"] != "missing":
            msg = f"{msg} (got {err['input']!r})"
        lines.append(f"{source}: {path}: {msg}")
    return "\n".join(dict.fromkeys(lines))


def _read_yaml(path: Path) -> Any:
    try:
        return read_yaml(path)
    except InputError as exc:
        raise SweepError(str(exc)) from None


def is_sweep_file(path: str | Path) -> bool:
    """True if the YAML file is a sweep (a mapping with a `scenarios` key) rather than a scenario."""
    data = _read_yaml(Path(path))
    return isinstance(data, dict) and "scenarios" in data


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file; errors name the file and the key path."""
    p = Path(path)
    data = _read_yaml(p)
    if not isinstance(data, dict):
        raise SweepError(f"{p}: the top level must be a mapping of keys, got {type(data).__name__}")
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise SweepError(_format_sweep_error(p, exc, data)) from None


# --- expansion into runs ----------------------------------------------------------------------------


@dataclass(frozen=True)
class RunSpec:
    """One flight of the batch, validated: its id (also its directory under the batch), what and how."""

    run_id: str
    scenario_file: str
    scenario: Scenario
    controller: str
    estimator: str
    seed: int
    params: dict[str, Any] = field(default_factory=dict)  # the overrides that vary across the sweep
    recording: bool = True
    timeout_s: float | None = None
    plugin_dir: str = field(default_factory=os.getcwd)  # where the workers import module:Class plug-ins from


def params_hash(params: dict[str, Any]) -> str:
    """A short stable hash of an override set (the suffix of a run id)."""
    text = json.dumps(params, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:8]


def run_id(scenario: str, controller: str, estimator: str, seed: int, params: dict[str, Any]) -> str:
    """`<scenario>/<controller>-<estimator>-s<seed>[-<override hash>]`."""
    rid = f"{scenario}/{controller}-{estimator}-s{seed}"
    return f"{rid}-{params_hash(params)}" if params else rid


def _param_sets(spec: SweepSpec) -> list[dict[str, Any]]:
    """Every case crossed with every grid combination (a sweep without either has one empty set)."""
    keys = list(spec.grid)
    combos = [dict(zip(keys, values, strict=True)) for values in itertools.product(*spec.grid.values())]
    return [{**case, **combo} for case in (spec.cases or [{}]) for combo in combos]


def _seeds(scn: Scenario, seeds: int | list[int]) -> list[int]:
    return list(seeds) if isinstance(seeds, list) else [scn.seed + i for i in range(seeds)]


def expand_sweep(
    path: str | Path, seeds: int | None = None, recording: bool = True, run_timeout_s: float | None = None
) -> list[RunSpec]:
    """The runs of a sweep file, every scenario loaded (with its overrides) and validated.

    `seeds`, when given, replaces the file's seeds with a count; `recording=False` turns recordings off;
    `run_timeout_s` replaces the file's timeout. Raises SweepError listing every problem found.
    """
    p = Path(path)
    spec = load_sweep(p)
    problems: dict[tuple[int, str], list[dict[str, Any]]] = {}  # (scenario index, error) -> override sets
    runs: list[RunSpec] = []
    for i, rel in enumerate(spec.scenarios):
        scn_path = Path(os.path.normpath(p.parent / rel))
        for params in _param_sets(spec):
            try:
                scn = load_scenario(scn_path, {**spec.overrides, **params})
            except ScenarioError as exc:
                for line in str(exc).splitlines():
                    problems.setdefault((i, line), []).append(params)
                continue
            for controller in spec.controllers or [scn.controller.attitude]:
                for estimator in spec.estimators or [scn.estimator.kind]:
                    for seed in _seeds(scn, spec.seeds if seeds is None else seeds):
                        runs.append(RunSpec(
                            run_id(scn.name, controller, estimator, seed, params), str(scn_path), scn,
                            controller, estimator, seed, params, recording and spec.recording,
                            run_timeout_s if run_timeout_s is not None else spec.run_timeout_s,
                        ))
    errors = []
    for (i, line), sets in problems.items():
        where = f"scenarios[{i}]" + (f" with {_label(sets[0])}" if sets[0] else "")
        also = f" (and {len(sets) - 1} more override sets)" if len(sets) > 1 else ""
        errors.append(f"{p}: {where}{also}: {line}")
    _raise_if(errors)
    return runs


def expand_scenario(
    path: str | Path, seeds: int | None = None, recording: bool = True, run_timeout_s: float | None = None
) -> list[RunSpec]:
    """The runs of one scenario file: its own controller and estimator, `seeds` seeds from its seed."""
    scn = load_scenario(path)
    c, e = scn.controller.attitude, scn.estimator.kind
    return [
        RunSpec(run_id(scn.name, c, e, s, {}), str(path), scn, c, e, s, {}, recording, run_timeout_s)
        for s in _seeds(scn, seeds or 1)
    ]


def plan_runs(
    paths: Sequence[str | Path],
    seeds: int | None = None,
    recording: bool = True,
    run_timeout_s: float | None = None,
) -> list[RunSpec]:
    """All runs of the given sweep and/or scenario files, validated, with unique run ids."""
    runs: list[RunSpec] = []
    errors: list[str] = []
    for path in paths:
        expand = expand_sweep if is_sweep_file(path) else expand_scenario
        try:
            runs.extend(expand(path, seeds, recording, run_timeout_s))
        except ScenarioError as exc:
            errors.extend(str(exc).splitlines())
    seen: dict[str, str] = {}
    for r in runs:
        if r.run_id in seen:
            errors.append(f"{r.scenario_file}: run {r.run_id} also comes from {seen[r.run_id]} "
                          "(two scenarios with the same name, or a repeated override set)")
        seen.setdefault(r.run_id, r.scenario_file)
    _raise_if(errors)
    if not runs:
        raise SweepError("no runs to do")
    return runs


def _label(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={json.dumps(v, default=str)}" for k, v in params.items())


def _raise_if(errors: list[str]) -> None:
    errors = list(dict.fromkeys(errors))
    if errors:
        more = len(errors) - MAX_ERROR_LINES
        shown = errors[:MAX_ERROR_LINES] + ([f"... and {more} more"] if more > 0 else [])
        raise SweepError("\n".join(shown))
