"""The fast ticks of a lockstep group: the ticks where only the 500 Hz stages have work, for all vehicles in
one kernel call.

At most visited ticks a flying vehicle only samples its IMU, steps its AHRS and runs its attitude controller
and mixer (the 100 Hz stages, the slower sensors, guidance and the disturbances have nothing to do), and a
held one (the hold phase) only samples its IMU and steps its AHRS, aligning or aligned. There
`fast_tick` does, for every vehicle that qualifies, what `Flight.visit` would: the same kernels
(`sensors._imu_clean`, `attitude._mahony_step`, the controllers' and the mixer's) on the same state arrays,
in the same order, with the accelerometer-freeze check and the estimator sums of `Navigation.sense` written
out; so the result is bit-identical by construction, and `tests/test_lockstep.py` checks it. A vehicle that
does not qualify at a tick (an interference window on the IMU, a frozen accelerometer, a new noise or
output block to draw, a plug-in, a truth-attitude flight) is visited in Python as a solo flight is.

The Python objects keep their state: `export(i)` copies what the kernel needs from them after each Python
visit, and `sync(i)` writes the kernel's results back (the AHRS estimate on the bus, the IMU's counters,
the noise rows consumed) before the next one. Those are the stages' private fields: a change in
`Navigation.sense`, `AttitudeControl.step`, `Ahrs.update` or the IMU's sampling must be mirrored here
(the bit-identity tests fail otherwise).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uavctl.control.adrc import AdrcAttitude, LinearAdrcAttitude, U, _adrc_attitude, _ladrc_attitude
from uavctl.control.attitude import PidAttitude, _cascade
from uavctl.control.mixer import _mix, _mix_with_applied
from uavctl.estimation.attitude import (
    _N_O,
    _N_S,
    _O_ACC_W,
    _O_EULER,
    _O_OMEGA,
    _S_ACC_OK,
    _S_ALIGN,
    _S_ALIGN_N,
    Ahrs,
    _align_step,
    _mahony_step,
    _message,
)
from uavctl.flight import Flight
from uavctl.jit import kernel
from uavctl.noise import BLOCK
from uavctl.sensors import _IMU_ROWS, _imu_clean

PID, ADRC, LADRC = 1, 2, 3  # attitude controllers with a kernel (0: none, the vehicle is always visited in Python)
_KINDS = {PidAttitude: PID, AdrcAttitude: ADRC, LinearAdrcAttitude: LADRC}
_NO_TICK = np.iinfo(np.int64).max  # "never" for the tick arrays (math.inf in the Python objects)


def noise_row(c: int) -> int:
    """The row of IMU sample c (0-based) in its noise block (uavctl.noise: blocks of 16, 32, ..., BLOCK)."""
    n = 16
    while c >= n:
        c -= n
        n = min(2 * n, BLOCK)
    return c


def _tick(x: float) -> int:
    return _NO_TICK if x == float("inf") else int(x)


@kernel
def fast_tick(
    k: int, t: float, row: int, flying: bool, ids: np.ndarray, left: np.ndarray,
    ticks: np.ndarray, ints: np.ndarray, floats: np.ndarray, last_acc: np.ndarray,
    sp: np.ndarray, torque: np.ndarray, thrusts: np.ndarray, est: np.ndarray, ctrl: np.ndarray, sd: np.ndarray,
    lsb: np.ndarray, noise: np.ndarray, pend: np.ndarray, ahrs: np.ndarray,
    pid_axes: np.ndarray, pid_rate: np.ndarray, pid_state: np.ndarray, adrc_p: np.ndarray, adrc_s: np.ndarray,
    ladrc_p: np.ndarray, ladrc_s: np.ndarray, mix_k: np.ndarray, t_max: np.ndarray, applied: np.ndarray,
) -> int:
    """Tick k (time t, IMU noise row `row`) of the vehicles `ids`; those that cannot take it here go to
    `left` (their count is returned), to be visited in Python. Not `flying` (the hold phase): sensing and
    the AHRS only, as `Flight.visit` (no disturbances, no control), and the AHRS may still be aligning.

    ticks[i]: next IMU sample, slow sensors' next tick, guidance's, disturbances', IMU interference window
    [lo, hi); ints[i]: IMU output row j, blocked (1: Python only), kind, accel repeats, freeze count, has a
    last accel, froze now, pending (fast ticks since the last export), IMU period, sensordata address,
    estimator count, j at the last export, AHRS aligned, attitude control ran since the last export;
    floats[i]: collective, estimator sums up, x, y, the estimate's time. The IMU readings go to
    pend[i, pending] (copied into the IMU's own block at the sync).
    """
    n_left = 0
    cap = pend.shape[1]
    for i in ids:
        tk = ticks[i]
        it = ints[i]
        m = it[7]
        # (an aligning AHRS's last alignment sample goes to Python: Ahrs._alignment finishes it there)
        if (it[1] != 0 or k < tk[0] or k >= tk[1] or k >= tk[2] or (flying and k >= tk[3]) or (tk[4] <= k < tk[5])
                or it[0] > _IMU_ROWS or m >= cap
                or (it[12] == 0 and ahrs[i, _S_ALIGN + 3] + 1.0 >= ahrs[i, _S_ALIGN_N])):
            left[n_left] = i
            n_left += 1
            continue
        # sensing: the IMU's clean reading (sensors._Imu._clean), in row m of the pending readings
        out = pend[i]
        a = it[9]
        _imu_clean(noise[i], row, lsb[i], out, m, sd[i, a : a + 6])
        it[0] += 1
        tk[0] = k + it[8]
        # navigation: the accelerometer-freeze check (attitude.AccelFreeze), the AHRS, the estimator sums
        a0, a1, a2 = out[m, 0], out[m, 1], out[m, 2]
        la = last_acc[i]
        if it[5] != 0 and a0 == la[0] and a1 == la[1] and a2 == la[2]:
            it[3] += 1
        else:
            it[3] = 0
        la[0], la[1], la[2] = a0, a1, a2
        it[5] = 1
        frozen = it[3] + 1 >= it[4]
        s = ahrs[i]
        s[_S_ACC_OK] = 0.0 if frozen else 1.0
        o = est[i]
        if it[12] != 0:
            up = _mahony_step(s, o, t, out[m, 0:3], out[m, 3:6])
        else:  # Ahrs._alignment before its last sample: the level estimate
            _align_step(s, o, t, out[m, 0:3], out[m, 3:6])
            up = o[_O_ACC_W + 2]
        fl = floats[i]
        fl[4] = t
        if frozen:
            it[6] = 1
            it[1] = 1  # frozen: Python from the next tick on (the EKF is told at the sync)
        else:
            fl[1] += up
            fl[2] += o[_O_ACC_W]
            fl[3] += o[_O_ACC_W + 1]
            it[10] += 1
        it[7] = m + 1
        if not flying:
            continue
        it[13] = 1
        # attitude control and the mixer (stages.control.AttitudeControl.step, a new estimate: no IMU gap)
        kind = it[2]
        tq = torque[i]
        euler = o[_O_EULER : _O_EULER + 3]
        if kind == 1:
            _cascade(pid_axes[i], pid_rate[i], pid_state[i], sp[i], euler, o[_O_OMEGA : _O_OMEGA + 3], tq)
            _mix(mix_k[i], t_max[i], fl[0], tq, thrusts[i])
        else:
            if kind == 2:
                st = adrc_s[i]
                _adrc_attitude(adrc_p[i], st, sp[i], euler, tq)
            else:
                st = ladrc_s[i]
                _ladrc_attitude(ladrc_p[i], st, sp[i], euler, tq)
            _mix_with_applied(mix_k[i], t_max[i], fl[0], tq, thrusts[i], applied)
            for r in range(3):
                st[r, U] = applied[r]
        for r in range(4):
            ctrl[i, r] = thrusts[i, r]
    return n_left


class FastPath:
    """The arrays `fast_tick` works on for a group's flights (row i = flight i), and the copies to and from
    their Python objects. The AHRS's and the controllers' state arrays become rows of the group's arrays
    (their objects hold views of them), so the kernel updates them in place as their own kernels do."""

    def __init__(self, flights: Sequence[Flight], ctrl: np.ndarray, sensordata: np.ndarray) -> None:
        n = len(flights)
        self.flights = list(flights)
        s = flights[0].schedule
        self._p_imu = s.imu
        # visited in the kernel only at ticks where nothing but the IMU-rate stages is due, for every flight
        self._quiet = [s.estimator, s.height, s.log]
        self.usable = s.imu == s.attitude and s.imu % s.base == 0
        self.ctrl, self.sd = ctrl, sensordata
        self.ticks = np.zeros((n, 6), dtype=np.int64)
        self.ints = np.zeros((n, 14), dtype=np.int64)
        self.floats = np.zeros((n, 5))
        self.last_acc = np.zeros((n, 3))
        self.sp, self.torque, self.thrusts = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 4))
        self.est = np.zeros((n, _N_O))
        self.lsb = np.zeros((n, 6))
        self.t_max = np.zeros(n)
        self.applied = np.zeros(3)
        self.left = np.zeros(n, dtype=np.int64)
        self.noise = np.zeros((n, BLOCK, 6))
        self.pend = np.zeros((n, min(self._quiet) // s.imu + 1, 6))
        self.kernel_visits = 0  # vehicle-ticks flown by the kernel (the others were visited in Python)
        self._blocks: list[np.ndarray | None] = [None] * n  # the noise block each row of `noise` copies
        kinds = [self._kind(f) for f in flights]
        first = {kind: next((f for f, kd in zip(flights, kinds, strict=True) if kd == kind), None)
                 for kind in (PID, ADRC, LADRC)}

        def rows(kind: int, name: str) -> np.ndarray:
            f = first[kind]
            return np.zeros((n, *getattr(f.attitude_ctrl, name).shape)) if f is not None else np.zeros((n, 1, 1))

        self.pid_axes, self.pid_rate, self.pid_state = rows(PID, "axes"), rows(PID, "rate"), rows(PID, "state")
        self.adrc_p, self.adrc_s = rows(ADRC, "params"), rows(ADRC, "state")
        self.ladrc_p, self.ladrc_s = rows(LADRC, "params"), rows(LADRC, "state")
        self.ahrs = np.zeros((n, _N_S))
        self.mix_k = np.zeros((n, *flights[0].mixer._k.shape))
        for i, (f, kind) in enumerate(zip(flights, kinds, strict=True)):
            imu = f.sensors._imu
            it = self.ints[i]
            it[2], it[1] = kind, 0 if kind else 1
            if not kind:
                continue
            it[4] = f.ahrs.config.accel_freeze_samples
            it[8] = imu.period
            it[9] = int(f.plant.model.sensor("accel").adr[0])
            self.ticks[i, 4:6] = (_tick(imu._itf_lo), _tick(imu._itf_hi))
            self.lsb[i] = imu._lsb
            self.mix_k[i] = f.mixer._k
            self.t_max[i] = f.mixer._t_max
            self.ahrs[i] = f.ahrs._s
            f.ahrs._s = self.ahrs[i]
            c = f.attitude_ctrl
            if kind == PID:
                for name, arr in (("axes", self.pid_axes), ("rate", self.pid_rate), ("state", self.pid_state)):
                    arr[i] = getattr(c, name)
                    setattr(c, name, arr[i])
            else:
                p, st = (self.adrc_p, self.adrc_s) if kind == ADRC else (self.ladrc_p, self.ladrc_s)
                p[i], st[i] = c.params, c.state
                c.params, c.state = p[i], st[i]
                for r, axis in enumerate(c.axes):
                    axis.params, axis.state = c.params[r], c.state[r]

    @staticmethod
    def _kind(f: Flight) -> int:
        """The controller's kernel code, or 0 where this flight is always visited in Python."""
        if f.log is None:  # not begun (its begin() failed)
            return 0
        imu, nav = f.sensors._imu, f.navigation
        if f.ahrs is None or type(f.ahrs) is not Ahrs or nav._ahrs is not f.ahrs:
            return 0
        if "poll" not in vars(imu) or imu._view is None:  # a delay line, or no live truth view: Python
            return 0
        if type(f.attitude.controller) is not type(f.attitude_ctrl):
            return 0
        return _KINDS.get(type(f.attitude_ctrl), 0)

    def candidate(self, k: int, end: int) -> int:
        """The IMU noise row of tick k if the kernel may take it (else -1): an IMU-rate tick with no 100 Hz
        stage due, not the last, and not the first sample of a new noise block (drawn in Python)."""
        if not self.usable or k % self._p_imu or k == end:
            return -1
        for p in self._quiet:
            if k % p == 0:
                return -1
        row = noise_row(k // self._p_imu)
        return row if row else -1

    def tick(self, k: int, t: float, row: int, flying: bool, ids: np.ndarray) -> np.ndarray:
        """Fly tick k for the vehicles `ids` that qualify; the others (returned) are to be visited in Python."""
        n = fast_tick(k, t, row, flying, ids, self.left, self.ticks, self.ints, self.floats, self.last_acc, self.sp,
                      self.torque, self.thrusts, self.est, self.ctrl, self.sd, self.lsb, self.noise, self.pend,
                      self.ahrs, self.pid_axes, self.pid_rate, self.pid_state, self.adrc_p, self.adrc_s,
                      self.ladrc_p, self.ladrc_s, self.mix_k, self.t_max, self.applied)
        self.kernel_visits += len(ids) - n
        return self.left[:n]

    def export(self, i: int) -> None:
        """After a Python visit of flight i: the state the kernel reads, from the flight's objects."""
        f = self.flights[i]
        it = self.ints[i]
        if not it[2]:
            return
        suite = f.sensors
        imu, nav, bus = suite._imu, f.navigation, f.bus
        tk = self.ticks[i]
        tk[0] = _tick(imu.next_k)
        tk[1] = _tick(suite._slow_next_k)
        tk[2] = _tick(f.next_guide)
        tk[3] = _tick(f.disturbances.next_k)
        it[0] = it[11] = imu._j
        fr = nav._freeze
        it[3] = fr._repeats
        last = fr._last
        it[5] = last is not None
        if last is not None:
            self.last_acc[i] = last
        it[1] = nav._accel_frozen
        it[12] = f.ahrs._aligned
        it[7] = 0
        it[10] = nav._acc_n
        fl = self.floats[i]
        fl[0], fl[1], fl[2], fl[3] = bus.collective, nav._acc_up, nav._acc_x, nav._acc_y
        self.sp[i] = bus.sp_euler
        total = imu._noise.total
        if total is not self._blocks[i]:  # a new noise block was drawn: the kernel reads a copy of it
            self._blocks[i] = total
            self.noise[i, : len(total)] = total

    def sync(self, i: int) -> None:
        """Before a Python visit of flight i: what the kernel did since the last export, into its objects."""
        it = self.ints[i]
        m = int(it[7])
        if m == 0:
            return
        f = self.flights[i]
        suite = f.sensors
        imu, nav, bus = suite._imu, f.navigation, f.bus
        advance = imu._noise.advance
        for _ in range(m):
            advance()
        j0 = int(it[11])
        imu._out[j0 : j0 + m] = self.pend[i, :m]  # the readings, in the IMU's own block (a stuck axis repeats them)
        imu._j = j0 + m
        imu._next_sample = imu.next_k = int(self.ticks[i, 0])
        fr = nav._freeze
        fr._repeats = int(it[3])
        fr._last = tuple(self.last_acc[i].tolist())
        fl = self.floats[i]
        nav._acc_up, nav._acc_x, nav._acc_y = fl.item(1), fl.item(2), fl.item(3)
        nav._acc_n = int(it[10])
        if it[6]:  # the accelerometer froze at the last fast tick
            it[6] = 0
            nav._accel_frozen = True
            if nav._ekf is not None:
                nav._ekf.set_accel_stuck(True)
        o = self.est[i].copy()
        f.ahrs._out = o
        att = bus.att = _message(fl.item(4), o, o.item(_O_ACC_W + 2), "ahrs")
        if it[13]:  # attitude control ran (not in the hold phase)
            it[13] = 0
            stage = f.attitude
            stage._att, stage._stale = att, 0
            bus.torque = self.torque[i].copy()
            bus.thrusts = self.thrusts[i].copy()
        it[7] = 0
