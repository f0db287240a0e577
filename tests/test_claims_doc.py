"""docs/claims.md and the README's verdict table are what `uavctl claims` renders from docs/claims.json:
nobody typed them, and they drift from neither the numbers nor each other (re-run `make claims`)."""

from __future__ import annotations

import json

from uavctl import docblock
from uavctl.claims import BLOCK, CLAIMS_JSON, CLAIMS_MD, README, readme_block, render_md, verdict_table


def _data() -> dict:
    return json.loads(CLAIMS_JSON.read_text(encoding="utf-8"))


def test_readme_verdict_table_is_the_generated_one():
    assert docblock.read(README.read_text(encoding="utf-8"), BLOCK) == readme_block(_data())
    assert verdict_table(_data()) in CLAIMS_MD.read_text(encoding="utf-8")


def test_claims_md_is_rendered_from_its_numbers_and_the_tuned_gains():
    assert CLAIMS_MD.read_text(encoding="utf-8") == render_md(_data())


def test_every_claim_rests_on_at_least_20_paired_seeds():
    data = _data()
    for name in ("fig5", "fig7", "fig8"):
        assert len(data[name]["seeds"]) >= 20, name


def test_claims_and_tune_refuse_bad_input_with_exit_2(capsys):
    from uavctl.cli import main

    assert main(["claims", "--seeds", "1"]) == 2
    assert "--seeds 1" in capsys.readouterr().err
    assert main(["tune", "rotor"]) == 2
    assert "unknown part(s) rotor" in capsys.readouterr().err
    assert main(["tune", "--front", "--samples", "0"]) == 2
