"""`uavctl report`: the paper's figures from the runs that have the data, sweep plots, report.md tables,
worst-run links; synthetic run directories for the logic, and a real short batch end to end."""

from __future__ import annotations

import json
import os
import re
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from PIL import Image

from uavctl import batch, report, sweep
from uavctl.atomic import write_json
from uavctl.flightlog import FlightLog, Step, Window

LOG_HZ = 100
DURATION_S = 6.0
STEP_DEG = 5.0
OVERSHOOT = {"pid": 0.35, "adrc": 0.05}  # fake step responses: PID overshoots, ADRC barely


def fake_log(scenario: str, controller: str, estimator: str, seed: int, *, jam: bool, ramp: bool,
             pitch: bool) -> FlightLog:
    """A plausible flight: height hold (or a ramp), noisy raw heights, estimators, maybe a pitch step."""
    rng = np.random.default_rng(seed)
    n = int(DURATION_S * LOG_HZ)
    log = FlightLog.allocate(n, ("baro", "rtk"), scenario=scenario, controller=controller,
                             estimator=estimator, seed=seed, log_hz=LOG_HZ)
    log.n = n
    s = log.series
    t = np.arange(n) / LOG_HZ
    s["t_s"][:] = t
    ref = np.clip(1.0 + 0.8 * (t - 1.0), 1.0, 4.0) if ramp else np.full(n, 5.0)
    z = ref + 0.05 * np.sin(2.0 * t) + 0.01 * rng.standard_normal(n)
    s["sp_pos_w"][:] = 0.0
    s["sp_pos_w"][:, 2] = ref
    s["true_pos_w"][:] = 0.0
    s["true_pos_w"][:, 2] = z
    s["true_vel_w"][:] = 0.0
    s["true_vel_w"][:, 2] = np.gradient(z, t)
    s["meas_baro_z"][::2] = z[::2] + 0.3 * rng.standard_normal(n)[::2]
    s["meas_gnss_z"][::10] = z[::10] + 0.02 * rng.standard_normal(n)[::10]
    if jam:
        inside = (t >= 2.0) & (t < 4.0)
        s["meas_gnss_z"][inside] = np.nan
        s["meas_baro_z"][inside] += 1.5 * rng.standard_normal(int(inside.sum()))
        log.windows = [Window("rtk_fix_loss", "rtk", 2.0, 4.0), Window("noise", "baro", 2.0, 4.0)]
    s["height_ekf"][:] = z + 0.03 * rng.standard_normal(n)
    s["height_complementary"][:] = np.interp(t - 0.3, t, z)  # lags
    s["height_raw"][:] = np.where(np.isfinite(s["meas_baro_z"]), s["meas_baro_z"], z)
    s["est_z"][:] = s["height_ekf"]
    s["est_z_std"][:] = 0.05
    s["est_vz"][:] = s["true_vel_w"][:, 2] + 0.05 * rng.standard_normal(n)
    s["est_vz_std"][:] = 0.1
    s["true_euler"][:] = 0.0
    s["sp_euler"][:] = 0.0
    if pitch:
        sp = np.where(t >= 1.0, np.radians(STEP_DEG), 0.0)
        tau = np.clip(t - 1.0, 0.0, None)
        zeta = 0.3 if controller == "pid" else 0.8
        wn = 12.0
        wd = wn * np.sqrt(1 - zeta**2)
        # second-order step response: 1 - e^(-ζ wn t) (cos wd t + ζ/√(1-ζ²) sin wd t)
        decay = np.exp(-zeta * wn * tau)
        resp = 1 - decay * (np.cos(wd * tau) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * tau))
        s["sp_euler"][:, 1] = sp
        s["true_euler"][:, 1] = np.radians(STEP_DEG) * resp + 0.002 * rng.standard_normal(n)
        log.steps = [Step("pitch", 1.0, 0.0, np.radians(STEP_DEG))]
    return log


def make_run(root: Path, scenario: str, controller: str, seed: int, *, estimator: str = "ekf",
             jam: bool = False, ramp: bool = False, pitch: bool = False, npz: bool = True,
             params: dict | None = None, outcome: str = "ok") -> Path:
    """A run directory as runner.run_to_dir writes it (result.json, flight.npz, flight.rrd)."""
    suffix = f"-{sweep.params_hash(params)}" if params else ""
    run_dir = root / scenario / f"{controller}-{estimator}-s{seed}{suffix}"
    run_dir.mkdir(parents=True)
    k = (params or {}).get("controller.adrc.k1", 0)
    metrics = {"altitude": {"rms_error": 0.1 + 0.01 * seed + (0.05 if controller == "pid" else 0.0)},
               "estimate": {"height_rms_error_m": 0.05 + 0.001 * seed}}
    if pitch:
        metrics["pitch"] = {"overshoot_pct": 10.0 * k + seed + 100 * OVERSHOOT[controller],
                            "rms_error": 0.5 + seed}
    result = {"scenario": scenario, "controller": controller, "estimator": estimator, "seed": seed,
              "outcome": outcome, "outcome_time_s": None, "outcome_cause": "", "metrics": metrics,
              "provenance": {"scenario_sha256": "x"},
              "files": {"timeseries": "flight.npz", "recording": "flight.rrd"}}
    if npz:
        fake_log(scenario, controller, estimator, seed, jam=jam, ramp=ramp, pitch=pitch).save_npz(
            run_dir / "flight.npz")
    (run_dir / "flight.rrd").write_bytes(b"rrd")
    write_json(run_dir / "result.json", result)
    return run_dir


def assert_nontrivial_png(path: Path) -> None:
    """The file is a PNG that decodes, is a real figure's size, and has drawn content (not blank)."""
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(path) as im:
        w, h = im.size
        px = np.asarray(im.convert("RGB"), dtype=np.int64)
    assert w >= 600 and h >= 300
    assert px.std() > 15.0  # lines and text on the white background
    rgb = (px[..., 0] << 16) | (px[..., 1] << 8) | px[..., 2]
    assert len(np.unique(rgb)) > 50  # several colours, antialiasing
    assert (px.min(axis=2) < 128).mean() > 0.01  # a visible share of dark pixels (curves, axes, text)


@pytest.fixture(scope="module")
def paper_like(tmp_path_factory) -> Path:
    """Three scenarios x two controllers x five seeds, and the report built from them once."""
    root = tmp_path_factory.mktemp("paper_like")
    for c in ("pid", "adrc"):
        for seed in range(5):
            make_run(root, "jam", c, seed, jam=True)
            make_run(root, "profile", c, seed, estimator="complementary" if seed == 4 else "ekf", ramp=True)
            crashed = (c, seed) == ("pid", 3)
            make_run(root, "pitch", c, seed, pitch=True, outcome="crashed" if crashed else "ok")
    report.build_report(root)
    return root


def test_paper_figures_come_from_the_runs_that_have_the_data(paper_like):
    md_path = paper_like / report.REPORT_FILE
    figs = paper_like / "figures"
    expected = {"fig5_height_jam.png", "fig6_vspeed_jam.png", "fig7_estimators_profile.png",
                "fig8_pitch_pitch.png"}
    assert {p.name for p in figs.glob("*.png")} == expected  # e.g. no Fig. 8 without a pitch step
    for name in expected:
        assert_nontrivial_png(figs / name)
    md = md_path.read_text()
    for name in expected:
        assert f"](figures/{name})" in md


def test_pitch_figure_draws_every_seed_of_each_controller_one_panel_per_estimator(tmp_path, monkeypatch):
    for c in ("pid", "adrc"):
        for seed in (1, 0):
            make_run(tmp_path, "pitch", c, seed, pitch=True)
    make_run(tmp_path, "pitch", "pid", 2, estimator="complementary", pitch=True)
    drawn = []
    original = report.fig_pitch_step

    def spy(panels, path):
        drawn.extend((title, [(r.result["controller"], r.result["seed"]) for r, _ in runs]) for title, runs in panels)
        return original(panels, path)

    monkeypatch.setattr(report, "fig_pitch_step", spy)
    report.build_report(tmp_path)
    # the mean ± band is over all seeds of a controller; estimators are not mixed in one panel
    assert drawn == [("estimator ekf", [("adrc", 0), ("adrc", 1), ("pid", 0), ("pid", 1)]),
                     ("estimator complementary", [("pid", 2)])]


def test_sweep_axis_is_labelled_with_a_unit_not_a_key_path(tmp_path):
    scn = tmp_path / "s.yaml"
    scn.write_text("interference:\n  - {kind: noise, target: baro, start_s: 1.0, duration_s: 2.0, factor: 4.0}\n")
    run = report.Run({"scenario": "s", "scenario_file": str(scn)}, tmp_path)
    assert report.param_label("interference[0].factor", [run]) == "baro noise factor (× nominal σ)"
    assert report.param_label("disturbances.pushes[0].duration_s", [run]) == "duration (s)"
    assert report.param_label("controller.adrc.axis.k1", [run]) == "k1"


def test_report_tables_give_mean_and_std_per_group(paper_like):
    md = (paper_like / report.REPORT_FILE).read_text()
    section = md.split("### pitch", 1)[1].split("###", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| pid") or line.startswith("| adrc")]
    assert len(rows) == 2
    pid = next(r for r in rows if r.startswith("| pid")).split(" | ")
    # pid: overshoot = seed + 35 over seeds 0..4 -> mean 37, sample std 1.58; one crash
    assert pid[3:5] == ["5", "1"]
    assert "37 ± 1.6" in pid
    adrc = next(r for r in rows if r.startswith("| adrc"))
    assert "7 ± 1.6" in adrc


def test_worst_runs_link_their_recordings_and_not_all_of_them(paper_like):
    md = (paper_like / report.REPORT_FILE).read_text()
    worst = md.split("## Worst runs", 1)[1]
    links = re.findall(r"\[flight\.rrd\]\(([^)]+)\)", worst)
    assert len(links) == 3 * report.WORST_PER_SCENARIO  # three scenarios, of 10 runs each
    for link in links:
        assert (paper_like / link).is_file()
    pitch_rows = [line for line in worst.splitlines() if line.startswith("| pitch")]
    assert "pid-ekf-s3" in pitch_rows[0] and "crashed" in pitch_rows[0]  # not-ok outcomes first
    # then the largest altitude RMS: pid (worse by design) with the highest seeds
    jam_rows = [line for line in worst.splitlines() if line.startswith("| jam")]
    assert [re.search(r"\[jam/(\w+-ekf-s\d)\]", r).group(1) for r in jam_rows] == [
        "pid-ekf-s4", "pid-ekf-s3", "pid-ekf-s2"]


def test_sweep_gets_metric_versus_parameter_plots_and_failed_runs(tmp_path):
    root = tmp_path / "batch"
    entries, rows = [], []
    for k1 in (1, 2, 4):
        for seed in range(3):
            params = {"controller.adrc.k1": k1}
            run_dir = make_run(root, "pitch", "adrc", seed, pitch=True, npz=False, params=params)
            entries.append({"run_id": run_dir.relative_to(root).as_posix(), "params": params})
    entries.append({"run_id": "pitch/adrc-ekf-s9", "params": {"controller.adrc.k1": 8}})
    write_json(root / "batch.json", {"runs": entries})
    rows.append({"run_id": "pitch/adrc-ekf-s9", "status": "timeout", "error": "RunTimeout: exceeded 5 s"})
    pq.write_table(pa.Table.from_pylist(rows), root / "summary.parquet")
    md = report.build_report(root).read_text()
    sweep_png = root / "figures" / "sweep_pitch_controller_adrc_k1.png"
    assert_nontrivial_png(sweep_png)
    assert "](figures/sweep_pitch_controller_adrc_k1.png)" in md
    assert not list((root / "figures").glob("fig*.png"))  # no time series in this batch
    # overshoot = 10 k1 + seed + 5 -> k1 = 2: seeds 0..2 give 25, 26, 27
    line = next(x for x in md.splitlines() if "controller.adrc.k1=2" in x)
    assert "26 ± 1" in line
    failed = md.split("## Failed runs", 1)[1]
    assert "pitch/adrc-ekf-s9" in failed and "RunTimeout: exceeded 5 s" in failed


def test_runs_without_time_series_still_get_tables(tmp_path):
    make_run(tmp_path, "jam", "pid", 0, jam=True, npz=False)
    md = report.build_report(tmp_path).read_text()
    assert "No run has the data for a figure" in md
    assert "| pid | ekf |" in md
    assert not list((tmp_path / "figures").glob("*.png"))


def test_unreadable_results_and_manifests_are_listed_not_dropped_silently(tmp_path):
    make_run(tmp_path, "jam", "pid", 0, jam=True, npz=False)
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "result.json").write_text('{"scenario": "jam", "outc')  # cut off mid-write
    (tmp_path / "batch.json").write_text('{"runs": [{"params": {}}]}')  # an entry without its run_id
    md = report.build_report(tmp_path).read_text()
    assert "| pid | ekf |" in md  # the readable run is still reported
    left_out = md.split("## Files left out (unreadable)", 1)[1]
    assert "broken/result.json: unreadable" in left_out and "batch.json: not a batch manifest" in left_out


def test_missing_directory_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such directory"):
        report.build_report(tmp_path / "nope")


# --- a real batch, end to end --------------------------------------------------------------------------

REAL_SCENARIO = """\
name: report_smoke
duration_s: 3.0
seed: 1
vehicle:
  start_pos_m: [0.0, 0.0, 2.0]
setpoints:
  altitude_interp: linear
  altitude:
    - {t_s: 0.0, z_m: 2.0}
    - {t_s: 2.5, z_m: 2.6}
  attitude:
    - {t_s: 1.0, pitch_deg: 5.0}
interference:
  - {kind: noise, target: baro, start_s: 1.0, duration_s: 1.0, factor: 4.0}
"""


def test_report_from_a_real_batch(tmp_path):
    (tmp_path / "smoke.yaml").write_text(REAL_SCENARIO, encoding="utf-8")
    (tmp_path / "sweep.yaml").write_text(
        "scenarios: [smoke.yaml]\ncontrollers: [pid, adrc]\nestimators: [ekf]\nseeds: 2\n"
        "recording: false\n", encoding="utf-8")
    runs = batch.plan_runs([tmp_path / "sweep.yaml"])
    out = tmp_path / "batch"
    with ProcessPoolExecutor(2) as pool, open(os.devnull, "w") as quiet:
        result = batch.run_batch(runs, out, pool, progress=batch.LineProgress(quiet))
    assert [r["status"] for r in result.rows] == ["done"] * 4, [r["error"] for r in result.rows]
    md = report.build_report(out).read_text()
    names = {p.name for p in (out / "figures").glob("*.png")}
    assert names == {"fig5_height_report_smoke.png", "fig6_vspeed_report_smoke.png",
                     "fig7_estimators_report_smoke.png", "fig8_pitch_report_smoke.png"}
    for name in names:
        assert_nontrivial_png(out / "figures" / name)
    assert md.count("| report_smoke |") == report.WORST_PER_SCENARIO
    assert "no recording" in md
    assert json.loads((out / "batch.json").read_text())["runs"][0]["run_id"] == runs[0].run_id


def test_a_garbage_summary_is_listed_as_left_out_and_an_empty_folder_is_no_runs(tmp_path, capsys):
    from uavctl.cli import main

    make_run(tmp_path, "jam", "pid", 0, jam=True, npz=False)
    (tmp_path / "summary.parquet").write_bytes(os.urandom(2000))  # not a parquet file
    assert main(["report", str(tmp_path)]) == 0
    md = (tmp_path / "report.md").read_text()
    assert "| pid | ekf |" in md  # the readable run is still reported
    assert "summary.parquet: unreadable" in md.split("## Files left out (unreadable)", 1)[1]
    empty = tmp_path / "empty"
    empty.mkdir()
    capsys.readouterr()
    assert main(["report", str(empty)]) == 2
    err = capsys.readouterr().err
    assert "no runs found" in err and "Traceback" not in err
    assert not (empty / "report.md").exists()
    (empty / "x").mkdir()
    (empty / "x" / "result.json").write_text("{")  # only unreadable files: still no runs, and they are named
    with pytest.raises(report.NoRunsError, match=r"no runs found.*x/result\.json: unreadable"):
        report.build_report(empty)
