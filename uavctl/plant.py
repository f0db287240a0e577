"""The plant: a MuJoCo quadrotor with named accessors, rotor thrust input, wind, pushes and crash detection.

Only the plant and the sensors may read the true state (`truth()` and the properties below); estimators
and controllers get measurements and estimates instead.

A `PhysicalDraw` (uavctl/randomize.py) changes this plant's own MjModel at construction (mass, inertia,
motor lag, thrust limits); `mass_kg`, `inertia_b`, `hover_thrust_n` and `rotor_max_n` stay the model
file's nominal values, which is what the controllers are told.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uavctl import randomize
from uavctl.messages import TrueState
from uavctl.mujoco_env import body_inertia_diag, mujoco
from uavctl.randomize import ModelValues, PhysicalDraw
from uavctl.rotations import quat_to_euler

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
DEFAULT_MODEL = MODELS_DIR / "scene.xml"
BODY = "quad"
ROTORS = ("rotor1", "rotor2", "rotor3", "rotor4")
SENSORS = ("accel", "gyro", "mag", "pos", "quat", "linvel", "sonar")
# MuJoCo's checks in mj_step (mj_checkPos, mj_checkVel, mj_checkAcc): a NaN, an infinity or a magnitude above
# mjMAXVAL (1e10) in qpos, qvel or qacc raises one of these warnings and, autoreset being on (the default),
# resets the simulation (mj_resetData: the model's default pose at rest, time 0, applied forces cleared), then
# steps on from there. The vehicle's true state then jumps where no force put it: the flight has diverged.
UNSTABLE_WARNINGS = (
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
)


class ModelError(ValueError):
    """The model file is missing or lacks something the plant needs."""


@dataclass(frozen=True)
class CrashLimits:
    """When a flight counts as crashed."""

    max_tilt_rad: float = math.radians(80.0)  # rad, tilt of body z from world z
    max_impact_speed_mps: float = 2.0  # m/s, vertical speed when a geom first touches the ground


def _resolve_model(path: str | Path | None) -> Path:
    if path is None:
        return DEFAULT_MODEL
    p = Path(path)
    if not p.is_absolute() and not p.exists() and (MODELS_DIR / p).exists():
        p = MODELS_DIR / p
    return p


def load_model(path: str | Path | None = None) -> mujoco.MjModel:
    """Compile an MJCF file and check it has the body, rotors and sensors the plant needs."""
    p = _resolve_model(path)
    if not p.is_file():
        raise ModelError(f"model file not found: {p}")
    try:
        model = mujoco.MjModel.from_xml_path(str(p))
    except ValueError as exc:
        raise ModelError(f"{p}: MuJoCo could not compile it: {exc}") from None
    missing = []
    names = {
        "body": (mujoco.mjtObj.mjOBJ_BODY, (BODY,)),
        "actuator": (mujoco.mjtObj.mjOBJ_ACTUATOR, ROTORS),
        "sensor": (mujoco.mjtObj.mjOBJ_SENSOR, SENSORS),
    }
    for kind, (obj, wanted) in names.items():
        missing += [f"{kind} '{n}'" for n in wanted if mujoco.mj_name2id(model, obj, n) < 0]
    if missing:
        raise ModelError(
            f"{p}: missing {', '.join(missing)} (a uavctl vehicle needs body '{BODY}', "
            f"actuators {', '.join(ROTORS)} and sensors {', '.join(SENSORS)})"
        )
    dyn = {int(model.actuator(n).dyntype[0]) for n in ROTORS}
    if len(dyn) != 1:
        raise ModelError(f"{p}: the four rotors must share one dyntype (a mixed set flips the vehicle)")
    return model


def rest_height(model: mujoco.MjModel) -> float:
    """z of the vehicle body's origin when it stands level on flat ground at z = 0: the depth of its lowest
    contact sphere (its feet) below the origin."""
    body = model.body(BODY).id
    feet = [
        model.geom_pos[g, 2] - model.geom_size[g, 0]
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == body and model.geom_contype[g] and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
    ]
    if not feet:
        raise ModelError(f"body '{BODY}' has no contact spheres (feet) to stand on")
    return -float(min(feet))


def model_rest_height(path: str | Path | None) -> float:
    """`rest_height` of a model file (compiled once per process while the file is unchanged)."""
    p = _resolve_model(path)
    if not p.is_file():
        raise ModelError(f"model file not found: {p}")
    return _rest_height_of(str(p.resolve()), p.stat().st_mtime_ns)


@functools.lru_cache(maxsize=16)
def _rest_height_of(path: str, mtime_ns: int) -> float:
    return rest_height(load_model(path))


def _ellipsoid_projected_area(r: np.ndarray, u: np.ndarray) -> float:
    """Area of an axis-aligned ellipsoid (semi-axes r) projected on the plane normal to unit u.

    The lemma in MuJoCo's fluid documentation (computation/fluid.rst, "Ellipsoid projection").
    """
    rx, ry, rz = r
    ux, uy, uz = u
    num = (ry * rz) ** 4 * ux**2 + (rz * rx) ** 4 * uy**2 + (rx * ry) ** 4 * uz**2
    den = (ry * rz) ** 2 * ux**2 + (rz * rx) ** 2 * uy**2 + (rx * ry) ** 2 * uz**2
    return math.pi * math.sqrt(num / den)


def equivalent_drag_area(model: mujoco.MjModel, direction_b: np.ndarray) -> float:
    """C·S (m²) such that MuJoCo's quadratic drag along `direction_b` equals -½·C·ρ·S·|V|·V (paper eq. 7).

    MuJoCo's ellipsoid model gives f_D = -ρ·[C_blunt·A_proj + C_slender·(A_max - A_proj)]·|v|·v per geom,
    with A_max = π·r_max·r_mid, so C·S = 2·Σ[C_blunt·A_proj + C_slender·(A_max - A_proj)].
    Only ellipsoid geoms with fluidshape="ellipsoid" whose axes are aligned with the body are supported.
    """
    u = np.asarray(direction_b, float) / np.linalg.norm(direction_b)
    body = model.body(BODY).id
    total = 0.0
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != body or model.geom_fluid[g, 0] == 0:
            continue
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            raise ModelError("equivalent_drag_area supports ellipsoid fluid geoms only")
        r = model.geom_size[g].copy()
        c_blunt, c_slender = model.geom_fluid[g, 1], model.geom_fluid[g, 2]
        a_proj = _ellipsoid_projected_area(r, u)
        s = np.sort(r)
        a_max = math.pi * s[2] * s[1]
        total += 2.0 * (c_blunt * a_proj + c_slender * (a_max - a_proj))
    return total


class Plant:
    """A MuJoCo quadrotor. Inputs are rotor thrusts (N); outputs are the true state and sensor readings."""

    def __init__(
        self,
        model_path: str | Path | None = None,
        physics_hz: int | None = None,
        crash: CrashLimits | None = None,
        physical: PhysicalDraw | None = None,
    ) -> None:
        self.model = load_model(model_path)
        m = self.model
        if physics_hz is not None:
            m.opt.timestep = 1.0 / physics_hz
        self.data = mujoco.MjData(m)
        self.crash_limits = crash or CrashLimits()
        self.body_id = m.body(BODY).id
        self.physics_hz = round(1.0 / m.opt.timestep)
        if abs(self.physics_hz * m.opt.timestep - 1.0) > 1e-9:
            raise ModelError(f"timestep {m.opt.timestep} s is not 1/N of a second")
        self.dt_s = m.opt.timestep
        self.gravity = float(-m.opt.gravity[2])
        # nominal values (the model file's): what the controllers are told, also under randomization
        self.mass_kg = float(m.body_subtreemass[self.body_id])
        self.inertia_b = body_inertia_diag(m, self.body_id)  # about the CoM, in body axes
        self.hover_thrust_n = self.mass_kg * self.gravity / len(ROTORS)
        self.rotor_ids = [m.actuator(n).id for n in ROTORS]
        self.rotor_max_n = float(m.actuator_ctrlrange[self.rotor_ids[0], 1])
        # the true model: the draw written into this plant's MjModel, once (uavctl/randomize.py lists the fields)
        self.nominal_values: ModelValues | None = None
        self.true_values: ModelValues | None = None
        if physical is not None:
            self._randomize(physical)
        self._body_mass = float(m.body_mass[self.body_id])  # the true body mass, which a payload adds to
        com = m.body_ipos[self.body_id]
        self.rotor_pos_b = np.array([m.site_pos[m.actuator_trnid[i, 0]] - com for i in self.rotor_ids])
        self.rotor_gear = np.array([m.actuator_gear[i] for i in self.rotor_ids])
        self.range_offset_m = float(m.site("sonar").pos[2])
        d = self.data
        self._acc = d.sensor("accel").data
        self._gyro = d.sensor("gyro").data
        self._mag = d.sensor("mag").data
        self._pos = d.sensor("pos").data
        self._quat = d.sensor("quat").data
        self._vel = d.sensor("linvel").data
        self._range = d.sensor("sonar").data
        self._sensordata = d.sensordata
        self._truth_slices = tuple(
            slice(int(m.sensor(n).adr[0]), int(m.sensor(n).adr[0] + m.sensor(n).dim[0]))
            for n in ("pos", "linvel", "quat", "gyro", "accel")
        )
        self._range_adr = int(m.sensor("sonar").adr[0])
        # views kept once (MuJoCo's accessors build a new array object per call); a lockstep RowPlant
        # points them at its row of the batch, so the methods below serve both
        self._ctrl, self._act = d.ctrl, d.act
        self._qpos, self._qvel, self._qfrc, self._xfrc = d.qpos, d.qvel, d.qfrc_applied, d.xfrc_applied
        self._cos_max_tilt = math.cos(self.crash_limits.max_tilt_rad)
        # accel then gyro, one view when MuJoCo stores them next to each other (for `imu_truth_view`)
        acc_adr, gyro_adr = int(m.sensor("accel").adr[0]), int(m.sensor("gyro").adr[0])
        self._imu_view = d.sensordata[acc_adr : acc_adr + 6] if gyro_adr == acc_adr + 3 else None
        self._ground_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == 0}
        self._last_vz = 0.0
        # the live counters of MuJoCo's instability warnings (cleared by mj_resetData in `reset`)
        self._unstable_stats = tuple(d.warning[w] for w in UNSTABLE_WARNINGS)
        self.reset()

    def _randomize(self, physical: PhysicalDraw) -> None:
        m = self.model
        if physical.motor_tau_s is not None:
            dyn = int(m.actuator_dyntype[self.rotor_ids[0]])
            if dyn not in (mujoco.mjtDyn.mjDYN_FILTER, mujoco.mjtDyn.mjDYN_FILTEREXACT):
                raise ModelError(
                    f"randomize.motor_tau: the rotors have no first-order motor lag to change (dyntype {dyn}; "
                    "allowed: filter, filterexact)"
                )
        self.nominal_values = randomize.model_values(m, self.body_id, self.rotor_ids)
        randomize.apply(m, self.body_id, self.rotor_ids, physical)
        self.true_values = randomize.model_values(m, self.body_id, self.rotor_ids)

    # --- state setting -----------------------------------------------------------------------
    def reset(self, pos_w: np.ndarray | None = None, yaw_rad: float = 0.0, on_ground: bool = False) -> None:
        """Put the vehicle at `pos_w` (default the hover keyframe's), level, at rest, motors at hover thrust.

        With `on_ground` the vehicle rests on its legs with motors off; its z is set from the model.
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        key = m.key("hover").id if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "hover") >= 0 else None
        if key is not None:
            mujoco.mj_resetDataKeyframe(m, d, key)
        if pos_w is not None:
            d.qpos[:3] = pos_w
        d.qpos[3:7] = [math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)]
        thrust = 0.0 if on_ground else self.hover_thrust_n
        d.act[:] = thrust
        d.ctrl[:] = thrust
        if on_ground:
            d.qpos[2] = self.rest_height_m()
        self.set_wind(np.zeros(3))
        self.push(np.zeros(3), np.zeros(3))
        self.set_payload(0.0)
        mujoco.mj_forward(m, d)
        if not on_ground:
            # The holding hand: in the air the nominal hover thrust balances the weight only if the mass is
            # the nominal one (a randomized or loaded vehicle is heavier or lighter), and an unbalanced held
            # vehicle would accelerate within each step, so its accelerometer would read an acceleration
            # that never happens and the at-rest alignment would learn it as a bias. The hand supplies the
            # reaction: the generalized force −qfrc_smooth (at rest qacc = M⁻¹·qfrc_smooth, so qacc = 0;
            # it is constant while held: pose, thrust and the still air do not change). Zero (bit for bit)
            # for the nominal vehicle. On the ground the contact holds the vehicle.
            d.qfrc_applied[:] = -d.qfrc_smooth
            mujoco.mj_forward(m, d)
        self._last_vz = 0.0
        self._start_qpos = d.qpos.copy()

    def hold(self, last: bool = False) -> None:
        """Pin the vehicle at its start pose, at rest (held on the stand while the estimators align).

        Called after each step of the hold phase: the next step's sensors then see the vehicle still,
        with whatever thrust it has (hover thrust in the air, motors off on the ground), the hand of
        `reset` taking up any difference from the weight. `last`: the hold ends here, and the hand lets
        go (`release`) before the first free step.
        """
        self._qpos[:] = self._start_qpos
        self._qvel[:] = 0.0
        if last:
            self.release()

    def release(self) -> None:
        """Take the holding hand's force (`reset`) off the vehicle."""
        self._qfrc[:] = 0.0

    def rest_height_m(self) -> float:
        """z of the body origin when the vehicle stands level on flat ground at z = 0."""
        return rest_height(self.model)

    def apply(self, thrusts_n: np.ndarray) -> None:
        """Command the four rotor thrusts (N); MuJoCo clamps to ctrlrange and applies the motor lag."""
        self._ctrl[:] = thrusts_n

    def step(self, n: int = 1) -> None:
        """Advance the physics by n steps."""
        mujoco.mj_step(self.model, self.data, n)

    def set_wind(self, wind_w: np.ndarray) -> None:
        """Air velocity in the world (m/s), seen by MuJoCo's fluid drag."""
        self.model.opt.wind[:] = wind_w

    def push(self, force_w: np.ndarray, torque_w: np.ndarray) -> None:
        """External force (N) and torque (N·m) at the CoM, world frame, held until changed."""
        self._xfrc[self.body_id, :3] = force_w
        self._xfrc[self.body_id, 3:] = torque_w

    def set_payload(self, extra_mass_kg: float) -> None:
        """Add mass at the body's CoM (a payload the controllers are not told about)."""
        self.model.body_mass[self.body_id] = self._body_mass + extra_mass_kg

    # --- truth ---------------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return self._clock()

    def _clock(self) -> float:
        """s, the simulation time (a lockstep plant reads its batch row's)."""
        return float(self.data.time)

    @property
    def pos_w(self) -> np.ndarray:
        return self._pos.copy()

    @property
    def vel_w(self) -> np.ndarray:
        return self._vel.copy()

    @property
    def quat_wb(self) -> np.ndarray:
        return self._quat.copy()

    @property
    def omega_b(self) -> np.ndarray:
        return self._gyro.copy()

    @property
    def gyro_b(self) -> np.ndarray:
        return self._gyro.copy()

    @property
    def specific_force_b(self) -> np.ndarray:
        return self._acc.copy()

    @property
    def mag_b(self) -> np.ndarray:
        return self._mag.copy()

    @property
    def range_m(self) -> float:
        return float(self._range[0])

    def imu_truth_view(self) -> np.ndarray | None:
        """specific_force_b then gyro_b as a live (6,) view of MuJoCo's sensor data, or None when MuJoCo
        does not store them side by side. It changes as the physics steps: the IMU reads it at its sample
        tick (one array for its kernel instead of six floats, at 500 Hz); never keep it as a value."""
        return self._imu_view

    @property
    def rotor_thrusts_n(self) -> np.ndarray:
        """Thrust each rotor produces now (after the motor lag)."""
        return self._act.copy()

    def euler_rad(self) -> tuple[float, float, float]:
        w, x, y, z = self._quat.tolist()
        return quat_to_euler(w, x, y, z)

    def truth(self) -> TrueState:
        """The true state now. Its arrays are views of one copy of MuJoCo's sensor data (one copy, not five)."""
        sd = self._sensordata.copy()
        s_pos, s_vel, s_quat, s_gyro, s_acc = self._truth_slices
        quat = sd[s_quat]
        w, x, y, z = quat.tolist()
        return TrueState(
            self._clock(),
            sd[s_pos],
            sd[s_vel],
            quat,
            np.array(quat_to_euler(w, x, y, z)),
            sd[s_gyro],
            sd[s_acc],
            sd.item(self._range_adr),
        )

    def truth_row(self) -> list[float]:
        """The true position, velocity, ZYX Euler angles, body rates and quaternion now, as 16 floats in that
        order: the values of `truth()` without its arrays (the logger writes them into a row at the log rate)."""
        sd = self._sensordata.tolist()
        s_pos, s_vel, s_quat, s_gyro, _ = self._truth_slices
        quat = sd[s_quat]
        w, x, y, z = quat
        return [*sd[s_pos], *sd[s_vel], *quat_to_euler(w, x, y, z), *sd[s_gyro], *quat]

    def rotor_thrust_list(self) -> list[float]:
        """`rotor_thrusts_n` as floats (no array copy)."""
        return self._act.tolist()

    # --- outcome -------------------------------------------------------------------------------
    def unstable(self) -> bool:
        """Whether MuJoCo has found the physics unstable (and reset it) since `reset`; cheap enough per step."""
        a, b, c = self._unstable_stats
        return bool(a.number or b.number or c.number)

    def instability(self) -> str | None:
        """MuJoCo's instability warning since `reset` (it then reset the simulation), as a cause, or None."""
        for w in UNSTABLE_WARNINGS:
            info, number = self._warning(w)
            if number:
                text = mujoco.mju_warningText(w, info)
                if self.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET:
                    then = "The model disables autoreset: the state went on from the unstable one."
                else:
                    then = "MuJoCo reset the simulation."
                return f"MuJoCo {mujoco.mjtWarning(w).name}: {text} {then}"
        return None

    def _warning(self, w: int) -> tuple[int, int]:
        """(lastinfo, number) of MuJoCo's warning counter w (a lockstep plant reads its batch row's)."""
        stat = self.data.warning[w]
        return int(stat.lastinfo), int(stat.number)

    def check_crash(self) -> str | None:
        """The cause if the vehicle has crashed now (tilt past the limit, or a hard ground impact), else None.

        Call it at a steady rate; the impact speed is the vertical speed at the previous call, so that a
        touchdown is judged by how fast the vehicle was coming down, not by the contact's rebound.
        """
        _, qx, qy, _ = self._quat.tolist()
        cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)
        vz_before = self._last_vz
        self._last_vz = float(self._vel[2])
        if cos_tilt < self._cos_max_tilt:
            return f"tilt {math.degrees(math.acos(max(-1.0, cos_tilt))):.0f} deg past the limit"
        if self.on_ground():
            impact = -min(vz_before, float(self._vel[2]))
            if impact > self.crash_limits.max_impact_speed_mps:
                return f"hit the ground at {impact:.1f} m/s"
        return None

    def on_ground(self) -> bool:
        """Whether any vehicle geom touches the ground."""
        return self._touches_ground(self.data)

    def _touches_ground(self, d: mujoco.MjData) -> bool:
        """Whether a contact of `d` is between a ground geom and a vehicle geom."""
        if not d.ncon:  # no contact at all (in flight)
            return False
        return any(
            (d.contact[i].geom1 in self._ground_geoms) != (d.contact[i].geom2 in self._ground_geoms)
            for i in range(d.ncon)
        )
