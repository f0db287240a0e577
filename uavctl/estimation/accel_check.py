"""The bad-vertical-accelerometer check of the altitude EKF (uavctl.estimation.altitude_ekf's docstring).

A step in the accelerometer's bias makes every unbiased reference's residual against the IMU-only height
grow quadratically, r(τ) = c0 + c1·τ + (a/2)·τ², by the same a; a faulty reference shows a step or a ramp
in that source only. `AccelCheck` fits the quadratic to each source's residuals since its innovations
last changed sign and reports a significant, well-fitting, common a.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from uavctl.estimation.fdi import Z_999, chi2_quantile
from uavctl.estimation.heights import UNBIASED_SOURCES
from uavctl.messages import HeightSample

if TYPE_CHECKING:
    from uavctl.estimation.altitude_ekf import EkfConfig

_MIN_RUN_SAMPLES = 6  # fewer points leave the fitted curvature too uncertain to mean anything
_CHECK_NU = 2.0  # a source's latest normalized innovation must be this far out to be fitted
DIFFER_SIGMA = 3.0  # two sources' residuals differ when apart by more than this many σ of their difference


@dataclass(slots=True)
class _Run:
    """One unbiased source's residuals (reference − IMU-only height) since its innovations last
    changed sign, with the weights 1/σ² and the latest innovation."""

    sign: float = 0.0
    t: list[float] = field(default_factory=list)
    r: list[float] = field(default_factory=list)
    w: list[float] = field(default_factory=list)
    y: float = 0.0  # m, latest innovation
    s: float = 1.0  # m^2, its variance

    def restart(self, sign: float) -> None:
        self.sign = sign
        self.t.clear()
        self.r.clear()
        self.w.clear()


@dataclass(frozen=True, slots=True)
class _Fit:
    """Weighted least squares r(τ) = c0 + c1·τ + c2·τ² with τ = t − now: c0 and c1 are the
    reference's height and speed relative to the IMU-only ones now, a = 2·c2 the unmodelled
    acceleration."""

    c0: float
    c1: float
    a: float
    a_var: float
    chi2: float
    n: int


def _fit_run(run: _Run, t_now: float) -> _Fit:
    tau = np.asarray(run.t) - t_now
    w = np.asarray(run.w)
    r = np.asarray(run.r)
    x = np.empty((tau.size, 3))  # the design matrix [1, τ, τ²] per residual
    x[:, 0] = 1.0
    x[:, 1] = tau
    x[:, 2] = tau * tau
    cov = np.linalg.inv(x.T @ (x * w[:, None]))
    c = cov @ (x.T @ (w * r))
    res = r - x @ c
    return _Fit(c.item(0), c.item(1), 2.0 * c.item(2), 4.0 * cov[2, 2], float(w @ (res * res)), len(r))


class AccelCheck:
    """Detects a vertical accelerometer error from the unbiased references (module docstring)."""

    def __init__(self, cfg: EkfConfig) -> None:
        self._cfg = cfg
        self._window_s, self._min_s = cfg.accel_check_window_s, cfg.accel_check_min_s  # frozen: read once
        self._runs = {s: _Run() for s in sorted(UNBIASED_SOURCES)}  # sorted: an order fixed in any process
        self._last_t: dict[str, float] = {}
        self.ready: set[str] = set()  # sources whose run is long and far out enough to be fitted (`detect`)
        self.imu = np.zeros(3)  # [zs, vs, a]: IMU-only height, speed and held acceleration (`_step`)

    def reset(self, z0: float) -> None:
        for run in self._runs.values():
            run.restart(0.0)
        self._last_t.clear()
        self.ready.clear()
        self.imu[:] = (z0, 0.0, 0.0)

    def reanchored(self, dz: float, dv: float, t_s: float) -> None:
        """Shift the stored residuals after `_step` moved the IMU-only height by dz, dv at t_s.

        Re-anchoring adds δz + δv·(t − t_s) to the IMU-only height at every t (both follow the same
        acceleration), a straight line, so the stored residuals are shifted by it and the fitted
        curvature does not change.
        """
        for run in self._runs.values():
            run.r[:] = [r - dz - dv * (t - t_s) for t, r in zip(run.t, run.r, strict=True)]

    def note(self, sample: HeightSample, y: float, s: float, t_s: float) -> None:
        """Record an unbiased sample with its innovation y (variance s) against the filter."""
        _, source, z_m, sigma_m = sample
        run = self._runs[source]
        sign = 1.0 if y >= 0.0 else -1.0
        if sign != run.sign:
            run.restart(sign)
        times = run.t
        times.append(t_s)
        run.r.append(z_m - self.imu.item(0))
        run.w.append(1.0 / sigma_m**2)
        start = t_s - self._window_s
        while times[0] < start:
            del times[0], run.r[0], run.w[0]
        run.y, run.s = y, s
        self._last_t[source] = t_s
        if len(times) >= _MIN_RUN_SAMPLES and t_s - times[0] >= self._min_s and y * y >= _CHECK_NU**2 * s:
            self.ready.add(source)
        else:
            self.ready.discard(source)

    def detect(self, t_s: float) -> tuple[list[str], _Fit] | None:
        """The sources whose residuals share one significant curvature, and the best fit; or None.

        Every candidate's run must be well fitted by the quadratic (chi-square test) and bend the way
        its innovations point; the candidates' accelerations must agree (chi-square test about their
        weighted mean); and any other fresh unbiased source must show the same drift, else the IMU is
        not the common factor.
        """
        if not self.ready:
            return None
        cfg = self._cfg
        fresh = [s for s, t in self._last_t.items() if t_s - t <= cfg.reference.source_timeout_s]
        cands = [s for s in fresh if s in self.ready]
        if not cands:
            return None
        fits = {}
        for src in cands:
            fit = _fit_run(self._runs[src], t_s)
            if fit.chi2 > chi2_quantile(fit.n - 3, Z_999) or fit.a * self._runs[src].sign <= 0.0:
                return None
            fits[src] = fit
        wsum = sum(1.0 / f.a_var for f in fits.values())
        a = sum(f.a / f.a_var for f in fits.values()) / wsum
        if len(fits) > 1 and sum((f.a - a) ** 2 / f.a_var for f in fits.values()) > chi2_quantile(len(fits) - 1, Z_999):
            return None
        if abs(a) < cfg.accel_check_min_mps2 or a * a < cfg.accel_check_sigma**2 / wsum:
            return None
        best = min(cands, key=lambda src: fits[src].a_var)
        drift, drift_s = self._runs[best].y, self._runs[best].s
        for src in fresh:
            other = self._runs[src]
            if src not in fits and (other.y - drift) ** 2 > DIFFER_SIGMA**2 * (other.s + drift_s):
                return None
        for run in self._runs.values():
            run.restart(0.0)
        self.ready.clear()
        return cands, fits[best]
