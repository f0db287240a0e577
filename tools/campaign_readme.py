"""Write the fault campaign's numbers into docs/campaign.json, docs/campaign.md, the survival figure and README.md.

    python tools/campaign_readme.py --before runs/campaign_before --after runs/campaign
    python tools/campaign_readme.py            # re-render README.md and docs/campaign.md from docs/campaign.json

The before batch is main's EKF without the FDI on the same sweep; tests/test_campaign_readme.py fails when
README.md's campaign block differs from what docs/campaign.json renders.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from uavctl import docblock
from uavctl.atomic import write_text
from uavctl.report_campaign import BLOCK, fig_survival, markdown, readme_block, summarize

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "docs" / "campaign.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, help="batch directory of the campaign on main's EKF")
    ap.add_argument("--after", type=Path, help="batch directory of the campaign on this EKF")
    ap.add_argument("--command", default="", help="the command that ran the batches (recorded in the README)")
    ap.add_argument("--note", default="", help="a sentence on how the batches were run (recorded in the README)")
    args = ap.parse_args()
    if args.after:
        data = {
            "command": args.command or "python tools/campaign_readme.py --before DIR --after DIR",
            "note": args.note,
            "before": summarize(args.before) if args.before else {"flights": 0, "cells": {}},
            "after": summarize(args.after),
        }
        write_text(DATA, json.dumps(data, indent=1, sort_keys=True) + "\n")
        fig_survival({
            "EKF before (main)": {"summary": data["before"], "estimator": "ekf"},
            "EKF with FDI": {"summary": data["after"], "estimator": "ekf"},
            "complementary": {"summary": data["after"], "estimator": "complementary"},
        }, ROOT / "docs" / "campaign_survival.png")
    data = json.loads(DATA.read_text(encoding="utf-8"))
    write_text(ROOT / "docs" / "campaign.md", "\n".join(
        ["# Fault campaign", "", "![survival](campaign_survival.png)", "", *markdown(data["after"], data["before"]),
         "", "## Flights not ok", "",
         *[f"- {cell}: {', '.join(c['not_ok'])}" for cell, c in data["after"]["cells"].items() if c["not_ok"]]]) + "\n")
    docblock.write(ROOT / "README.md", BLOCK, readme_block(data))
    print(f"wrote {DATA}, docs/campaign.md, docs/campaign_survival.png, README.md")


if __name__ == "__main__":
    main()
