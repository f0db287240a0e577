"""Run a script compiled and interpreted (NUMBA_DISABLE_JIT=1), for the tests that check numba's kernels
give the same bits as their Python source."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent  # this checkout (its uavctl, and tests/ for the fakes)


def compiled_and_interpreted(script: str) -> tuple[str, str]:
    """stdout of `script` in two fresh processes: with the kernels compiled, then interpreted."""
    out = []
    for disable in ("0", "1"):
        env = {
            **os.environ,
            "NUMBA_DISABLE_JIT": disable,
            "PYTHONHASHSEED": "0",
            "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests")]),
        }
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
        assert done.stdout.strip(), "the script printed nothing to compare"
        out.append(done.stdout)
    return out[0], out[1]
