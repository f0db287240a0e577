"""Check that a numba kernel can step MuJoCo itself: `mj_step` called through ctypes, with the GIL released.

For the lockstep engine's next step (docs/lockstep.md, "what is not done"): physics and the IMU-rate stages in
one compiled, threaded loop between two 100 Hz ticks. Flies N copies of the model for a second with plain
`mujoco.mj_step` and with the kernel, and prints whether every state and sensor value is the same bits.

    python tools/ctypes_step_check.py [--n 8]
"""

from __future__ import annotations

import argparse
import ctypes
from pathlib import Path

import numba
import numpy as np

from uavctl.mujoco_env import mujoco

ROOT = Path(__file__).resolve().parent.parent
MODEL = ROOT / "models" / "quad_plus.xml"


def _mj_step() -> ctypes._CFuncPtr:
    lib = ctypes.CDLL(next(Path(mujoco.__file__).parent.glob("libmujoco.so*")).as_posix())
    fn = lib.mj_step
    fn.argtypes, fn.restype = [ctypes.c_void_p, ctypes.c_void_p], None
    return fn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=8)
    args = ap.parse_args()
    mj_step = _mj_step()

    @numba.njit(nogil=True)
    def step_all(models: np.ndarray, datas: np.ndarray, nstep: int) -> None:
        for i in range(models.size):
            for _ in range(nstep):
                mj_step(models[i], datas[i])

    models = [mujoco.MjModel.from_xml_path(str(MODEL)) for _ in range(args.n)]
    ours, ref = ([mujoco.MjData(m) for m in models] for _ in range(2))
    for i, (a, b) in enumerate(zip(ours, ref, strict=True)):
        for d in (a, b):  # airborne, a different thrust each
            d.qpos[2] = 2.0
            d.ctrl[:] = 1.5 + 0.1 * i
    nstep = round(1.0 / models[0].opt.timestep)
    for m, d in zip(models, ref, strict=True):
        for _ in range(nstep):
            mujoco.mj_step(m, d)
    step_all(np.array([m._address for m in models], dtype=np.uint64),
             np.array([d._address for d in ours], dtype=np.uint64), nstep)
    same = all(np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
               and np.array_equal(a.sensordata, b.sensordata) for a, b in zip(ours, ref, strict=True))
    print(f"{args.n} vehicles, {nstep} steps each: the kernel's states and sensor data are "
          f"{'the same bits as' if same else 'DIFFERENT from'} mujoco.mj_step's")
    raise SystemExit(0 if same else 1)


if __name__ == "__main__":
    main()
