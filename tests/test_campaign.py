"""The fault campaign machinery on a reduced grid (slow): batch -> summary -> survival matrix and tables."""

from pathlib import Path

import pytest

from uavctl.cli import main as cli_main
from uavctl.report import build_report
from uavctl.report_campaign import is_campaign, markdown, read_rows, summarize

ROOT = Path(__file__).resolve().parent.parent


def test_the_full_campaign_file_covers_every_kind_and_sensor() -> None:
    from uavctl.sweep import plan_runs

    runs = plan_runs([ROOT / "scenarios/campaigns/faults.yaml"], seeds=1, recording=False)
    cells = {r.params["description"] for r in runs}
    kinds = {c.removeprefix("case ").split("/")[0] for c in cells}
    assert {"dropout", "noise", "bias_step", "bias_ramp", "stuck", "outliers", "spoof", "delay",
            "rtk_fix_loss_gnss", "rtk_fix_loss_none"} <= kinds
    assert {r.scenario.name for r in runs} == {"fault_hover", "fault_climb", "fault_descent", "fault_cruise"}
    assert {r.controller for r in runs} == {"pid", "adrc"} and {r.estimator for r in runs} == {"ekf", "complementary"}


@pytest.mark.slow
def test_reduced_campaign_runs_and_reports(tmp_path: Path) -> None:
    out = tmp_path / "campaign"
    assert cli_main(["batch", str(ROOT / "scenarios/campaigns/faults_reduced.yaml"), "--out", str(out),
                     "--workers", "1", "--quiet"]) == 0
    rows = read_rows(out)
    assert is_campaign(rows) and len(rows) == 8
    s = summarize(out)
    for cell in ("none/none", "stuck/baro", "spoof/rtk", "bias_step/ultrasonic"):
        assert s["cells"][cell]["survival"]["ekf"] == [1, 1], cell
    assert s["cells"]["stuck/baro"]["detection"]["detected"] == 1
    assert s["no_fault"]["false_alarms"] == 0
    assert any("stuck/baro" in line for line in markdown(s))
    report = build_report(out)
    assert (out / "figures" / "campaign_survival.png").is_file()
    assert "## Fault campaign" in report.read_text(encoding="utf-8")
