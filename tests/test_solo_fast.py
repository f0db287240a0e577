"""The solo loop's kernel ticks (Flight.advance with the lockstep fast kernel) and the noise stream's skip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uavctl.flight import Flight
from uavctl.noise import BiasedWhite, block_row
from uavctl.rng import stream
from uavctl.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
HOVER = ROOT / "scenarios" / "campaigns" / "phases" / "hover.yaml"


def _fly(controller: str, kernel: bool, steps: list[int] | None = None):
    scn = load_scenario(HOVER, {"duration_s": 1.6})
    f = Flight(scn, controller, None, 3)
    f.kernel_ticks = kernel
    if steps is None:
        return f, f.run()
    f.begin()
    for n in steps:
        f.advance(n)
    return f, f.finish()


def _same(a, b) -> None:
    assert a.n == b.n and a.outcome == b.outcome
    for name, col in a.series.items():
        np.testing.assert_array_equal(col, b.series[name], err_msg=name)
    np.testing.assert_array_equal(a.health, b.health)


@pytest.mark.parametrize("controller", ["adrc", "pid"])
def test_kernel_ticks_give_the_flight_python_flies(controller):
    fast, log = _fly(controller, True)
    slow, ref = _fly(controller, False)
    assert fast._fast is not None and fast._fast.kernel_visits > 0.7 * fast.schedule.n_ticks / fast.schedule.imu
    assert slow._fast is None
    _same(log, ref)


def test_kernel_ticks_split_into_advance_calls_give_the_same_bits():
    _, whole = _fly("adrc", True)
    _, split = _fly("adrc", True, [1, 3, 7, 10, 333, 777])
    _same(split, whole)


def test_a_replaced_attitude_controller_flies_in_python():
    scn = load_scenario(HOVER, {"duration_s": 1.5})
    f = Flight(scn, "adrc", None, 3)
    f.begin()
    f.advance(1200)
    visits = f._fast.kernel_visits
    f.set_attitude_controller(f.attitude_ctrl)
    f.advance(100)
    assert f._fast is None and visits > 0


def test_skip_is_m_advances_across_blocks():
    def make():
        return BiasedWhite(stream(7, "t"), [0.1] * 6, [0.2] * 6, [0.01] * 6)

    a, b = make(), make()
    for m in (1, 5, 10, 16, 3, 40, 512, 700):
        for _ in range(m):
            a.advance()
        b.skip(m)
        row_b = b.advance()
        assert row_b == a.advance()
        np.testing.assert_array_equal(a.total, b.total)


def test_block_row_is_the_row_each_sample_reads():
    noise = BiasedWhite(stream(7, "t"), [0.1] * 6, [0.2] * 6, [0.01] * 6)
    assert [block_row(c) for c in range(3000)] == [noise.advance() for _ in range(3000)]
