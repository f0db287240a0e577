"""FlightLog: the time series of one flight, as preallocated numpy columns at the log rate.

Columns (N rows, one per log tick; NaN where a value did not exist at that tick):
  t_s                      s
  true_pos_w (N,3)         m, world            true_vel_w (N,3)   m/s, world
  true_euler (N,3)         rad roll/pitch/yaw  true_omega_b (N,3) rad/s, body
  true_quat (N,4)          w,x,y,z body->world
  meas_baro_z              m, last barometer height delivered since the previous row (NaN: none)
  meas_gnss_z              m, last RTK/GNSS height delivered (NaN: none)
  meas_gnss_fix            0 none, 1 m-level GNSS, 2 RTK fixed (of that sample; 0 when none)
  meas_range_z             m, last ultrasonic height (range turned into height) delivered (NaN: none)
  meas_gnss_xy (N,2)       m, world: the receiver's horizontal position, newest delivered (held; NaN: no fix)
  gnss_fix_state           the receiver's fix: 0 none, 1 3D, 2 RTK float, 3 RTK fixed (newest delivered, held)
  gnss_cn0, gnss_agc       dB-Hz, dB: its reported C/N0 and AGC gain reduction (jamming indicator)
  gnss_hacc, gnss_vacc     m: its stated horizontal and vertical accuracy
  gnss_js, gnss_ssr        dB, truth at the antenna: the jammers' total J/S, the strongest spoofer's power
                           over the authentic signal (NaN: none powered); uavctl/gnss/receiver.py
  gnss_spoofed             truth: 1 while a spoofer holds the receiver
  est_gnss_use             the horizontal filter's use of GNSS: 0 none, 1 fused, 2 rejected, 3 held out (spoofing)
  est_z, est_vz            m, m/s: the estimate the controllers used
  est_z_std, est_vz_std    m, m/s: its 1-sigma
  est_source               code of the active height source (HEIGHT_SOURCES index)
  est_euler (N,3)          rad, attitude estimate the controllers used
  est_pos_xy (N,2)         m, horizontal estimate
  height_<name>            m, each altitude estimator run side by side on the same measurements, one
                           column per name in `estimators` (the built-ins, and a plug-in that flies);
                           only the one named in `estimator` closes the loop
  sp_pos_w (N,3)           m, position setpoint (z = altitude setpoint)
  sp_euler (N,3)           rad, attitude setpoint given to the attitude controller
  cmd_collective           N, collective thrust command
  cmd_torque_b (N,3)       N·m, torque command
  rotor_cmd (N,4)          N, rotor thrust commands after the mixer
  rotor_thrust (N,4)       N, thrust the rotors produce (after the motor lag)
  health (N,S)             int8, each sensor's state as the altitude EKF judges it (names in `health_names`):
                           0 healthy, 1 suspect, 2 isolated (HEALTH_STATES); the reasons are in `health_events`
The altitude EKF's own record (it flies in every flight, beside the estimator that closes the loop):
  ekf_track (M,6)          t, z, vz, P_zz, P_zv, P_vv at each EKF step (for NEES against the truth)
  ekf_nis (K,3)            t, sensor index (in `health_names`), y²/S of each height sample
Metadata: scenario, controller, estimator, seed, log_hz, hold_s, outcome ("ok" | "crashed" | "diverged" |
"error": a plug-in failed, the cause says how),
outcome_time_s, outcome_cause, windows (interference: kind, target, start_s, end_s) and
steps (setpoint steps: channel, t_s, value before, value after; angles in rad, altitude in m) and
emitters (GNSS jammers and spoofers: kind, name, t_s and pos_m lists; uavctl.gnss.sources.tracks).
outcome_time_s, outcome_cause, windows (interference: kind, target, start_s, end_s),
steps (setpoint steps: channel, t_s, value before, value after; angles in rad, altitude in m) and
health_events (t_s, sensor, state, reason: each change of a sensor's state), and physical (the drawn
vehicle, only when the scenario randomizes: uavctl/randomize.py).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uavctl.atomic import atomic_path

HEIGHT_SOURCES = ("none", "ultrasonic", "rtk", "gnss", "baro")
HEALTH_STATES = ("healthy", "suspect", "isolated")  # the codes of `FlightLog.health`
_EKF_RECORD = ("ekf_track", "ekf_nis")  # the EKF's arrays saved beside the series
SERIES_SHAPES: dict[str, tuple[int, ...]] = {
    "t_s": (),
    "true_pos_w": (3,),
    "true_vel_w": (3,),
    "true_euler": (3,),
    "true_omega_b": (3,),
    "true_quat": (4,),
    "meas_baro_z": (),
    "meas_gnss_z": (),
    "meas_gnss_fix": (),
    "meas_range_z": (),
    "meas_gnss_xy": (2,),
    "gnss_fix_state": (),
    "gnss_cn0": (),
    "gnss_agc": (),
    "gnss_hacc": (),
    "gnss_vacc": (),
    "gnss_js": (),
    "gnss_ssr": (),
    "gnss_spoofed": (),
    "est_gnss_use": (),
    "est_z": (),
    "est_vz": (),
    "est_z_std": (),
    "est_vz_std": (),
    "est_source": (),
    "est_euler": (3,),
    "est_pos_xy": (2,),
    "sp_pos_w": (3,),
    "sp_euler": (3,),
    "cmd_collective": (),
    "cmd_torque_b": (3,),
    "rotor_cmd": (4,),
    "rotor_thrust": (4,),
}




class Columns:
    """Where each series sits in a log row, by name: `COL.est_z` is an index, `COL.true_pos_w` a slice.

    The stages write a row by name (`row[COL.est_z] = alt.z_m`, `row[COL.true_pos_w] = pos_list`) into a
    list of ROW_WIDTH floats that the logger stores in one numpy assignment; adding a column is one
    SERIES_SHAPES entry plus one such assignment in the stage that owns the value.
    """

    def __init__(self, shapes: dict[str, tuple[int, ...]]) -> None:
        col = 0
        self._where: dict[str, int | slice] = {}
        for name, shape in shapes.items():
            width = int(np.prod(shape))
            self._where[name] = col if shape == () else slice(col, col + width)
            col += width
        self.__dict__.update(self._where)
        self.width = col

    def __getitem__(self, name: str) -> int | slice:
        return self._where[name]

    def names(self) -> tuple[str, ...]:
        return tuple(self._where)

    def __getattr__(self, name: str) -> int | slice:  # only reached for a name that is no column
        raise AttributeError(f"no log column {name!r} (flightlog.SERIES_SHAPES)")


COL = Columns(SERIES_SHAPES)
ROW_WIDTH = COL.width  # floats of the fixed columns; each flight's height_<name> columns follow them
HEIGHT_PREFIX = "height_"


@dataclass(frozen=True)
class Window:
    """An interference event's window."""

    kind: str
    target: str
    start_s: float
    end_s: float


@dataclass(frozen=True)
class Step:
    """A setpoint step on one channel ("roll", "pitch", "yaw" in rad, "altitude" in m)."""

    channel: str
    t_s: float
    before: float
    after: float


@dataclass(frozen=True)
class HealthEvent:
    """A change of one sensor's state (HEALTH_STATES) at t_s, with the detector's reason."""

    t_s: float
    sensor: str
    state: str
    reason: str


@dataclass
class FlightLog:
    """Columns of one flight plus what it was and how it ended. Build with `FlightLog.allocate`."""

    series: dict[str, np.ndarray]
    health: np.ndarray
    health_names: tuple[str, ...]
    scenario: str
    controller: str
    estimator: str
    seed: int
    log_hz: int
    n: int = 0  # rows written so far
    outcome: str = "ok"
    outcome_time_s: float | None = None
    outcome_cause: str = ""
    windows: list[Window] = field(default_factory=list)
    steps: list[Step] = field(default_factory=list)
    emitters: list[dict] = field(default_factory=list)
    hold_s: float = 0.0
    # m, the body origin's height standing level on the ground (`Plant.rest_height_m`): the time in the air
    # counts from it. None in logs written before it was recorded (the metrics then take quad_plus.xml's).
    rest_height_m: float | None = None
    physical: dict | None = None  # the drawn physical values, when the scenario randomizes (uavctl/randomize.py)
    health_events: list[HealthEvent] = field(default_factory=list)
    ekf_track: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    ekf_nis: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    table: np.ndarray | None = field(default=None, repr=False)
    columns: Columns | None = field(default=None, repr=False)  # where each series sits in `table`'s rows
    """(rows, width) while the flight writes: `series` are column views of it (at `COL`, then the height_<name>
    columns), so the logger stores a row with one assignment of floats (one numpy call, not 26)."""

    @classmethod
    def allocate(
        cls,
        rows: int,
        health_names: tuple[str, ...],
        estimators: tuple[str, ...] | None = None,
        **meta,
    ) -> FlightLog:
        """`rows` rows of NaN, with a height_<name> column (after the fixed ones) for each of `estimators`
        (default: the built-in altitude estimators)."""
        if estimators is None:
            from uavctl.registry import ALTITUDE_ESTIMATORS

            estimators = ALTITUDE_ESTIMATORS.builtins()
        columns = Columns({**SERIES_SHAPES, **{HEIGHT_PREFIX + name: () for name in estimators}})
        table = np.full((rows, columns.width), np.nan)
        series = {k: table[:, columns[k]] for k in columns.names()}
        health = np.zeros((rows, len(health_names)), dtype=np.int8)
        return cls(series=series, health=health, health_names=health_names, table=table, columns=columns, **meta)

    @property
    def estimators(self) -> tuple[str, ...]:
        """The altitude estimators run side by side in this flight (each has a height_<name> column)."""
        return tuple(k.removeprefix(HEIGHT_PREFIX) for k in self.series if k.startswith(HEIGHT_PREFIX))

    def height_of(self, estimator: str) -> np.ndarray:
        """The height (m) estimator `estimator` gave, side by side (its height_<name> column), trimmed."""
        return self.series[HEIGHT_PREFIX + estimator][: self.n]

    def to_pandas(self):
        """The columns as a pandas DataFrame indexed by t_s (vector columns split as name[0], name[1], ...;
        health as health.<sensor>), with the metadata in `.attrs`. Needs pandas (not a dependency)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("FlightLog.to_pandas needs pandas: pip install pandas") from None
        cols: dict[str, np.ndarray] = {}
        for name, col in self.series.items():
            col = col[: self.n]
            if col.ndim == 1:
                cols[name] = col
            else:
                cols.update({f"{name}[{i}]": col[:, i] for i in range(col.shape[1])})
        for i, name in enumerate(self.health_names):
            cols[f"health.{name}"] = self.health[: self.n, i]
        df = pd.DataFrame(cols).set_index("t_s")
        df.attrs.update(self.meta())
        return df

    def __getattr__(self, name: str) -> np.ndarray:
        """Column access as attributes (log.t_s), trimmed to the rows written."""
        series = self.__dict__.get("series")
        if series is not None and name in series:
            return series[name][: self.n]
        raise AttributeError(name)

    def trim(self) -> None:
        """Drop the unwritten rows (after a flight that ended early); columns become contiguous arrays."""
        self.series = {k: np.ascontiguousarray(v[: self.n]) for k, v in self.series.items()}
        self.health = self.health[: self.n]
        self.table = self.columns = None

    def meta(self) -> dict:
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "estimator": self.estimator,
            "seed": self.seed,
            "log_hz": self.log_hz,
            "hold_s": self.hold_s,
            "rest_height_m": self.rest_height_m,
            "outcome": self.outcome,
            "outcome_time_s": self.outcome_time_s,
            "outcome_cause": self.outcome_cause,
            "health_names": list(self.health_names),
            "windows": [w.__dict__ for w in self.windows],
            "steps": [s.__dict__ for s in self.steps],
            "emitters": self.emitters,
            "health_events": [e.__dict__ for e in self.health_events],
            **({"physical": self.physical} if self.physical is not None else {}),
        }

    def save_npz(self, path: Path) -> None:
        """Write the columns and metadata to `path` atomically (temporary file, then rename)."""
        path = Path(path)
        arrays = {k: v[: self.n] for k, v in self.series.items()}
        arrays["health"] = self.health[: self.n]
        arrays["ekf_track"] = self.ekf_track
        arrays["ekf_nis"] = self.ekf_nis
        arrays["meta_json"] = np.array(json.dumps(self.meta()))
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)

    @classmethod
    def load_npz(cls, path: Path) -> FlightLog:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta_json"]))
            series = {k: z[k] for k in z.files if k not in ("health", "meta_json", *_EKF_RECORD)}
            health = z["health"]
            extra = {k: z[k] for k in _EKF_RECORD if k in z}
        log = cls(
            series=series,
            health=health,
            health_names=tuple(meta.pop("health_names")),
            windows=[Window(**w) for w in meta.pop("windows")],
            steps=[Step(**s) for s in meta.pop("steps")],
            emitters=meta.pop("emitters", []),
            health_events=[HealthEvent(**e) for e in meta.pop("health_events", [])],
            **extra,
            **meta,
        )
        log.n = len(series["t_s"])
        return log
