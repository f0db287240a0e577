"""README.md's fault-campaign block is what the committed docs/campaign.json renders (tools/campaign_readme.py)."""

import json
from pathlib import Path

import pytest

from uavctl import docblock
from uavctl.report_campaign import BLOCK, readme_block

ROOT = Path(__file__).resolve().parent.parent


def test_readme_campaign_block_matches_the_committed_summary() -> None:
    data_path = ROOT / "docs" / "campaign.json"
    if not data_path.is_file():
        pytest.fail("docs/campaign.json is missing: run tools/campaign_readme.py")
    block = readme_block(json.loads(data_path.read_text(encoding="utf-8")))
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert docblock.read(readme, BLOCK) == block, "README campaign block is stale: run tools/campaign_readme.py"
