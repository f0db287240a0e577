"""Flight metrics from a FlightLog: step response, tracking error, estimate error, control effort.

The helpers are numpy on arrays (the lag search's inner loop is a compiled kernel). `flight_metrics`
assembles them into a JSON-ready nested dict: angles in degrees (users read them), heights in metres,
times in seconds. Rows where a value is NaN (missing measurement, unwritten row) are skipped; a metric
that cannot be computed is None, never NaN. Everything is deterministic: the same log gives the same numbers.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np

from uavctl.estimator_metrics import fdi_metrics
from uavctl.flightlog import FlightLog, Step, Window
from uavctl.jit import kernel

ANGLE_CHANNELS = ("roll", "pitch", "yaw")
CHANNELS = (*ANGLE_CHANNELS, "altitude")
SETTLING_BAND = 0.02  # settled = within 2% of the step size of the final value
RISE_LOW, RISE_HIGH = 0.1, 0.9  # rise time from 10% to 90% of the step
STEADY_STATE_S = 1.0  # s, the segment's tail y_final is taken over when the post-settle window is short
# s, the step's transient window: 5x the 0.2 s rise time the controllers are tuned to (they settle within
# ~0.5 s), and before the AHRS's slow wander under jamming (its excursions peak 1.5-2.4 s after the step)
TRANSIENT_S = 1.0
POST_MIN_S = 0.5  # s, shortest post-settle window y_final and the wander are measured over
LAG_MAX_S = 2.0  # lag search range (both signs)
LAG_MIN_CORRELATION = 0.5  # below this the signals share too little motion to define a lag
CLIMB_FRACTION = 0.9  # altitude loss counts once the vehicle has climbed 90% of the way to the setpoint
# m, models/quad_plus.xml standing on its legs (legs at z = -0.1 m, radius 0.012 m): the rest height of
# logs that do not record their own (FlightLog.rest_height_m)
REST_HEIGHT_M = 0.112
AIR_MARGIN_M = 0.02  # airborne = body origin more than this above its resting height
MEASUREMENTS = {"baro": "meas_baro_z", "range": "meas_range_z", "gnss": "meas_gnss_z"}


def num(x: float | np.floating | None) -> float | None:
    """A finite float, or None (JSON has no NaN)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


# --- array helpers ------------------------------------------------------------------------------
def rms(e: np.ndarray) -> float | None:
    """Root mean square of the finite entries of `e`."""
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e * e))) if e.size else None


def peak_abs(e: np.ndarray) -> float | None:
    """Largest |e| over the finite entries."""
    e = e[np.isfinite(e)]
    return float(np.max(np.abs(e))) if e.size else None


def wrap_deg(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-180, 180) degrees, so that a yaw error across ±180° stays small."""
    return (a + 180.0) % 360.0 - 180.0


def crossing_time(t: np.ndarray, r: np.ndarray, level: float) -> float | None:
    """First time the normalised response `r` reaches `level`, linearly interpolated between samples."""
    above = np.flatnonzero(r >= level)
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(t[0])
    # linear interpolation between samples i-1 (below) and i (at or above)
    frac = (level - r[i - 1]) / (r[i] - r[i - 1])
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def step_response(t: np.ndarray, y: np.ndarray, t_step: float, before: float, after: float) -> dict:
    """Transient and post-settle numbers of `y(t)` for a step `before` -> `after` at t_step.

    `t`, `y` cover the step's segment (from the step to the next step on the channel, or the end of the
    flight); NaN rows are dropped. The segment is cut in two: the transient window, TRANSIENT_S after the
    step, and the post-settle window, the rest. Where the response settles, y_final, is the mean over
    the post-settle window (over the segment's last STEADY_STATE_S if that window is shorter than
    POST_MIN_S). As MATLAB's `stepinfo`, the response is measured from y0 = y[0] against where it
    settles: r = (y − y0)/(y_final − y0), so a steady offset (an estimator's bias, which the steady-state
    error reports) is not counted as overshoot.
    - overshoot_pct: max(r) − 1 over the transient window only, in percent (0 if r stays below 1), so
      that slow wander after the response has settled (an AHRS drifting under jamming) is not taken for
      step overshoot;
    - rise_time_s: r from 0.1 to 0.9; settling_time_s: from the step to the first sample after which
      |y − y_final| stays within 2% of |y_final − y0| (None if the segment ends outside the band);
    - wander_rms, wander_peak: RMS and largest |y − y_final| over the post-settle window (channel units);
    - steady_state_error: after − y_final.
    If the response does not move in the step's direction, only the steady-state error (and wander) is given.
    """
    keys = ("overshoot_pct", "rise_time_s", "settling_time_s", "steady_state_error", "wander_rms", "wander_peak")
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    if t.size == 0 or after == before:
        return dict.fromkeys(keys)
    post = t >= t_step + TRANSIENT_S
    if t[-1] - (t_step + TRANSIENT_S) < POST_MIN_S:
        post = t >= t[-1] - STEADY_STATE_S
    y_final = float(np.mean(y[post]))
    wander = {"wander_rms": rms(y[post] - y_final), "wander_peak": peak_abs(y[post] - y_final)}
    size = y_final - y[0]
    if size * (after - before) <= 0.0:
        return {**dict.fromkeys(keys), **wander, "steady_state_error": num(after - y_final)}
    r = (y - y[0]) / size
    transient = t < t_step + TRANSIENT_S
    t10 = crossing_time(t, r, RISE_LOW)
    t90 = crossing_time(t, r, RISE_HIGH)
    outside = np.flatnonzero(np.abs(y - y_final) > SETTLING_BAND * abs(size))
    if outside.size == 0:
        settling = t[0] - t_step
    elif outside[-1] == t.size - 1:
        settling = None
    else:
        settling = t[outside[-1] + 1] - t_step
    return {
        "overshoot_pct": num(max(0.0, float(np.max(r[transient])) - 1.0) * 100.0) if transient.any() else None,
        "rise_time_s": num(t90 - t10) if t10 is not None and t90 is not None else None,
        "settling_time_s": num(settling),
        "steady_state_error": num(after - y_final),
        **wander,
    }


def total_variation_rate(t: np.ndarray, u: np.ndarray) -> float | None:
    """Σ|Δu| per second over the finite samples of `u` (command jitter)."""
    ok = np.isfinite(t) & np.isfinite(u)
    t, u = t[ok], u[ok]
    if t.size < 2 or t[-1] <= t[0]:
        return None
    return float(np.sum(np.abs(np.diff(u))) / (t[-1] - t[0]))


def _fill_gaps(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """`x` with NaN rows linearly interpolated in time (ends held)."""
    ok = np.isfinite(x)
    if ok.all():
        return x
    return np.interp(t, t[ok], x[ok])


def _detrend(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """`x` minus its least-squares straight line in `t`."""
    slope, offset = np.polyfit(t - t[0], x, 1)
    return x - (offset + slope * (t - t[0]))


def lag_by_xcorr(
    t: np.ndarray, ref: np.ndarray, sig: np.ndarray, max_lag_s: float = LAG_MAX_S
) -> float | None:
    """Delay (s) of `sig` behind `ref`, by cross-correlation of the linearly detrended signals.

    For each integer lag L (samples, |L| ≤ max_lag) the Pearson correlation of ref[k] with sig[k + L]
    over their overlap is computed; the best lag is refined by a parabola through its neighbours.
    Positive = `sig` lags `ref`. Detrended signals rather than derivatives: the derivative of a noisy
    estimate is mostly noise at 100 Hz, while the detrended height keeps the slow motion both share.
    None when there are too few rows, when the best correlation is below 0.5 (no common motion, e.g. a
    still hover) or when the best lag sits at the edge of the search range.
    """
    ok = np.isfinite(t)
    t, ref, sig = t[ok], ref[ok], sig[ok]
    both = np.isfinite(ref) & np.isfinite(sig)
    if both.sum() < 10:
        return None
    first, last = np.flatnonzero(both)[[0, -1]]
    t, ref, sig = t[first : last + 1], ref[first : last + 1], sig[first : last + 1]
    dt = float(np.median(np.diff(t)))
    n = t.size
    max_lag = min(round(max_lag_s / dt), n // 4)
    if max_lag < 2:
        return None
    a = _detrend(_fill_gaps(t, ref), t)
    b = _detrend(_fill_gaps(t, sig), t)
    lags = np.arange(-max_lag, max_lag + 1)
    corr = np.empty(lags.size)
    _lag_correlations(a, b, max_lag, corr)
    if not np.isfinite(corr).any():
        return None
    k = int(np.nanargmax(corr))
    if corr[k] < LAG_MIN_CORRELATION or k in (0, lags.size - 1):
        return None
    c0, c1, c2 = corr[k - 1], corr[k], corr[k + 1]
    curv = c0 - 2.0 * c1 + c2
    delta = 0.5 * (c0 - c2) / curv if curv < 0.0 else 0.0
    return num((lags[k] + delta) * dt)


@kernel
def _lag_correlations(a: np.ndarray, b: np.ndarray, max_lag: int, corr: np.ndarray) -> None:
    """corr[i] = the Pearson correlation of a[k] with b[k + L] over their overlap, for L = i - max_lag.

    Two passes per lag (the means, then the centred sums), as numerically sound as centring first; one
    compiled loop instead of six numpy calls per lag (a 20 s flight's 401 lags cost ~10 ms that way).
    """
    n = a.size
    for i in range(2 * max_lag + 1):
        lag = i - max_lag
        ia, ib = max(0, -lag), max(0, lag)
        m = n - abs(lag)
        sa = sb = 0.0
        for k in range(m):
            sa += a[ia + k]
            sb += b[ib + k]
        ma, mb = sa / m, sb / m
        sxy = sxx = syy = 0.0
        for k in range(m):
            x = a[ia + k] - ma
            y = b[ib + k] - mb
            sxy += x * y
            sxx += x * x
            syy += y * y
        den = math.sqrt(sxx * syy)
        corr[i] = sxy / den if den > 0.0 else math.nan


def nees_mean(err: np.ndarray, std: np.ndarray) -> float | None:
    """Mean normalised estimation error squared, (e/σ)², over rows with a finite error and σ > 0.

    For a consistent 1-D estimate it is 1; much larger means the filter is overconfident.
    """
    ok = np.isfinite(err) & np.isfinite(std) & (std > 0.0)
    if not ok.any():
        return None
    return float(np.mean((err[ok] / std[ok]) ** 2))


def window_mask(t: np.ndarray, w: Window) -> np.ndarray:
    """Rows inside the interference window [start_s, end_s)."""
    return (t >= w.start_s) & (t < w.end_s)


def climbed_mask(t: np.ndarray, z: np.ndarray, sp: np.ndarray, step_times: list[float]) -> np.ndarray:
    """Rows where a drop below the altitude setpoint counts as altitude lost.

    The flight is cut at each altitude step. In each segment the rows before the vehicle has climbed
    90% of the way from its height at the segment start to the setpoint are excluded (a take-off or a
    step up is not a loss); a segment that starts at or above its setpoint counts from its first row.
    """
    mask = np.zeros(t.size, dtype=bool)
    bounds = [-math.inf, *step_times, math.inf]
    for lo, hi in itertools.pairwise(bounds):
        rows = np.flatnonzero((t >= lo) & (t < hi) & np.isfinite(z) & np.isfinite(sp))
        if rows.size == 0:
            continue
        gap = max(float(sp[rows[0]] - z[rows[0]]), 0.0)
        reached = np.flatnonzero(z[rows] >= sp[rows] - (1.0 - CLIMB_FRACTION) * gap)
        if reached.size:
            mask[rows[reached[0] :]] = True
    return mask


def max_drop(z: np.ndarray, sp: np.ndarray, mask: np.ndarray) -> float | None:
    """Largest sp − z over the masked rows (0 if z never fell below the setpoint)."""
    d = (sp - z)[mask]
    d = d[np.isfinite(d)]
    return float(max(0.0, np.max(d))) if d.size else None


# --- per-section assembly -----------------------------------------------------------------------
def _channel_signals(log: FlightLog, channel: str, estimate: bool = False) -> tuple[np.ndarray, np.ndarray, float]:
    """(response, setpoint, scale) of a channel in report units: degrees for angles, metres for altitude.
    The response is the truth, or with `estimate` what the controllers saw (the attitude or height estimate)."""
    if channel == "altitude":
        return (log.est_z if estimate else log.true_pos_w[:, 2]), log.sp_pos_w[:, 2], 1.0
    i = ANGLE_CHANNELS.index(channel)
    y = np.degrees((log.est_euler if estimate else log.true_euler)[:, i])
    sp = np.degrees(log.sp_euler[:, i])
    if channel == "yaw":
        ok = np.isfinite(y)
        y = y.copy()
        y[ok] = np.degrees(np.unwrap(np.radians(y[ok])))  # continuous yaw, so a step across ±180° is one step
    return y, sp, math.degrees(1.0)


def _step_metrics(t: np.ndarray, y: np.ndarray, step: Step, t_end: float, scale: float, yaw: bool) -> dict:
    seg = (t >= step.t_s) & (t < t_end)
    before, after = step.before * scale, step.after * scale
    ys = y[seg]
    if yaw:  # a yaw step turns the short way; the unwrapped yaw is moved to the 360° branch of `before`
        after = before + float(wrap_deg(np.asarray(after - before)))
        if np.isfinite(ys).any():
            first = ys[np.isfinite(ys)][0]
            ys = ys - 360.0 * np.round((first - before) / 360.0)
    response = step_response(t[seg], ys, step.t_s, before, after)
    return {"t_s": step.t_s, "from": step.before * scale, "to": step.after * scale, **response}


def channel_metrics(log: FlightLog, channel: str) -> dict | None:
    """Step response, tracking error and per-window error of one channel, or None if it has no setpoint."""
    t = log.t_s
    y, sp, scale = _channel_signals(log, channel)
    if not np.isfinite(sp).any():
        return None
    steps = sorted((s for s in log.steps if s.channel == channel), key=lambda s: s.t_s)
    ends = [*(s.t_s for s in steps[1:]), math.inf][: len(steps)]
    yaw = channel == "yaw"
    per_step = [_step_metrics(t, y, s, end, scale, yaw) for s, end in zip(steps, ends, strict=True)]
    err = y - sp
    if channel != "altitude":
        err = wrap_deg(err)
    after_first = t >= steps[0].t_s if steps else np.ones(t.size, dtype=bool)
    first = per_step[0] if per_step else {}
    step_keys = ("overshoot_pct", "rise_time_s", "settling_time_s", "steady_state_error", "wander_rms", "wander_peak")
    # the first step again, against the estimate the controllers saw (truth above)
    y_est = _channel_signals(log, channel, estimate=True)[0]
    first_est = _step_metrics(t, y_est, steps[0], ends[0], scale, yaw) if steps else {}
    out: dict = {
        "unit": "m" if channel == "altitude" else "deg",
        "step": {k: first[k] for k in ("t_s", "from", "to")} if first else None,
        **{k: first.get(k) for k in step_keys},
        "vs_estimate": {k: first_est.get(k) for k in step_keys} if first_est else None,
        "rms_error": rms(err[after_first]),
        "peak_error": peak_abs(err[after_first]),
        "steps": per_step,
    }
    climbed = climbed_mask(t, y, sp, [s.t_s for s in steps]) if channel == "altitude" else None
    windows = []
    for w in log.windows:
        inside = window_mask(t, w)
        entry = {
            "kind": w.kind,
            "target": w.target,
            "start_s": w.start_s,
            "end_s": w.end_s,
            "rms_error": rms(err[inside]),
            "peak_error": peak_abs(err[inside]),
        }
        if climbed is not None:
            entry["max_altitude_loss_m"] = max_drop(y, sp, climbed & inside)
        windows.append(entry)
    out["windows"] = windows
    if climbed is not None:
        out["max_altitude_loss_m"] = max_drop(y, sp, climbed)
    return out


def _axis_dict(values: list[float | None]) -> dict:
    """{x, y, z, sum} of three per-axis values (sum None if any axis is None)."""
    out = dict(zip("xyz", values, strict=True))
    out["sum"] = num(sum(values)) if all(v is not None for v in values) else None
    return out


def control_metrics(log: FlightLog) -> tuple[dict, dict]:
    """Control effort (mean squared torque command, N²·m²) and jitter (Σ|Δτ| per second, N·m/s) per axis."""
    tau = log.cmd_torque_b
    effort = []
    for i in range(3):
        u = tau[:, i]
        u = u[np.isfinite(u)]
        effort.append(float(np.mean(u * u)) if u.size else None)
    jitter = [total_variation_rate(log.t_s, tau[:, i]) for i in range(3)]
    return _axis_dict(effort), _axis_dict(jitter)


def _height_error(t: np.ndarray, z: np.ndarray, est: np.ndarray, with_lag: bool) -> dict:
    e = est - z
    out = {"rms_error_m": rms(e), "peak_error_m": peak_abs(e), "samples": int(np.isfinite(e).sum())}
    if with_lag:
        out["lag_s"] = lag_by_xcorr(t, z, est)
    return out


def estimate_metrics(log: FlightLog) -> dict:
    """Height estimate vs truth: error, lag, NEES; the side-by-side estimators and the raw measurements.

    The hold (`hold_s`, the vehicle pinned while the estimators align) is left out.
    """
    keep = log.t_s >= log.hold_s
    t, z, est = log.t_s[keep], log.true_pos_w[keep, 2], log.est_z[keep]
    e = est - z
    out = {
        "height_rms_error_m": rms(e),
        "height_peak_error_m": peak_abs(e),
        "height_lag_s": lag_by_xcorr(t, z, est),
        "nees_mean": nees_mean(e, log.est_z_std[keep]),
        "estimators": {
            name: _height_error(t, z, log.height_of(name)[keep], with_lag=True)
            for name in log.estimators  # every estimator flown side by side, built-in or plug-in
            if np.isfinite(log.height_of(name)[keep]).any()
        },
        "measurements": {
            name: _height_error(t, z, getattr(log, col)[keep], with_lag=False)
            for name, col in MEASUREMENTS.items()
            if np.isfinite(getattr(log, col)[keep]).any()
        },
        "windows": [
            {
                "kind": w.kind,
                "target": w.target,
                "start_s": w.start_s,
                "end_s": w.end_s,
                "height_rms_error_m": rms(e[window_mask(t, w)]),
                "height_peak_error_m": peak_abs(e[window_mask(t, w)]),
            }
            for w in log.windows
        ],
    }
    return out


def flight_flags(log: FlightLog) -> dict:
    """Outcome-independent facts of the flight: logged duration, time in the air (above the vehicle's own
    rest height, `FlightLog.rest_height_m`), extremes."""
    rest_height_m = REST_HEIGHT_M if log.rest_height_m is None else log.rest_height_m
    z = log.true_pos_w[:, 2]
    roll, pitch = log.true_euler[:, 0], log.true_euler[:, 1]
    # tilt of body z from world z: cos(tilt) = cos(roll)·cos(pitch) for ZYX Euler angles
    tilt = np.degrees(np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0)))
    speed = np.linalg.norm(log.true_vel_w, axis=1)

    def extreme(fn: Callable[[np.ndarray], np.floating], x: np.ndarray) -> float | None:
        x = x[np.isfinite(x)]
        return float(fn(x)) if x.size else None

    return {
        "duration_s": log.n / log.log_hz,
        "time_in_air_s": float(np.count_nonzero(z > rest_height_m + AIR_MARGIN_M)) / log.log_hz,
        "min_altitude_m": extreme(np.min, z),
        "max_altitude_m": extreme(np.max, z),
        "max_tilt_deg": extreme(np.max, tilt),
        "max_speed_m_s": extreme(np.max, speed),
    }


def flight_metrics(log: FlightLog) -> dict:
    """All metrics of one flight as a JSON-ready dict.

    Keys: one per channel with a setpoint ("roll", "pitch", "yaw" in degrees, "altitude" in metres; see
    `channel_metrics`), "control_effort", "jitter", "estimate", "flight".
    """
    out: dict = {}
    for ch in CHANNELS:
        m = channel_metrics(log, ch)
        if m is not None:
            out[ch] = m
    out["control_effort"], out["jitter"] = control_metrics(log)
    out["estimate"] = estimate_metrics(log)
    out["fdi"] = fdi_metrics(log)
    out["flight"] = flight_flags(log)
    return out
