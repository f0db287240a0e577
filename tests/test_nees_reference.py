"""The altitude EKF on data drawn from its own model is consistent (tools/nees_reference.py): its (z, vz) NEES
averages near chi2(2)'s mean of 2 and stays inside the 95 % band about 95 % of the time, pooled over flights."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))

from nees_reference import flight


def test_the_ekf_is_consistent_on_its_own_model():
    res = np.array([flight(seed) for seed in range(12)])
    assert 0.92 <= res[:, 0].mean() <= 0.98
    assert 1.5 <= res[:, 1].mean() <= 2.5
