"""Which runs of a sweep can fly in lockstep, and in which groups.

A run can join a group when its altitude estimator is a built-in and its attitude controller a built-in or a
vectorized plug-in (docs/plugins.md; one group per plug-in and params, so that the group makes one call for
all of its vehicles); other plug-ins take the per-flight path. Runs group by model file, rates, hold and
duration (the engine splits a group further by the exact schedule, which sensor latencies and delay events
also set). Groups are at most `size` runs (LOCKSTEP_DEFAULT unless the command is told otherwise), and
small enough that every worker gets about TASKS_PER_WORKER of them: the flights of a group end together, so smaller
groups keep the summary, the progress and Ctrl-C following the runs.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Protocol, TypeVar

from uavctl.plugins import params_of
from uavctl.registry import ALTITUDE_ESTIMATORS, ATTITUDE_CONTROLLERS, TRUTH, PluginError, is_vectorized
from uavctl.scenario import Scenario


class Run(Protocol):
    """What planning reads of a run (batch.RunSpec has it)."""

    scenario: Scenario
    controller: str
    estimator: str


R = TypeVar("R", bound=Run)
TASKS_PER_WORKER = 8
# The group size of every command that flies many runs (batch, compare, claims, demo) unless told otherwise
# (--lockstep N; --no-lockstep = 1). 16, not more: the bench's per-vehicle speed falls beyond it (docs/lockstep.md).
LOCKSTEP_DEFAULT = 16


def lockstep_key(scn: Scenario, controller: str, estimator: str) -> tuple | None:
    """The runs with one key can fly in one group; None: this run takes the per-flight path."""
    if estimator != TRUTH and not ALTITUDE_ESTIMATORS.is_builtin(estimator):
        return None
    v = scn.vehicle
    key = (str(v.model), scn.rates_hz.model_dump_json(), v.hold_s, scn.duration_s)
    if ATTITUDE_CONTROLLERS.is_builtin(controller):
        return key
    try:
        vectorized = is_vectorized(ATTITUDE_CONTROLLERS.get(controller))
    except PluginError:  # the per-flight path reports it
        return None
    if not vectorized:
        return None
    params = params_of(scn.controller, controller, ATTITUDE_CONTROLLERS)
    return (*key, controller, json.dumps(params, sort_keys=True, default=repr))


def plan_groups(runs: Sequence[R], size: int, workers: int = 1) -> list[list[R]]:
    """`runs` as lockstep groups (in plan order) and single runs: a group of one is a per-flight run.

    A key's m runs are cut into groups of n = ⌈m / (TASKS_PER_WORKER·`workers`)⌉, at most `size`: one run per
    task while m <= TASKS_PER_WORKER·`workers`, and beyond that more than TASKS_PER_WORKER / 2 and at most
    TASKS_PER_WORKER tasks per worker (more where `size` caps n), so that a small sweep keeps every worker busy.
    """
    if size < 1:
        raise ValueError(f"lockstep group size {size}: must be at least 1")
    buckets: dict[tuple, list[R]] = {}
    out: list[list[R]] = []
    rank = {id(run): i for i, run in enumerate(runs)}
    for run in runs:
        key = lockstep_key(run.scenario, run.controller, run.estimator) if size > 1 else None
        if key is None:
            out.append([run])
        else:
            buckets.setdefault(key, []).append(run)
    for members in buckets.values():
        n = min(size, max(1, math.ceil(len(members) / (TASKS_PER_WORKER * max(1, workers)))))
        out.extend(members[i : i + n] for i in range(0, len(members), n))
    return sorted(out, key=lambda group: rank[id(group[0])])
