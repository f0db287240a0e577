"""The altitude EKF's maths: the state layout, the measurement rows, filterpy's filter object and the
in-place kernels that run a step on it (uavctl.estimation.altitude_ekf has the equations and the logic).

State X = [z, vz, az, b1, b2, b3] (eq. 16); one H row per sensor (eq. 23's H = [I4 0] does not fit a
six-state X).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from uavctl.jit import fma, kernel

Z, VZ, AZ, B1, B2, B3 = range(6)

# The transition Jacobian A = ∂f/∂X of f(X) = [vz, az, 0, 0, 0, 0] (eq. 18); it is constant.
_A = np.zeros((6, 6))
_A[Z, VZ] = 1.0
_A[VZ, AZ] = 1.0

# Measurement rows (eq. 23 replaced by one row per sensor).
_H_ACCEL = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]])
H_BARO = np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
H_HEIGHT = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
_H_VZ = np.array([[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]])
_H_AZ = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
# The rows of zeros and ones, whose products the kernels below compute exactly.
_UNIT_ROWS = frozenset(map(id, (_H_ACCEL, H_BARO, H_HEIGHT, _H_VZ, _H_AZ)))

# The filter's arrays are views into one float64 buffer, `AltitudeFilter.mem`, so that a step is one kernel call on
# one array (numba's dispatch costs about 0.1 µs per array argument), and N filters could be the rows of one
# (N, MEM_SIZE) array. Offsets are multiples of 8 (64 bytes).
_X = 0  # x, 6x1
_P = 8  # P, 6x6
_F = 48  # F, 6x6
_Q = 88  # the altitude EKF's four Q variants for the current step (`AltitudeEkf._set_dt`), 4x6x6
_K = 232  # K, 6x1
_WORK = 240  # the kernels' 3x6x6 scratch
IMU_CHECK = 352  # [zs, vs, a]: the accelerometer check's IMU-only track (`AccelCheck.imu`)
IMU_FDI = 360  # [z, v, a, b3]: the FDI's IMU-only track (`InertialConsistency.imu`)
MEM_SIZE = 368

# The covariance maths below reproduces numpy's products bit for bit. numpy hands a 6x6 matrix product to
# OpenBLAS's dgemm, whose kernel sums each entry as acc = 0; acc = fma(a[i, k], b[k, j], acc) for k = 0..5
# (checked against numpy on random matrices); a (1x6)·(6x1) product goes to ddot, which sums the same way.
# filterpy's general-purpose predict/update allocate about ten small arrays per call and the products cost
# a BLAS call each; these in-place kernels on filterpy's own x, P, K do the same operations in one call.


@kernel
def _dot(h: np.ndarray, v: np.ndarray) -> float:
    """h·v of a 1x6 row and a 6x1 column, in ddot's order."""
    acc = 0.0
    for k in range(6):
        acc = fma(h[0, k], v[k, 0], acc)
    return acc


@kernel
def _matmul(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a·b for 6x6 matrices, in dgemm's order."""
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for k in range(6):
                acc = fma(a[i, k], b[k, j], acc)
            out[i, j] = acc


@kernel
def _predict(x: np.ndarray, p: np.ndarray, f: np.ndarray, q: np.ndarray, dt: float, fp: np.ndarray) -> None:
    """Eq. 17 for X and P = F·P·Fᵀ + Q in place (fp: 6x6 scratch).

    X(k+1|k) = X + f(X)Δt + A·f(X)·Δt²/2 with f(X) = A·X = [vz, az, 0, 0, 0, 0] and A·f(X) = [az, 0, ...]:
    z += vz·Δt + az·Δt²/2, vz += az·Δt, the rest unchanged (adding 0·Δt to them changes nothing: no state
    is ever −0, sums starting from +0 cannot produce one).
    """
    c = 0.5 * dt * dt
    x[0, 0] = x[0, 0] + x[1, 0] * dt + x[2, 0] * c
    x[1, 0] = x[1, 0] + x[2, 0] * dt
    _matmul(f, p, fp)
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for k in range(6):
                acc = fma(fp[i, k], f[j, k], acc)  # (F·P)·Fᵀ
            p[i, j] = acc + q[i, j]


@kernel
def _innovation(x: np.ndarray, p: np.ndarray, h: np.ndarray, z: float, r: float) -> tuple[float, float]:
    """y = z − h·x and S = (h·P)·hᵀ + r for a row h of zeros and ones.

    (h·P)_j is then a sum of selected entries of P, exact or rounded once in any order, so it equals
    numpy's (gemv) result.
    """
    s = 0.0
    for j in range(6):
        hp = 0.0
        for k in range(6):
            hp = fma(h[0, k], p[k, j], hp)
        s = fma(hp, h[0, j], s)
    return z - _dot(h, x), s + r


@kernel
def _scalar_update(
    x: np.ndarray,
    p: np.ndarray,
    h: np.ndarray,
    pht: np.ndarray,
    k: np.ndarray,
    z: float,
    r: float,
    unit_row: bool,
    ikh: np.ndarray,
    ikhp: np.ndarray,
) -> tuple[float, float]:
    """One scalar update in place; returns (y, S). `pht` is P·hᵀ, computed here if h is a row of zeros
    and ones (its entries are then exact sums of selected entries of P); `ikh`, `ikhp`: 6x6 scratch.

    Eq. 22, 25 and eq. 26 in the Joseph form filterpy uses: S = h·P·hᵀ + r, K = P·hᵀ/S,
    x += K·(z − h·x), P = (I − K·h)·P·(I − K·h)ᵀ + K·r·Kᵀ.
    """
    if unit_row:
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc = fma(p[i, j], h[0, j], acc)
            pht[i, 0] = acc
    s = _dot(h, pht) + r
    y = z - _dot(h, x)
    for i in range(6):
        k[i, 0] = pht[i, 0] / s
        x[i, 0] = x[i, 0] + k[i, 0] * y
    for i in range(6):
        for j in range(6):
            ikh[i, j] = (1.0 if i == j else 0.0) - k[i, 0] * h[0, j]
    _matmul(ikh, p, ikhp)
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for m in range(6):
                acc = fma(ikhp[i, m], ikh[j, m], acc)  # ((I − K·h)·P)·(I − K·h)ᵀ
            p[i, j] = acc + (k[i, 0] * k[j, 0]) * r
    return y, s


@kernel
def _views(mem: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x, P, K and the scratch of the buffer `mem` (the layout above)."""
    return (
        mem[_X : _X + 6].reshape((6, 1)),
        mem[_P : _P + 36].reshape((6, 6)),
        mem[_K : _K + 6].reshape((6, 1)),
        mem[_WORK : _WORK + 108].reshape((3, 6, 6)),
    )


@kernel
def ekf_step(
    mem: np.ndarray,
    q_index: int,
    dt_f: float,
    dt: float,
    predict: bool,
    zupt: bool,
    r_zupt: float,
    has_accel: bool,
    accel_up: float,
    r_accel: float,
    hold_b3: bool,
) -> tuple[float, float, bool, float, float, float, float, float, float, float, float]:
    """The start of one estimator step in place on the filter's buffer `mem`: predict, the at-rest updates, the
    accelerometer, and the two IMU-only tracks.

    X is predicted over dt_f, the step F was built for (`AltitudeFilter.set_dt`), with the Q variant `q_index`.
    `imu` = [zs, vs, a] is the accelerometer check's IMU-only height, speed and held acceleration (`AccelCheck`),
    dead-reckoned over the step's own dt, zs += vs·Δt + ½·a·Δt², vs += a·Δt, and then given the new
    bias-corrected reading a = accel_up − b3; it is re-anchored to the filter's z, vz when either is 1 m
    (m/s) or more off. `fdi_imu` = [z, v, a, b3] is the FDI's IMU-only track (`InertialConsistency.imu`),
    dead-reckoned the same way on the acceleration of the step before and never re-anchored; with a new
    reading its a = accel_up − b3 on the filter's b3 after this update, or, with `hold_b3` (the accelerometer
    flagged bad: b3 then follows the references, and the track must stay independent of them), on the b3 it
    held. Returns (dz, dv, re-anchored) for the check's stored residuals, the last update's (y, S), z, vz, az,
    σz, σvz for the estimate, and P[z, vz].
    """
    x, p, k, work = _views(mem)
    f = mem[_F : _F + 36].reshape((6, 6))
    q = mem[_Q + 36 * q_index : _Q + 36 * (q_index + 1)].reshape((6, 6))
    imu = mem[IMU_CHECK : IMU_CHECK + 3]
    fdi_imu = mem[IMU_FDI : IMU_FDI + 4]
    fp, ikh, pht = work[0], work[1], work[2][:, :1]
    y, s = math.nan, math.nan
    if predict:
        _predict(x, p, f, q, dt_f, fp)
        imu[0] += imu[1] * dt + 0.5 * imu[2] * dt * dt
        imu[1] += imu[2] * dt
    if zupt:
        # At-rest alignment (not in the paper; the standard INS zero-velocity update): vz = 0 and az = 0
        # make b3 observable from the accelerometer alone before the flight starts.
        y, s = _scalar_update(x, p, _H_VZ, pht, k, 0.0, r_zupt, True, ikh, fp)
        y, s = _scalar_update(x, p, _H_AZ, pht, k, 0.0, r_zupt, True, ikh, fp)
    dz, dv, anchored = 0.0, 0.0, False
    if has_accel:
        imu[2] = accel_up - x[B3, 0]
        dz, dv = x[Z, 0] - imu[0], x[VZ, 0] - imu[1]
        if not (-1.0 < dz < 1.0 and -1.0 < dv < 1.0):
            imu[0], imu[1], anchored = x[Z, 0], x[VZ, 0], True
        # Not gated: the accelerometer drives the prediction (az follows it within a few steps).
        y, s = _scalar_update(x, p, _H_ACCEL, pht, k, accel_up, r_accel, True, ikh, fp)
    if dt > 0.0:
        fdi_imu[0] += fdi_imu[1] * dt + 0.5 * fdi_imu[2] * dt * dt
        fdi_imu[1] += fdi_imu[2] * dt
    if has_accel:
        if not hold_b3:
            fdi_imu[3] = x[B3, 0]
        fdi_imu[2] = accel_up - fdi_imu[3]  # held until the next step
    return (
        dz, dv, anchored, y, s, x[Z, 0], x[VZ, 0], x[AZ, 0], math.sqrt(p[Z, Z]), math.sqrt(p[VZ, VZ]), p[Z, VZ]
    )


@kernel
def _gated_update(
    x: np.ndarray,
    p: np.ndarray,
    k: np.ndarray,
    work: np.ndarray,
    h: np.ndarray,
    pht: np.ndarray,
    unit_row: bool,
    y: float,
    s: float,
    z: float,
    r: float,
    gate2: float,
    clip: bool,
    fuse: bool,
) -> tuple[bool, float, float, float, float, float, float, float]:
    """Gate a height sample with innovation y (variance S) and, if it passes and `fuse`, fuse it in place.

    The gate: y² <= gate²·S. With `clip` (bad vertical accelerometer, unbiased source; PX4) a failing
    sample is not rejected: its innovation is clipped to the gate, z_fused = z − y + sign(y)·sqrt(gate²·S),
    so that one sample cannot pull the state too far. Returns whether the sample passed (or was clipped),
    the update's (y, S) (NaN if none), and z, vz, az, σz, σvz for the estimate.
    """
    passed = y * y <= gate2 * s
    z_fused = z
    if clip and not passed:
        z_fused = z - y + math.copysign(math.sqrt(gate2 * s), y)
        passed = True
    uy, us = math.nan, math.nan
    if passed and fuse:
        uy, us = _scalar_update(x, p, h, pht, k, z_fused, r, unit_row, work[1], work[0])
    return passed, uy, us, x[Z, 0], x[VZ, 0], x[AZ, 0], math.sqrt(p[Z, Z]), math.sqrt(p[VZ, VZ])


@kernel
def fuse_height(
    mem: np.ndarray, baro: bool, z: float, r: float, gate2: float, clip: bool, fuse: bool
) -> tuple[float, float, bool, float, float, float, float, float, float, float]:
    """`_gated_update` of an undelayed sample on the filter's buffer `mem`, whose row h (the baro's or the
    references') is of zeros and ones; returns its innovation (y, S) = (z − h·x, h·P·hᵀ + r) and
    `_gated_update`'s values."""
    x, p, k, work = _views(mem)
    h = H_BARO if baro else H_HEIGHT
    y, s = _innovation(x, p, h, z, r)
    passed, uy, us, zz, vz, az, z_std, vz_std = _gated_update(
        x, p, k, work, h, work[2][:, :1], True, y, s, z, r, gate2, clip, fuse
    )
    return y, s, passed, uy, us, zz, vz, az, z_std, vz_std


@kernel
def fuse_delayed(
    mem: np.ndarray,
    h: np.ndarray,
    hp: np.ndarray,
    pht: np.ndarray,
    z: float,
    r: float,
    gate2: float,
    clip: bool,
    fuse: bool,
) -> tuple[float, float, bool, float, float, float, float, float, float, float]:
    """`fuse_height` for a delayed sample's general row h, given numpy's h·P and P·hᵀ (gemv, whose
    summation order the kernels do not reproduce); y = z − h·x and S = (h·P)·hᵀ + r sum as ddot does."""
    x, p, k, work = _views(mem)
    y = z - _dot(h, x)
    s = _dot(hp, h.T) + r
    passed, uy, us, zz, vz, az, z_std, vz_std = _gated_update(
        x, p, k, work, h, pht, False, y, s, z, r, gate2, clip, fuse
    )
    return y, s, passed, uy, us, zz, vz, az, z_std, vz_std


@functools.cache
def altitude_filter() -> type:
    """The AltitudeFilter class, made on first use: filterpy imports scipy.stats (about 1 s), which
    reading a scenario's EkfConfig does not need."""
    from filterpy.kalman import ExtendedKalmanFilter

    class AltitudeFilter(ExtendedKalmanFilter):
        """filterpy's EKF with the paper's second-order prediction (eq. 17) and a scalar update.

        filterpy's object holds x, P, F, Q, K, y and S; `predict` and `update_scalar` replace its
        general-purpose methods by the kernels above, which update x, P and K in place. `AltitudeEkf.step`
        runs a whole step on these arrays in one kernel call (`ekf_step`) and one per height sample.
        """

        def __init__(self) -> None:
            super().__init__(dim_x=6, dim_z=1)
            self.dt = -1.0  # s, the step F was built for
            # x, P, F, K and the kernels' scratch as views into one buffer (its layout: the offsets above)
            self.mem = mem = np.zeros(MEM_SIZE)
            self.x = mem[_X : _X + 6].reshape(6, 1)
            self.P = mem[_P : _P + 36].reshape(6, 6)
            self.F = mem[_F : _F + 36].reshape(6, 6)
            self.K = mem[_K : _K + 6].reshape(6, 1)
            self.work = mem[_WORK : _WORK + 108].reshape(3, 6, 6)
            self.P[...] = np.eye(6)  # filterpy's defaults
            self.F[...] = np.eye(6)
            self._fp, self._ikh, self._pht = self.work[0], self.work[1], self.work[2][:, :1]

        def q_variants(self) -> np.ndarray:
            """The 4x6x6 view of the buffer's Q variants that `ekf_step` picks from."""
            return self.mem[_Q : _Q + 144].reshape(4, 6, 6)

        @staticmethod
        def f(x: np.ndarray) -> np.ndarray:
            """Eq. 17's f(X): the time derivative of the state (constant-acceleration kinematics)."""
            return _A @ x

        def set_dt(self, dt: float, q: np.ndarray) -> None:
            """Set the step length and its process noise.

            Departure from eq. 20 (Ω = I + AΔt): P is propagated with Ω = I + AΔt + A²Δt²/2, the same
            second-order expansion eq. 17 uses for X, so X and P follow one transition; A³ = 0, so this
            is the exact exp(AΔt) of the constant-acceleration model.
            """
            if abs(dt - self.dt) > 1e-9:  # the estimator runs at a fixed rate: rebuild F rarely
                self.dt = dt
                self.F[...] = np.eye(6) + _A * dt + (_A @ _A) * (0.5 * dt * dt)
            self.Q = q

        def predict(self, u: object = 0) -> None:
            """Eq. 17 for X, P = F·P·Fᵀ + Q (eq. 20 with Ω = F), in place (no prior copies kept)."""
            _predict(self.x, self.P, self.F, self.Q, self.dt, self._fp)

        def update_scalar(self, z: float, h: np.ndarray, r: float) -> None:
            """filterpy's `update` specialised for one scalar measurement with a linear row `h` (1x6).

            Same maths as the general call; the scalar S needs no matrix inverse. For a general row P·hᵀ
            is numpy's (a gemv, whose summation order the kernel does not reproduce).
            """
            unit_row = id(h) in _UNIT_ROWS
            pht = self._pht if unit_row else self.P @ h.T
            self.y, self.S = _scalar_update(self.x, self.P, h, pht, self.K, z, r, unit_row, self._ikh, self._fp)

    return AltitudeFilter


def __getattr__(name: str) -> object:
    if name == "AltitudeFilter":
        return altitude_filter()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
