"""tools/estimator_bench.py measures the estimators on what they got in a flight: a replay reproduces the flight."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

from estimator_bench import record, replay  # noqa: E402


def test_a_replay_reproduces_each_estimator_of_the_flight() -> None:
    recs = record(ROOT / "scenarios" / "campaigns" / "phases" / "hover.yaml")
    assert set(recs) == {"ekf", "complementary", "raw"}
    for rec in recs.values():
        steps = [args for kind, args in rec.calls if kind == "step"]
        assert len(steps) > 100 and any(heights for _, _, heights in steps)
        seconds, digest = replay(rec)
        assert digest == rec.digest and seconds > 0.0
