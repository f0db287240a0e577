"""The README's vehicle paragraph: the compiled model's mass, inertia, thrust and drag, and the simulated
sensors' noise at rest against the bundled PX4 log, rendered as the README block.

    python tools/vehicle_numbers.py           print the block
    python tools/vehicle_numbers.py --write   write it into README.md (between <!-- vehicle:start/end -->)

tests/test_real_log_noise.py fails when the README's block differs from `render`.
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

import mujoco
import noise_check as nc  # tools/noise_check.py (this script's folder is on the path when it runs)
import numpy as np

from uavctl import docblock
from uavctl.plant import Plant, equivalent_drag_area
from uavctl.sensor_config import SensorsConfig

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
BLOCK = "vehicle"
WIDTH = 110  # characters per README line, as the rest of the README
DRAG_SPEEDS_MPS = (2.0, 5.0, 10.0)
NOISE_SEEDS = 10  # simulated rest runs averaged (noise_check's default)


def drag_fit(plant: Plant) -> tuple[float, float]:
    """The equivalent C·S (m²) along body x and the largest relative difference between MuJoCo's drag and
    −½·C·ρ·S·|V|·V at DRAG_SPEEDS_MPS (the check of tests/test_plant.py)."""
    m, d = plant.model, plant.data
    cs = equivalent_drag_area(m, np.array([1.0, 0.0, 0.0]))
    worst = 0.0
    for speed in DRAG_SPEEDS_MPS:
        plant.reset()
        d.qvel[0] = speed
        mujoco.mj_forward(m, d)
        expected = -0.5 * cs * m.opt.density * speed * speed
        worst = max(worst, abs(d.qfrc_passive[0] / expected - 1.0))
    return cs, worst


def render(log: nc.LogNoise, sim: dict[str, float]) -> str:
    """The paragraph, from the default model and the noise figures of `log` and of the simulation `sim`
    (noise_check.rest_std at the log's site)."""
    plant = Plant()
    m = plant.model
    mass = plant.mass_kg
    ixx, iyy, izz = plant.inertia_b.tolist()  # about the body axes (MuJoCo's body_inertia is principal)
    lo, hi = m.actuator_ctrlrange[0].tolist()
    tau, yaw = float(m.actuator_dynprm[0, 0]), abs(float(m.actuator_gear[0, 5]))
    cs, worst = drag_fit(plant)
    speeds = ", ".join(f"{s:g}" for s in DRAG_SPEEDS_MPS[:-1]) + f" and {DRAG_SPEEDS_MPS[-1]:g}"
    text = (
        f"`models/quad_plus.xml`: the paper's \"+\" layout, F450 class. Compiled mass {mass:.3f} kg, inertia about "
        f"the CoM Ixx = {ixx:.6f}, Iyy = {iyy:.6f}, Izz = {izz:.6f} kg·m², hover thrust m·g/4 = "
        f"{plant.hover_thrust_n:.3f} N per rotor ({lo:g}..{hi:g} N each, motor lag τ = {tau:g} s, yaw reaction "
        f"{yaw:g} N·m/N). Drag comes from MuJoCo's ellipsoid fluid model; its equivalent C·S = {cs:.4f} m² "
        f"reproduces −½·C·ρ·S·|V|·V to {100 * worst:.1f} % at {speeds} m/s. Sensor rates, noise and their sources "
        "are in [docs/sensors.md](docs/sensors.md); at rest the simulated barometer's σ is "
        f"{sim['baro'] / log.baro_std:.2f}× the real MS5611's in the bundled PX4 log and the accelerometer's "
        f"{sim['accel_z'] / log.accel_z_std:.2f}× (mean of {NOISE_SEEDS} simulated runs, `tools/noise_check.py`). "
        "Numbers: `python tools/vehicle_numbers.py --write`."
    )
    return textwrap.fill(text, WIDTH)


def measure() -> tuple[nc.LogNoise, dict[str, float]]:
    """The bundled log's noise figures and the simulation's at its site."""
    log = nc.read_log(nc.DEFAULT_LOG)
    return log, nc.rest_std(nc.at_site(SensorsConfig(), log.baro_alt_m), log.duration_s, seeds=NOISE_SEEDS)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write the block into README.md")
    args = ap.parse_args()
    body = render(*measure())
    if args.write:
        docblock.write(README, BLOCK, body)
    print(body)
    return 0


if __name__ == "__main__":
    sys.exit(main())
