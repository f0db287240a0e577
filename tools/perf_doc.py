"""The README's Performance block, generated from docs/performance.json (written by tools/bench.py).

Nothing heavy is imported (the standard library and uavctl.docblock), so that the test that compares the
README with the recorded measurements never times anything.

    python tools/perf_doc.py          # rewrite the README block from docs/performance.json
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path
from typing import Any

from uavctl import docblock

ROOT = Path(__file__).resolve().parent.parent
RECORD = ROOT / "docs" / "performance.json"
README = ROOT / "README.md"
BLOCK = "performance"  # README.md's <!-- performance:start --> ... :end --> (uavctl.docblock)


def _range(values: list[float], fmt: str) -> str:
    return f"{min(values):{fmt}}-{max(values):{fmt}}"


def render(doc: dict[str, Any]) -> str:
    """The markdown of the Performance block for a record of bench runs."""
    ratios = doc["ratios"]
    raw, full = doc["raw_rtf"], doc["full_rtf"]
    return (
        f"**The full stack runs at {statistics.median(ratios):.2f}× the speed of MuJoCo's bare `mj_step`** "
        f"(median of {len(ratios)} paired repeats, range {_range(ratios, '.2f')}), on `{doc['scenario']}` "
        f"with {doc['controller']} at {doc['physics_hz']} Hz physics. In absolute terms that was "
        f"{_range(full, '.0f')}× real time for the full stack and {_range(raw, '.0f')}× for raw `mj_step` "
        f"on {doc['cpu']} ({doc['cpus']} CPUs, shared with other work: 1-minute load average "
        f"{doc['load_average'][0]:g} before, {doc['load_average'][1]:g} after; {doc['date']}). Absolute speeds move "
        "with the machine and its load; the ratio, timed with raw and full runs alternating, much less. "
        "`python tools/bench.py --record` measures again and rewrites this block."
    )


def update_readme(doc: dict[str, Any], readme: Path = README) -> None:
    docblock.write(readme, BLOCK, render(doc))


def main() -> None:
    update_readme(json.loads(RECORD.read_text(encoding="utf-8")))
    print(f"rewrote the Performance block of {README} from {RECORD}")


if __name__ == "__main__":
    main()
