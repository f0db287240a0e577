"""Rerun recordings of a flight: a .rrd file written after the flight, and a live stream during it (the viewer
that shows them: uavctl.viewer).

Both paths share `_Recorder`, which sends the rows of a FlightLog with `send_columns` (one call per
entity, about 200x cheaper than `rr.log` per step), on two timelines: `sim_time` (duration) and `step`
(the log row, a sequence). NaN rows are dropped per series, so a series holds only rows with data.

Entities:
  world/vehicle (Transform3D of the true pose; static hull, "+" arms, numbered rotors, nose arrow below it),
  world/path (the true path as one short strip per ~0.1 s, shown from the start up to the time cursor),
  world/setpoint (Points3D), plots/height/{true,setpoint,estimate,<each estimator flown: ekf,...>} and
  plots/height/raw/{baro,range,gnss} (the measurements, as points), plots/vertical_speed/{true,estimate},
  plots/attitude/{roll,pitch,yaw}/{setpoint,true,estimate} (deg), plots/rotors/{1..4} (N),
  plots/torque/{x,y,z} (N·m), interference/<kind>_<target> (0 outside the event's windows and
  1 + FLAG_OFFSET·i inside, i the flag's rank, so that flags with the same window stay apart; the static
  TextDocument at `interference` lists them), health/<sensor> (the EKF's state of each sensor: 0 healthy,
  1 suspect, 2 isolated), events/{setpoints,interference,health,outcome} (TextLog),
  plots/gnss_link/{cn0,js,ssr,agc} and plots/gnss_fix/{state,hacc,vacc,held_out} (the GNSS receiver),
  world/gnss (the receiver's reported position), world/{jammers,spoofers}/<name> (the RF sources),
  summary (static TextDocument: run, outcome).

The blueprint is fitted to the flight: the height axis spans the true height and the setpoint (not the
barometer's outliers) and the 3D camera starts next to the vehicle and follows it.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import re
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from uavctl.atomic import atomic_path
from uavctl.flightlog import FlightLog, Window
from uavctl.viewer import check_reachable, has_display, rerun_binary

APP_ID = "uavctl"
ARM_M = 0.225  # rotor distance from the centre (docs/design.md section 5), "+" layout: 1 +y, 2 +x, 3 -y, 4 -x
ROTOR_XY = ((0.0, ARM_M), (ARM_M, 0.0), (0.0, -ARM_M), (-ARM_M, 0.0))
PATH_SEGMENT_S = 0.1  # the path is sent as strips of this length, so the viewer can draw it growing
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"

HEIGHT_MARGIN_M = 0.5  # the height axis spans the true height and the setpoint plus this on each side
EYE_OFFSET_M = (1.5, -1.5, 1.0)  # the 3D camera starts here relative to the vehicle's first position
FLAG_OFFSET = 0.1  # interference flag i is drawn at 1 + FLAG_OFFSET * i while active

# mid-luminance colours, readable on the viewer's dark and light themes alike
TRUE, SETPOINT, ESTIMATE = (135, 135, 135), (225, 50, 50), (245, 145, 20)
EKF, COMPLEMENTARY, RAW = (40, 170, 80), (150, 90, 235), (165, 115, 70, 140)  # raw: faint brown
ESTIMATORS = {"ekf": ("EKF", EKF), "complementary": ("complementary", COMPLEMENTARY), "raw": ("raw", RAW)}
PLUGIN_COLORS = ((230, 90, 160), (0, 160, 210), (190, 130, 0), (110, 120, 230), (60, 190, 150))
MEAS = {  # hidden by default (the blueprint); the raw-source line shows what they add up to
    "baro": ("meas_baro_z", (60, 120, 240)),
    "range": ("meas_range_z", (0, 170, 180)),
    "gnss": ("meas_gnss_z", (200, 160, 0)),
}
FLAG_COLORS = ((225, 70, 50), (50, 120, 230), (200, 150, 0), (150, 90, 235), (30, 160, 100), (215, 80, 165))
ROTOR_COLORS = ((80, 160, 255), (255, 120, 80), (80, 160, 255), (255, 120, 80))  # CCW 1, 3 / CW 2, 4
AXIS_COLORS = ((230, 80, 80), (80, 200, 80), (80, 130, 255))


@dataclass(frozen=True)
class _Series:
    """One scalar time series: entity `path` <- `column`[:, index] * scale."""

    path: str
    column: str
    index: int | None
    label: str
    color: tuple[int, ...]  # RGB or RGBA
    scale: float = 1.0
    points: bool = False  # sparse measurements: markers rather than a line
    width: float = 1.5  # line width (ui points)


def estimator_style(name: str) -> tuple[str, tuple[int, ...]]:
    """Label and colour of an altitude estimator's height line; a plug-in gets its name and a colour of its own."""
    if name in ESTIMATORS:
        return ESTIMATORS[name]
    return name, PLUGIN_COLORS[zlib.crc32(name.encode()) % len(PLUGIN_COLORS)]


def _series(estimators: Sequence[str]) -> list[_Series]:
    deg = math.degrees(1.0)
    s = [
        _Series("plots/height/true", "true_pos_w", 2, "true z", TRUE),
        _Series("plots/height/setpoint", "sp_pos_w", 2, "setpoint", SETPOINT),
        _Series("plots/height/estimate", "est_z", None, "estimate", ESTIMATE),
        *(
            _Series(f"plots/height/{re.sub(r'[^A-Za-z0-9_-]', '_', name)}", f"height_{name}", None,
                    *estimator_style(name), width=1.0 if name == "raw" else 1.5)
            for name in estimators
        ),
        *(_Series(f"plots/height/raw/{k}", col, None, k, c, points=True) for k, (col, c) in MEAS.items()),
        _Series("plots/vertical_speed/true", "true_vel_w", 2, "true vz", TRUE),
        _Series("plots/vertical_speed/estimate", "est_vz", None, "estimate vz", ESTIMATE),
    ]
    for i, axis in enumerate(("roll", "pitch", "yaw")):
        s += [
            _Series(f"plots/attitude/{axis}/setpoint", "sp_euler", i, f"{axis} setpoint", SETPOINT, deg),
            _Series(f"plots/attitude/{axis}/true", "true_euler", i, f"{axis} true", TRUE, deg),
            _Series(f"plots/attitude/{axis}/estimate", "est_euler", i, f"{axis} estimate", ESTIMATE, deg),
        ]
    s += [
        _Series(f"plots/rotors/{i + 1}", "rotor_thrust", i, f"rotor {i + 1}", ROTOR_COLORS[i])
        for i in range(4)
    ]
    s += [
        _Series(f"plots/torque/{a}", "cmd_torque_b", i, f"τ{a}", AXIS_COLORS[i]) for i, a in enumerate("xyz")
    ]
    return s


# GNSS receiver (uavctl/gnss): C/N0 and the link's J/S, fix state and stated accuracy; only where logged
JAMMER, SPOOFER, GNSS_MEAS = (230, 60, 40), (170, 60, 220), (200, 160, 0)
GNSS_SERIES = (
    _Series("plots/gnss_link/cn0", "gnss_cn0", None, "C/N0 (dB-Hz)", (40, 170, 80)),
    _Series("plots/gnss_link/js", "gnss_js", None, "J/S (dB, truth)", JAMMER),
    _Series("plots/gnss_link/ssr", "gnss_ssr", None, "spoofer S/S (dB, truth)", SPOOFER),
    _Series("plots/gnss_link/agc", "gnss_agc", None, "AGC (dB)", (60, 120, 240), width=1.0),
    _Series("plots/gnss_fix/state", "gnss_fix_state", None, "fix (0 none, 1 3D, 2 float, 3 fixed)", TRUE),
    _Series("plots/gnss_fix/hacc", "gnss_hacc", None, "hAcc (m)", ESTIMATE),
    _Series("plots/gnss_fix/vacc", "gnss_vacc", None, "vAcc (m)", (245, 200, 60), width=1.0),
    _Series("plots/gnss_fix/held_out", "est_gnss_use", None, "GNSS use (1 fused, 2 gated, 3 spoofed)", SETPOINT),
)


def interference_path(w: Window) -> str:
    """Entity of an interference event's 0/1 flag."""
    return f"interference/{w.kind}_{w.target}"


def _flag_keys(log: FlightLog) -> list[str]:
    """The interference flag entities, in the order that sets their offsets and colours."""
    return sorted({interference_path(w) for w in log.windows})


def start_position(log: FlightLog) -> tuple[float, float, float] | None:
    """The first finite true position, or None before any row is written."""
    pos = log.series["true_pos_w"][: log.n]
    ok = np.flatnonzero(np.isfinite(pos).all(axis=1))
    return tuple(float(x) for x in pos[ok[0]]) if ok.size else None


def height_range(log: FlightLog) -> tuple[float, float] | None:
    """The height axis: the true height, the setpoint and the altitude steps so far, +- HEIGHT_MARGIN_M.

    The measurements are left out on purpose: a jammed barometer's outliers would stretch the axis
    until the estimators' lines merge into one band.
    """
    s = log.series
    z = np.concatenate(
        [
            s["true_pos_w"][: log.n, 2],
            s["sp_pos_w"][: log.n, 2],
            [v for st in log.steps if st.channel == "altitude" for v in (st.before, st.after)],
        ]
    )
    z = z[np.isfinite(z)]
    if not z.size:
        return None
    return float(z.min()) - HEIGHT_MARGIN_M, float(z.max()) + HEIGHT_MARGIN_M


def outcome_text(log: FlightLog) -> str:
    """One line: "ok: flew 30.0 s" or "crashed at 13.2 s: hit the ground at 3.1 m/s"."""
    if log.outcome == "ok":
        return f"ok: flew {log.n / log.log_hz:.1f} s"
    when = f" at {log.outcome_time_s:.1f} s" if log.outcome_time_s is not None else ""
    cause = f": {log.outcome_cause}" if log.outcome_cause else ""
    return f"{log.outcome}{when}{cause}"


def _step_text(channel: str, before: float, after: float) -> str:
    if channel == "altitude":
        return f"altitude setpoint {before:.2f} -> {after:.2f} m"
    return f"{channel} setpoint {math.degrees(before):.1f} -> {math.degrees(after):.1f} deg"


def _windows_doc(log: FlightLog) -> str:
    if not log.windows:
        return "No interference in this flight."
    rows = "\n".join(f"| {w.kind} | {w.target} | {w.start_s:.2f} | {w.end_s:.2f} |" for w in log.windows)
    return f"| event | sensor | start (s) | end (s) |\n|---|---|---|---|\n{rows}\n"


def _summary_doc(log: FlightLog, finished: bool) -> str:
    outcome = outcome_text(log) if finished else "in flight"
    steps = "".join(f"\n- {s.t_s:.2f} s: {_step_text(s.channel, s.before, s.after)}" for s in log.steps)
    return (
        f"# {log.scenario}\n\ncontroller **{log.controller}**, estimator **{log.estimator}**, "
        f"seed {log.seed}, logged at {log.log_hz} Hz\n\n**Outcome:** {outcome}\n\n"
        f"## Setpoint steps{steps or ' none'}\n\n"
        f"## Interference\n{_windows_doc(log)}"
    )


def blueprint(log: FlightLog | None = None) -> rrb.Blueprint:
    """The 3D view beside a column of plots (height, interference, vertical speed, attitude, rotors, torque).

    With a `log` holding at least its first row, the height axis is fixed to `height_range(log)`, the
    interference axis to the flags' levels, and the 3D camera starts EYE_OFFSET_M from the vehicle's
    first position and follows the vehicle; without one the viewer fits the axes and camera itself.
    """
    since_start = [
        rrb.VisibleTimeRange(
            tl, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
        )
        for tl in ("sim_time", "step")
    ]
    start = start_position(log) if log is not None else None
    z_range = height_range(log) if log is not None else None
    n_flags = len(_flag_keys(log)) if log is not None else 0
    eye = None
    if start is not None:
        eye = rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=[p + d for p, d in zip(start, EYE_OFFSET_M, strict=True)],
            look_target=list(start),
            tracking_entity="/world/vehicle",
        )
    corner = rrb.PlotLegend(corner=rrb.Corner2D.RightTop)
    hidden = rrb.PlotLegend(visible=False)  # small plots: the colours are those of the height plot
    gnss_rows = []
    if log is not None and getattr(log, "emitters", []):  # a flight with jammers or spoofers
        gnss_rows.append(
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/plots/gnss_link", name="GNSS link (dB, dB-Hz)", plot_legend=corner),
                rrb.TimeSeriesView(origin="/plots/gnss_fix", name="GNSS fix and accuracy", plot_legend=corner),
            )
        )
    left = rrb.Vertical(
        rrb.Spatial3DView(
            origin="/world",
            name="vehicle",
            overrides={"/world/path": rrb.VisibleTimeRanges(since_start)},
            eye_controls=eye,
        ),
        rrb.Tabs(
            rrb.TextDocumentView(origin="/summary", name="summary"),
            rrb.TextLogView(origin="/events", name="events"),
        ),
        row_shares=[3, 1],
    )
    right = rrb.Vertical(
        rrb.TimeSeriesView(
            origin="/plots/height",
            name="height (m)",
            axis_y=rrb.ScalarAxis(range=z_range) if z_range else None,
            plot_legend=corner,
            overrides={f"/plots/height/raw/{k}": rrb.EntityBehavior(visible=False) for k in MEAS},
        ),
        rrb.TimeSeriesView(
            origin="/interference",
            name=f"interference (active: 1 + {FLAG_OFFSET:g}·i)",
            axis_y=rrb.ScalarAxis(range=(-0.15, 1.15 + FLAG_OFFSET * (n_flags - 1))) if n_flags else None,
            plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftTop),  # flags are 0 before the first event
        ),
        rrb.TimeSeriesView(origin="/plots/vertical_speed", name="vertical speed (m/s)", plot_legend=hidden),
        rrb.Horizontal(
            *(
                rrb.TimeSeriesView(origin=f"/plots/attitude/{a}", name=f"{a} (deg)", plot_legend=hidden)
                for a in ("roll", "pitch", "yaw")
            )
        ),
        rrb.Horizontal(
            rrb.TimeSeriesView(origin="/plots/rotors", name="rotor thrust (N)", plot_legend=hidden),
            rrb.TimeSeriesView(origin="/plots/torque", name="torque command (N·m)", plot_legend=corner),
        ),
        *gnss_rows,
        row_shares=[4, 3, 1.2, 2.3, 2.3, *([2.3] if gnss_rows else [])],
    )
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[2, 3]),
        rrb.TimePanel(timeline="sim_time", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def _time_ns(t_s: np.ndarray) -> np.ndarray:
    """Seconds -> timedelta64[ns], rounded (a bare float cast would truncate 0.29 s to 289999999 ns)."""
    return np.round(t_s * 1e9).astype(np.int64).astype("timedelta64[ns]")


class _Recorder:
    """Sends a FlightLog's rows to a RecordingStream; the stream's sink is chosen by the caller."""

    def __init__(self, rec: rr.RecordingStream, log: FlightLog, finished: bool) -> None:
        self.rec = rec
        self.log = log
        self.finished = finished  # the flight is over (a recording written afterwards)
        self.series = _series(log.estimators)
        self._flag_keys = _flag_keys(log)
        self._events_sent: set[tuple[str, float, str]] = set()
        self._last_path_row: int | None = None  # last finite path row already sent (to join the strips)
        self.series += [s for s in GNSS_SERIES if s.column in log.series]
        self._log_static()

    # --- static content ------------------------------------------------------------------------
    def _log_static(self) -> None:
        rec = self.rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log(
            "world/vehicle/hull",
            rr.Ellipsoids3D(half_sizes=[[0.12, 0.12, 0.05]], colors=[(230, 80, 30)], fill_mode="solid"),
            static=True,
        )
        rec.log(
            "world/vehicle/arms",
            rr.Boxes3D(
                half_sizes=[[ARM_M, 0.008, 0.008], [0.008, ARM_M, 0.008]],
                colors=[(40, 40, 40)] * 2,
                fill_mode="solid",
            ),
            static=True,
        )
        rec.log(
            "world/vehicle/rotors",
            rr.Cylinders3D(
                centers=[(x, y, 0.04) for x, y in ROTOR_XY],
                lengths=[0.004] * 4,
                radii=[0.127] * 4,
                colors=list(ROTOR_COLORS),
                labels=["1", "2", "3", "4"],
            ),
            static=True,
        )
        rec.log(
            "world/vehicle/nose",
            rr.Arrows3D(origins=[[0, 0, 0]], vectors=[[0.35, 0, 0]], colors=[(230, 60, 60)]),
            static=True,
        )
        rec.log("world/path", rr.LineStrips3D.from_fields(colors=[(255, 200, 60)], radii=[0.01]), static=True)
        rec.log("world/setpoint", rr.Points3D.from_fields(colors=[SETPOINT], radii=[0.04]), static=True)
        for s in self.series:
            style = (
                rr.SeriesPoints(colors=[s.color], names=s.label, markers="circle", marker_sizes=1.5)
                if s.points
                else rr.SeriesLines(colors=[s.color], names=s.label, widths=s.width)
            )
            rec.log(s.path, style, static=True)
        for i, key in enumerate(self._flag_keys):
            style = rr.SeriesLines(
                names=key.split("/", 1)[1],
                colors=[FLAG_COLORS[i % len(FLAG_COLORS)]],
                widths=1.5,
                interpolation_mode="StepAfter",
            )
            rec.log(key, style, static=True)
        self._log_emitters()
        self._log_docs()

    def _log_emitters(self) -> None:
        """The jammers and spoofers as labelled points in the 3D view (static, or along their tracks)."""
        rec = self.rec
        if "meas_gnss_xy" in self.log.series:
            rec.log("world/gnss", rr.Points3D.from_fields(colors=[GNSS_MEAS], radii=[0.08]), static=True)
        for e in getattr(self.log, "emitters", []):
            path = f"world/{e['kind']}s/{e['name']}"
            color = JAMMER if e["kind"] == "jammer" else SPOOFER
            pos = np.asarray(e["pos_m"], dtype=float)
            if len(pos) == 1:
                rec.log(path, rr.Points3D(pos, colors=[color], radii=[0.4], labels=[e["name"]]), static=True)
                continue
            rec.log(path, rr.Points3D.from_fields(colors=[color], radii=[0.4], labels=[e["name"]]), static=True)
            t = np.asarray(e["t_s"], dtype=float)
            rec.send_columns(
                path,
                indexes=[rr.TimeColumn("sim_time", duration=_time_ns(t))],
                columns=rr.Points3D.columns(positions=pos),
            )

    def _log_docs(self) -> None:
        md = "text/markdown"
        self.rec.log("interference", rr.TextDocument(_windows_doc(self.log), media_type=md), static=True)
        summary = _summary_doc(self.log, self.finished)
        self.rec.log("summary", rr.TextDocument(summary, media_type=md), static=True)

    # --- rows ----------------------------------------------------------------------------------
    def _send_scalars(self, path: str, t: np.ndarray, rows: np.ndarray, v: np.ndarray, full: list) -> None:
        """Send the finite values of `v`; `full` is the index of all the rows, reused when none is NaN."""
        ok = np.isfinite(v)
        if ok.all():
            self.rec.send_columns(path, indexes=full, columns=rr.Scalars.columns(scalars=v))
        elif ok.any():
            index = self._index(t[ok], rows[ok])
            self.rec.send_columns(path, indexes=index, columns=rr.Scalars.columns(scalars=v[ok]))

    @staticmethod
    def _index(t: np.ndarray, rows: np.ndarray) -> list[rr.TimeColumn]:
        return [rr.TimeColumn("sim_time", duration=_time_ns(t)), rr.TimeColumn("step", sequence=rows)]

    def send(self, start: int, end: int) -> None:
        """Send rows [start, end) of every series."""
        sr = self.log.series
        t_all = sr["t_s"][start:end]
        has_t = np.isfinite(t_all)
        if not has_t.any():
            return
        rows = np.arange(start, end)[has_t]
        t = t_all[has_t]
        full = self._index(t, rows)
        for s in self.series:
            col = sr[s.column][start:end][has_t]
            v = col if s.index is None else col[:, s.index]
            self._send_scalars(s.path, t, rows, v * s.scale if s.scale != 1.0 else v, full)
        self._send_pose(t, rows, sr["true_pos_w"][start:end][has_t], sr["true_quat"][start:end][has_t])
        sp = sr["sp_pos_w"][start:end][has_t]
        ok = np.isfinite(sp).all(axis=1)
        if ok.any():
            self.rec.send_columns(
                "world/setpoint",
                indexes=self._index(t[ok], rows[ok]),
                columns=rr.Points3D.columns(positions=sp[ok]),
            )
        if "meas_gnss_xy" in sr:  # the receiver's position (a spoofer's drag-off walks it away)
            g = np.column_stack([sr["meas_gnss_xy"][start:end][has_t], sr["meas_gnss_z"][start:end][has_t]])
            ok = np.isfinite(g).all(axis=1)
            if ok.any():
                self.rec.send_columns(
                    "world/gnss", indexes=self._index(t[ok], rows[ok]), columns=rr.Points3D.columns(positions=g[ok])
                )
        windows = {key: [w for w in self.log.windows if interference_path(w) == key] for key in self._flag_keys}
        for i, (key, ws) in enumerate(windows.items()):
            flag = np.zeros(t.size)
            for w in ws:
                flag[(t >= w.start_s) & (t < w.end_s)] = 1.0 + FLAG_OFFSET * i
            self._send_scalars(key, t, rows, flag, full)
        health = self.log.health[start:end][has_t]
        for j, name in enumerate(self.log.health_names):  # the EKF's verdict: 0 healthy, 1 suspect, 2 isolated
            self._send_scalars(f"health/{name}", t, rows, health[:, j].astype(float), full)
        self._send_events(float(t[-1]))

    def _send_pose(self, t: np.ndarray, rows: np.ndarray, pos: np.ndarray, quat_wxyz: np.ndarray) -> None:
        ok = np.isfinite(pos).all(axis=1) & np.isfinite(quat_wxyz).all(axis=1)
        if not ok.any():
            return
        t, rows, pos = t[ok], rows[ok], pos[ok]
        self.rec.send_columns(
            "world/vehicle",
            indexes=self._index(t, rows),
            columns=rr.Transform3D.columns(
                translation=pos, quaternion=quat_wxyz[ok][:, [1, 2, 3, 0]]
            ),  # xyzw
        )
        # the path as strips of ~0.1 s, each starting at the previous strip's last point
        seg = max(1, round(PATH_SEGMENT_S * self.log.log_hz))
        strips, last = [], []
        prev = self._last_path_row
        for i in range(0, rows.size, seg):
            j = min(i + seg, rows.size)
            pts = pos[i:j]
            if prev is not None:
                pts = np.vstack([self.log.series["true_pos_w"][prev], pts])
            if len(pts) >= 2:
                strips.append(pts)
                last.append(j - 1)
            prev = int(rows[j - 1])
        self._last_path_row = prev
        if strips:
            idx = np.array(last)
            self.rec.send_columns(
                "world/path",
                indexes=self._index(t[idx], rows[idx]),
                columns=rr.LineStrips3D.columns(strips=strips),
            )

    def _events(self, finished: bool) -> list[tuple[str, float, str, str]]:
        log = self.log
        ev = [
            ("events/setpoints", s.t_s, _step_text(s.channel, s.before, s.after), "INFO") for s in log.steps
        ]
        for w in log.windows:
            ev.append(("events/interference", w.start_s, f"{w.kind} on {w.target} starts", "WARN"))
            ev.append(("events/interference", w.end_s, f"{w.kind} on {w.target} ends", "INFO"))
        for e in log.health_events:
            text = f"{e.sensor} {e.state}" + (f": {e.reason}" if e.reason else "")
            ev.append(("events/health", e.t_s, text, {"isolated": "ERROR", "suspect": "WARN"}.get(e.state, "INFO")))
        if finished:
            level = "INFO" if log.outcome == "ok" else "ERROR"
            ev.append(("events/outcome", self._t_end(), outcome_text(log), level))
        return ev

    def _t_end(self) -> float:
        """When the flight ended: the outcome time, else the end of the log."""
        log = self.log
        return log.outcome_time_s if log.outcome_time_s is not None else log.n / log.log_hz

    def _send_events(self, t_until: float, finished: bool = False) -> None:
        new = [e for e in self._events(finished) if e[1] <= t_until and e[:3] not in self._events_sent]
        for path, group in itertools.groupby(sorted(new), key=lambda e: e[0]):
            g = list(group)
            self._events_sent.update(e[:3] for e in g)
            times = np.array([e[1] for e in g])
            self.rec.send_columns(
                path,
                indexes=self._index(times, np.round(times * self.log.log_hz).astype(np.int64)),
                columns=rr.TextLog.columns(text=[e[2] for e in g], level=[e[3] for e in g]),
            )

    def finish(self) -> None:
        """Log the outcome and the final summary (call after the last `send`)."""
        self._send_events(self._t_end(), finished=True)  # events after a crash never happened
        if not self.finished:  # live: the summary so far said "in flight"
            self.finished = True
            self._log_docs()


def write_recording(log: FlightLog, path: Path, recording_id: str | None = None) -> None:
    """Write the flight to `path` (.rrd) with the blueprint, atomically (temporary name, then rename)."""
    with rrd_file(path, recording_id) as rec:
        rec.send_blueprint(blueprint(log), make_active=False, make_default=True)  # as save(default_blueprint=)
        recorder = _Recorder(rec, log, finished=True)
        recorder.send(0, log.n)
        recorder.finish()


@contextlib.contextmanager
def rrd_file(path: Path, recording_id: str | None = None) -> Iterator[rr.RecordingStream]:
    """A recording stream whose data is written to `path` (.rrd) when the block ends, atomically.

    The data is encoded in memory (Rerun's binary stream) and written by Python, not by Rerun's file sink
    (`save`): that sink reports no failed write, and on a full disk it never returns (Rerun 0.41). Here a
    full disk is an OSError naming `path`, and no truncated file is left under its name.
    """
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    stream = rec.binary_stream()
    try:
        yield rec
        data = stream.read(flush=True) or b""
    finally:
        rec.disconnect()
    data += stream.read(flush=True) or b""  # anything the disconnect sent (none seen, but it may)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


class LiveStream:
    """Streams a flight to a Rerun viewer while it runs; call `send` with each batch of new rows.

    With `url` it connects to a running viewer; otherwise with `spawn` it starts a native viewer
    (which needs a display), else it connects to the default local viewer. `save_path` streams to a
    .rrd file instead of a viewer (for tests and headless runs). Fails at once with ConnectionError or
    RuntimeError when there is no viewer to talk to, instead of buffering silently.

    The blueprint needs the vehicle's first position (camera) and height (axis): if the log has no row
    yet, it is sent with the first batch that has one. Its height axis then spans the start, the first
    setpoint and the scheduled altitude steps (`height_range` of the log so far).
    """

    def __init__(
        self,
        log: FlightLog,
        spawn: bool = True,
        url: str | None = None,
        *,
        save_path: Path | None = None,
        recording_id: str | None = None,
        port: int = 9876,
    ) -> None:
        self.rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        self._log = log
        self._blueprint_sent = start_position(log) is not None
        bp = blueprint(log) if self._blueprint_sent else None
        if save_path is not None:
            self.rec.save(save_path, default_blueprint=bp)
        elif url is not None or not spawn:
            url = url or DEFAULT_URL
            check_reachable(url)
            self.rec.connect_grpc(url, default_blueprint=bp)
        else:
            if not has_display():
                raise RuntimeError(
                    "cannot start a Rerun viewer window: no display (DISPLAY and WAYLAND_DISPLAY are unset); "
                    "run `rerun --web-viewer --bind 127.0.0.1` and pass its URL, or view the .rrd afterwards"
                )
            url = f"rerun+http://127.0.0.1:{port}/proxy"
            # spawn without connecting, so that a viewer that failed to start is an error, not a stall
            rr.spawn(port=port, connect=False, recording=self.rec, executable_path=str(rerun_binary()))
            try:
                check_reachable(url)
            except ConnectionError as e:
                raise RuntimeError(f"the spawned Rerun viewer did not come up on port {port}: {e}") from e
            self.rec.connect_grpc(url, default_blueprint=bp)
        self._recorder = _Recorder(self.rec, log, finished=False)
        self._closed = False

    def send(self, start_row: int, end_row: int) -> None:
        """Send rows [start_row, end_row) of every series (and the blueprint, once row 0 is there)."""
        self._recorder.send(start_row, end_row)
        if not self._blueprint_sent and start_position(self._log) is not None:
            self._blueprint_sent = True
            self.rec.send_blueprint(blueprint(self._log), make_active=True, make_default=True)

    def close(self) -> None:
        """Send the outcome and disconnect (idempotent)."""
        if not self._closed:
            self._closed = True
            self._recorder.finish()
            self.rec.disconnect()

    def __enter__(self) -> LiveStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
