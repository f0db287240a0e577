"""docs/gnss.md's numbers come from tools/gnss_numbers.py: they fail here when they drift."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from uavctl import docblock

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
import gnss_numbers


def test_link_numbers_match_the_document() -> None:
    text = gnss_numbers.DOC.read_text(encoding="utf-8")
    assert docblock.read(text, gnss_numbers.LINK_BLOCK) == gnss_numbers.link_block()


def test_js_thresholds_invert_the_effective_cn0() -> None:
    from uavctl.gnss import link

    for c in (22.0, 35.0, 40.0):
        js = gnss_numbers.js_for_cn0(c, 2.0)
        assert link.cn0_eff_dbhz(45.0, link.jamming_term(js, 2.0)) == pytest.approx(c, abs=1e-9)


@pytest.mark.slow
def test_campaign_numbers_match_the_document() -> None:
    text = gnss_numbers.DOC.read_text(encoding="utf-8")
    assert docblock.read(text, gnss_numbers.CAMPAIGN_BLOCK) == gnss_numbers.campaign_block(10)
