"""The randomized fleet's numbers in README.md and docs/randomization.md are what tools/randomize_numbers.py
renders from the committed docs/randomization.json, and that file holds the runs the sweep gives now."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from uavctl import docblock

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
import randomize_numbers


def _data() -> dict:
    if not randomize_numbers.DATA.is_file():
        pytest.fail("docs/randomization.json is missing: run python tools/randomize_numbers.py --write")
    return json.loads(randomize_numbers.DATA.read_text(encoding="utf-8"))


@pytest.mark.parametrize(("doc", "failures"), [(randomize_numbers.README, False), (randomize_numbers.DOC, True)],
                         ids=["README.md", "randomization.md"])
def test_the_block_matches_the_committed_rows(doc: Path, failures: bool) -> None:
    text = doc.read_text(encoding="utf-8")
    assert docblock.read(text, randomize_numbers.BLOCK) == randomize_numbers.render(_data(), failures), (
        f"{doc.name}'s randomized-fleet block is stale: run python tools/randomize_numbers.py"
    )


def test_the_rows_are_the_sweeps_runs() -> None:
    rows = _data()["rows"]
    assert [r["run_id"] for r in rows] == randomize_numbers.run_ids(), (
        "scenarios/sweeps/randomized_fleet.yaml changed: run python tools/randomize_numbers.py --write"
    )
    assert all(r["physical"] is not None for r in rows)  # every flight was randomized


@pytest.mark.slow
def test_two_rows_fly_again_to_the_same_numbers() -> None:
    # the committed rows are today's code's: re-fly a survivor and, if any, a lost flight
    from uavctl.sweep import expand_sweep

    rows = {r["run_id"]: r for r in _data()["rows"]}
    runs = {r.run_id: r for r in expand_sweep(randomize_numbers.SWEEP, recording=False)}
    picks = [next(i for i, r in rows.items() if r["outcome"] == "ok")]
    picks += [i for i, r in rows.items() if r["outcome"] != "ok"][:1]
    for run_id in picks:
        assert randomize_numbers._fly(runs[run_id]) == rows[run_id]
