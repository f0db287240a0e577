"""Run one flight into its own directory: result.json, flight.npz and flight.rrd, each written atomically."""

from __future__ import annotations

import functools
import math
import platform
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import Any

from uavctl.atomic import WriteError, write_json
from uavctl.flight import Flight
from uavctl.flightlog import FlightLog
from uavctl.metrics import flight_metrics
from uavctl.registry import TRUTH
from uavctl.scenario import Scenario

ERROR_FILE = "error.txt"  # a batch run's traceback, when it failed
RUN_FILES = ("result.json", "flight.npz", "flight.rrd", ERROR_FILE)
"""Every file uavctl writes into a run directory (other files there are the user's and are kept)."""

PACKAGES = ("uavctl", "mujoco", "numpy", "filterpy", "rerun-sdk", "pydantic", "scipy")


@functools.cache
def package_versions() -> dict[str, str]:
    """The versions a result was made with (read once per process: importlib.metadata takes ~13 ms)."""
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def finite_or_none(node: Any) -> Any:
    """`node` with every infinite or NaN float replaced by None: a diverged flight's errors can overflow,
    and JSON has no infinity (result.json stays standard JSON; a missing metric reads as "-")."""
    if isinstance(node, dict):
        return {k: finite_or_none(v) for k, v in node.items()}
    if isinstance(node, list | tuple):
        return [finite_or_none(v) for v in node]
    if isinstance(node, float) and not math.isfinite(node):
        return None
    return node


def result_dict(scn: Scenario, log: FlightLog, scenario_file: str | None) -> dict[str, Any]:
    """The content of result.json for a finished flight."""
    return {
        "scenario": scn.name,
        "scenario_file": scenario_file,
        "controller": log.controller,
        "estimator": log.estimator,
        "estimator_is_truth": log.estimator == TRUTH or scn.estimator.attitude == TRUTH,
        "seed": log.seed,
        "duration_s": scn.duration_s,
        "outcome": log.outcome,
        "outcome_time_s": log.outcome_time_s,
        "outcome_cause": log.outcome_cause,
        "metrics": finite_or_none(flight_metrics(log)),
        "provenance": {"scenario_sha256": scn.source_hash, "versions": dict(package_versions())},
        "files": {"timeseries": "flight.npz", "recording": "flight.rrd"},
        # the flight's drawn vehicle (uavctl/randomize.py), only when the scenario randomizes
        **({"physical": log.physical} if log.physical is not None else {}),
    }


def run_to_dir(
    scn: Scenario,
    out_dir: Path,
    controller: str | None = None,
    estimator: str | None = None,
    seed: int | None = None,
    recording: bool = True,
    live: bool = False,
    scenario_file: str | None = None,
    live_url: str | None = None,
) -> dict[str, Any]:
    """Fly once and write the run directory; returns the result dict (also in result.json, written last).

    With `live`, the flight streams to a Rerun viewer as it runs: the one at `live_url` if given, else a
    newly spawned one. A viewer that cannot be reached raises ConnectionError before the flight starts.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    flight = Flight(scn, controller, estimator, seed)
    if live:
        from uavctl.recording import LiveStream

        streams: list[LiveStream] = []

        def sink_factory(log: FlightLog) -> Callable[[int, int], None]:
            try:
                streams.append(LiveStream(log, spawn=live_url is None, url=live_url))
            except RuntimeError as exc:
                raise ConnectionError(str(exc)) from None
            return streams[0].send

        try:
            log = flight.run(sink_factory)
        finally:
            for s in streams:
                s.close()
    else:
        log = flight.run()
    return write_run(scn, log, out_dir, recording, scenario_file)


def write_run(
    scn: Scenario, log: FlightLog, out_dir: Path, recording: bool = True, scenario_file: str | None = None
) -> dict[str, Any]:
    """Write a flown flight's run directory (flight.npz, flight.rrd, result.json last); its result dict.

    The outputs of an earlier run into the same directory go first (result.json first of all), so that a
    run without a recording does not leave the earlier flight's flight.rrd beside its result, and a write
    that fails (a full disk: OSError) leaves no earlier result.json to be taken for this run's.
    """
    out_dir = Path(out_dir)
    result = result_dict(scn, log, scenario_file)
    if not recording:
        result["files"]["recording"] = None
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:
            (out_dir / name).unlink(missing_ok=True)
        log.save_npz(out_dir / "flight.npz")
        if recording:
            from uavctl.recording import write_recording

            write_recording(log, out_dir / "flight.rrd", recording_id=f"{scn.name}-{log.controller}-{log.seed}")
        write_json(out_dir / "result.json", result)
    except OSError as exc:  # each file is written atomically: what failed is absent, result.json above all
        raise WriteError(f"{out_dir}: cannot write the run's outputs ({exc.strerror or exc})") from exc
    return result
