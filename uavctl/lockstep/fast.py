"""The fast ticks of a lockstep group: the ticks where only the 500 Hz stages have work, for all vehicles in
one kernel call (a solo flight's loop uses it too, as a group of one: `Flight.advance`).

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
from uavctl.noise import BLOCK, block_row
from uavctl.sensors import _IMU_ROWS, SensorSuite, _imu_clean

PID, ADRC, LADRC = 1, 2, 3  # attitude controllers with a kernel (0: none, the vehicle is always visited in Python)
_KINDS = {PidAttitude: PID, AdrcAttitude: ADRC, LinearAdrcAttitude: LADRC}
_NO_TICK = np.iinfo(np.int64).max  # "never" for the tick arrays (math.inf in the Python objects)

# The slots of a flight's row in FastPath.ticks (physics ticks; _NO_TICK: never)
T_IMU = 0  # the next IMU sample
T_SLOW, T_GUIDE, T_DIST = 1, 2, 3  # the slower sensors', guidance's and the disturbances' next tick
T_ITF_LO, T_ITF_HI = 4, 5  # the IMU's interference window [lo, hi)
N_TICKS = 6
# ... in FastPath.ints; slots 0 to N_EXPORTED - 1 are what `export` writes (and `sync` reads in one call)
I_ROW, I_ROW_EXPORTED = 0, 1  # the IMU's output row j, and j at the last export
I_REPEATS = 2  # the accelerometer's repeats so far
I_HAS_LAST = 3  # a last accelerometer reading exists (last_acc[i])
I_BLOCKED = 4  # 1: visited in Python only (no kernel controller, or a frozen accelerometer)
I_ALIGNED = 5  # the AHRS has aligned
I_PENDING = 6  # fast ticks since the last export (rows of pend[i])
I_EST_N = 7  # samples in the estimator sums
N_EXPORTED = 8
I_KIND = 8  # PID, ADRC, LADRC or 0
I_FREEZE_N = 9  # how many repeats freeze the accelerometer
I_FROZE = 10  # the accelerometer froze at a fast tick (the EKF is told at the sync)
I_PERIOD, I_SD_ADDR = 11, 12  # the IMU's period in ticks; the accelerometer's address in sensordata
I_CONTROLLED = 13  # attitude control ran since the last export
N_INTS = 14
# ... and in FastPath.floats
F_COLLECTIVE = 0  # N, the height controller's collective
F_SUM_UP, F_SUM_X, F_SUM_Y = 1, 2, 3  # the estimator sums of the world accelerations
F_EST_T = 4  # s, the AHRS estimate's time
N_FLOATS = 5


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

    ticks[i], ints[i] and floats[i] hold flight i's slots T_*, I_* and F_* (named at the top of the
    module). The IMU readings go to pend[i, pending] (copied into the IMU's own block at the sync).
    """
    n_left = 0
    cap = pend.shape[1]
    for i in ids:
        tk = ticks[i]
        it = ints[i]
        m = it[I_PENDING]
        # (an aligning AHRS's last alignment sample goes to Python: Ahrs._alignment finishes it there)
        if (it[I_BLOCKED] != 0 or k < tk[T_IMU] or k >= tk[T_SLOW] or k >= tk[T_GUIDE]
                or (flying and k >= tk[T_DIST]) or (tk[T_ITF_LO] <= k < tk[T_ITF_HI])
                or it[I_ROW] > _IMU_ROWS or m >= cap
                or (it[I_ALIGNED] == 0 and ahrs[i, _S_ALIGN + 3] + 1.0 >= ahrs[i, _S_ALIGN_N])):
            left[n_left] = i
            n_left += 1
            continue
        # sensing: the IMU's clean reading (sensors._Imu._clean), in row m of the pending readings
        out = pend[i]
        a = it[I_SD_ADDR]
        _imu_clean(noise[i], row, lsb[i], out, m, sd[i, a : a + 6])
        it[I_ROW] += 1
        tk[T_IMU] = k + it[I_PERIOD]
        # navigation: the accelerometer-freeze check (attitude.AccelFreeze), the AHRS, the estimator sums
        a0, a1, a2 = out[m, 0], out[m, 1], out[m, 2]
        la = last_acc[i]
        if it[I_HAS_LAST] != 0 and a0 == la[0] and a1 == la[1] and a2 == la[2]:
            it[I_REPEATS] += 1
        else:
            it[I_REPEATS] = 0
        la[0], la[1], la[2] = a0, a1, a2
        it[I_HAS_LAST] = 1
        frozen = it[I_REPEATS] + 1 >= it[I_FREEZE_N]
        s = ahrs[i]
        s[_S_ACC_OK] = 0.0 if frozen else 1.0
        o = est[i]
        if it[I_ALIGNED] != 0:
            up = _mahony_step(s, o, t, out[m, 0:3], out[m, 3:6])
        else:  # Ahrs._alignment before its last sample: the level estimate
            _align_step(s, o, t, out[m, 0:3], out[m, 3:6])
            up = o[_O_ACC_W + 2]
        fl = floats[i]
        fl[F_EST_T] = t
        if frozen:
            it[I_FROZE] = 1
            it[I_BLOCKED] = 1  # frozen: Python from the next tick on (the EKF is told at the sync)
        else:
            fl[F_SUM_UP] += up
            fl[F_SUM_X] += o[_O_ACC_W]
            fl[F_SUM_Y] += o[_O_ACC_W + 1]
            it[I_EST_N] += 1
        it[I_PENDING] = m + 1
        if not flying:
            continue
        it[I_CONTROLLED] = 1
        # attitude control and the mixer (stages.control.AttitudeControl.step, a new estimate: no IMU gap)
        kind = it[I_KIND]
        tq = torque[i]
        euler = o[_O_EULER : _O_EULER + 3]
        if kind == PID:
            _cascade(pid_axes[i], pid_rate[i], pid_state[i], sp[i], euler, o[_O_OMEGA : _O_OMEGA + 3], tq)
            _mix(mix_k[i], t_max[i], fl[F_COLLECTIVE], tq, thrusts[i])
        else:
            if kind == ADRC:
                st = adrc_s[i]
                _adrc_attitude(adrc_p[i], st, sp[i], euler, tq)
            else:
                st = ladrc_s[i]
                _ladrc_attitude(ladrc_p[i], st, sp[i], euler, tq)
            _mix_with_applied(mix_k[i], t_max[i], fl[F_COLLECTIVE], tq, thrusts[i], applied)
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
        self.ticks = np.zeros((n, N_TICKS), dtype=np.int64)
        self.ints = np.zeros((n, N_INTS), dtype=np.int64)
        self.floats = np.zeros((n, N_FLOATS))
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
        self._sp_src: list[np.ndarray | None] = [None] * n  # the setpoint array each row of `sp` copies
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
        # fast_tick's arrays after `ids`, in its order (each is updated in place, never replaced)
        self._arrays = (self.left, self.ticks, self.ints, self.floats, self.last_acc, self.sp, self.torque,
                        self.thrusts, self.est, self.ctrl, self.sd, self.lsb, self.noise, self.pend, self.ahrs,
                        self.pid_axes, self.pid_rate, self.pid_state, self.adrc_p, self.adrc_s, self.ladrc_p,
                        self.ladrc_s, self.mix_k, self.t_max, self.applied)
        # flight i's rows of the arrays export and sync use (a view made once: indexing costs at each visit)
        self._rows = [(self.ticks[i], self.ints[i], self.floats[i], self.last_acc[i], self.sp[i], self.noise[i],
                       self.pend[i], self.est[i], self.torque[i], self.thrusts[i]) for i in range(n)]
        # ... and its objects export and sync read or write (None: always visited in Python)
        self._objs: list[tuple | None] = [None] * n
        for i, (f, kind) in enumerate(zip(flights, kinds, strict=True)):
            it = self.ints[i]
            it[I_KIND], it[I_BLOCKED] = kind, 0 if kind else 1
            if not kind:
                continue
            imu = f.sensors._imu
            self._objs[i] = (f, f.sensors, imu, imu._noise, f.navigation, f.navigation._freeze, f.bus, f.ahrs,
                             f.disturbances, f.attitude)
            it[I_FREEZE_N] = f.ahrs.config.accel_freeze_samples
            it[I_PERIOD] = imu.period
            it[I_SD_ADDR] = int(f.plant.model.sensor("accel").adr[0])
            self.ticks[i, T_ITF_LO : T_ITF_HI + 1] = (_tick(imu._itf_lo), _tick(imu._itf_hi))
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
        if type(f.sensors) is not SensorSuite:  # a wrapper (the gym's sample tap) sees every poll
            return 0
        imu, nav = f.sensors._imu, f.navigation
        if f.ahrs is None or type(f.ahrs) is not Ahrs or nav._ahrs is not f.ahrs:
            return 0
        if "poll" not in vars(imu) or imu._view is None:  # a delay line, or no live truth view: Python
            return 0
        if type(f.attitude.controller) is not type(f.attitude_ctrl):
            return 0
        return _KINDS.get(type(f.attitude_ctrl), 0)

    def flies(self, i: int) -> bool:
        """Whether the kernel may take some of flight i's ticks (else it is always visited in Python)."""
        return self.usable and bool(self.ints[i, I_KIND])

    def candidate(self, k: int, end: int) -> int:
        """The IMU noise row of tick k if the kernel may take it (else -1): an IMU-rate tick with no 100 Hz
        stage due, not the last, and not the first sample of a new noise block (drawn in Python)."""
        if not self.usable or k % self._p_imu or k == end:
            return -1
        for p in self._quiet:
            if k % p == 0:
                return -1
        row = block_row(k // self._p_imu)
        return row if row else -1

    def tick(self, k: int, t: float, row: int, flying: bool, ids: np.ndarray) -> np.ndarray:
        """Fly tick k for the vehicles `ids` that qualify; the others (returned) are to be visited in Python."""
        return self.left[: self.take(k, t, row, flying, ids)]

    def take(self, k: int, t: float, row: int, flying: bool, ids: np.ndarray) -> int:
        """`tick` returning how many vehicles are left to visit in Python (the first of `left`)."""
        n = fast_tick(k, t, row, flying, ids, *self._arrays)
        self.kernel_visits += ids.shape[0] - n
        return n

    def export(self, i: int) -> None:
        """After a Python visit of flight i: the state the kernel reads, from the flight's objects."""
        objs = self._objs[i]
        if objs is None:
            return
        f, suite, imu, noise_src, nav, fr, bus, ahrs, dist, _ = objs
        tk, it, fl, last_acc, sp, noise, *_ = self._rows[i]
        # one scalar at a time: numpy takes a tuple into a slice through an array, several times slower
        never = _NO_TICK  # for math.inf (the objects' "never"); a conditional, not a call to min
        x = imu.next_k
        tk[T_IMU] = x if x < never else never
        x = suite._slow_next_k
        tk[T_SLOW] = x if x < never else never
        x = f.next_guide
        tk[T_GUIDE] = x if x < never else never
        x = dist.next_k
        tk[T_DIST] = x if x < never else never
        last = fr._last
        it[I_ROW] = it[I_ROW_EXPORTED] = imu._j
        it[I_REPEATS] = fr._repeats
        if last is not None:
            it[I_HAS_LAST] = 1
            last_acc[0], last_acc[1], last_acc[2] = last
        else:
            it[I_HAS_LAST] = 0
        it[I_BLOCKED] = nav._accel_frozen
        it[I_ALIGNED] = ahrs._aligned
        it[I_PENDING] = 0
        it[I_EST_N] = nav._acc_n
        fl[F_COLLECTIVE] = bus.collective
        fl[F_SUM_UP] = nav._acc_up
        fl[F_SUM_X] = nav._acc_x
        fl[F_SUM_Y] = nav._acc_y
        setpoint = bus.sp_euler
        if setpoint is not self._sp_src[i]:  # guidance sets a new array when the setpoint changes, never writes one
            self._sp_src[i] = setpoint
            sp[:] = setpoint
        total = noise_src.total
        if total is not self._blocks[i]:  # a new noise block was drawn: the kernel reads a copy of it
            self._blocks[i] = total
            noise[: len(total)] = total

    def sync(self, i: int) -> None:
        """Before a Python visit of flight i: what the kernel did since the last export, into its objects."""
        tk, it, fl, last_acc, _, _, pend, est, torque, thrusts = self._rows[i]
        ints = it.tolist()
        m = ints[I_PENDING]
        if not m:
            return
        _, _, imu, noise_src, nav, fr, bus, ahrs, _, stage = self._objs[i]  # (pending: a kernel flight)
        j0 = ints[I_ROW_EXPORTED]
        noise_src.skip(m)  # the noise rows the kernel read
        imu._out[j0 : j0 + m] = pend[:m]  # the readings, in the IMU's own block (a stuck axis repeats them)
        imu._j = j0 + m
        imu._next_sample = imu.next_k = tk.item(T_IMU)
        fr._repeats = ints[I_REPEATS]
        fr._last = tuple(last_acc.tolist())
        _, nav._acc_up, nav._acc_x, nav._acc_y, t_est = fl.tolist()  # the F_* slots, in order
        nav._acc_n = ints[I_EST_N]
        if ints[I_FROZE]:  # the accelerometer froze at the last fast tick
            it[I_FROZE] = 0
            nav._accel_frozen = True
            if nav._ekf is not None:
                nav._ekf.set_accel_stuck(True)
        o = ahrs._out = est.copy()
        att = bus.att = _message(t_est, o, o.item(_O_ACC_W + 2), "ahrs")
        if ints[I_CONTROLLED]:  # attitude control ran (not in the hold phase)
            it[I_CONTROLLED] = 0
            stage._att, stage._stale = att, 0
            bus.torque = torque.copy()
            bus.thrusts = thrusts.copy()
        it[I_PENDING] = 0
