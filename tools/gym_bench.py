"""Benchmark: environment steps per second of uavctl.gym, on one core and two, against the plain flight loop
and raw `mj_step`, all in the same run.

Every figure is over whole episodes of the Fig. 8 pitch step (8 s simulated, resets included): the agent
flies at the torque level with a hand-set linear PD policy (its numpy evaluation, a few µs, is counted
as part of the agent's step). Measured:

    env           one UavctlEnv in this process
    async x1, x2  gymnasium.vector.AsyncVectorEnv with 1 and 2 worker processes (2 envs: one per core)
    flight loop   Flight(...).run() of the same scenario (construction included), as control steps per second
                  at the same control rate (simulated time × control_hz / wall time)
    raw mj_step   MuJoCo's step alone on the same model, as control steps per second (ticks / period)

Real-time factors (simulated s per wall s) are printed too. Repeats alternate the measurements, so that a
change of the shared machine's speed hits them alike; the medians are reported.

    nice -n 10 python tools/gym_bench.py [--control-hz 100] [--repeats 3] [--readme]

`--readme` writes the numbers into README.md between <!-- gym-bench:start --> and <!-- gym-bench:end -->.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from machine import cpu_model  # noqa: E402  (tools/ is on sys.path when run)

import uavctl.gym  # noqa: E402, F401  (registers the ids)
from uavctl import docblock  # noqa: E402
from uavctl.flight import Flight  # noqa: E402
from uavctl.gym.env import UavctlEnv  # noqa: E402
from uavctl.gym.policy import FEATURE_SCALE  # noqa: E402
from uavctl.plant import Plant  # noqa: E402
from uavctl.scenario import load_scenario  # noqa: E402

SCENARIO = ROOT / "scenarios" / "paper_fig8_pitch_step.yaml"
ENV_ID = "uavctl/PaperFig8PitchStep-v0"
# hand-set PD: per-axis gains on the normalised attitude error and body rate (uavctl.gym.policy features)
PD = np.zeros((3, 6))
PD[0, 0] = PD[1, 1] = 0.12
PD[0, 3] = PD[1, 4] = -0.16
PD[2, 2], PD[2, 5] = 0.25, -0.9


def pd_torque(obs: np.ndarray, torque_max: np.ndarray) -> np.ndarray:
    """The PD's torques for a batch of observations (rows); the setpoint entries are 13-15."""
    e = obs[..., 13:16] - obs[..., 0:3]
    e[..., 2] = (e[..., 2] + np.pi) % (2 * np.pi) - np.pi
    f = np.concatenate((e, obs[..., 3:6]), axis=-1) / FEATURE_SCALE
    return np.clip(torque_max * (f @ PD.T), -torque_max, torque_max)


def env_rate(control_hz: int, episodes: int) -> tuple[float, float]:
    """(steps/s, real-time factor) of one env in this process over whole episodes."""
    env = UavctlEnv(SCENARIO, control_hz=control_hz)
    high = env.action_space.high
    steps, sim = 0, 0.0
    t0 = time.perf_counter()
    for ep in range(episodes):
        obs, _ = env.reset(seed=ep)
        while True:
            obs, _, terminated, truncated, info = env.step(pd_torque(obs, high))
            steps += 1
            if terminated or truncated:
                sim += info["t_s"]
                break
    wall = time.perf_counter() - t0
    return steps / wall, sim / wall


def async_rate(control_hz: int, workers: int, steps_per_env: int) -> tuple[float, float]:
    """(steps/s, real-time factor) of an AsyncVectorEnv with `workers` envs (one process each)."""
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make(ENV_ID, control_hz=control_hz) for _ in range(workers)])
    try:
        high = envs.single_action_space.high
        obs, _ = envs.reset(seed=list(range(workers)))
        envs.step(pd_torque(obs, high))  # the workers' first step loads their compiled kernels: untimed
        t0 = time.perf_counter()
        for _ in range(steps_per_env):
            obs, *_ = envs.step(pd_torque(obs, high))
        wall = time.perf_counter() - t0
    finally:
        envs.close()
    steps = steps_per_env * workers
    return steps / wall, steps / control_hz / wall


def flight_rate(control_hz: int) -> tuple[float, float]:
    """(control-step equivalents/s, real-time factor) of the plain flight loop, construction included."""
    scn = load_scenario(SCENARIO)
    t0 = time.perf_counter()
    log = Flight(scn, None, None, None).run()
    wall = time.perf_counter() - t0
    sim = float(log.t_s[-1])
    return sim * control_hz / wall, sim / wall


def raw_rate(control_hz: int, sim_s: float = 8.0) -> tuple[float, float]:
    """(control-step equivalents/s, real-time factor) of raw mj_step."""
    plant = Plant(load_scenario(SCENARIO).vehicle.model)
    m, d = plant.model, plant.data
    n = round(sim_s * plant.physics_hz)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    wall = time.perf_counter() - t0
    return sim_s * control_hz / wall, sim_s / wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--control-hz", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=2, help="episodes per env measurement")
    ap.add_argument("--readme", action="store_true", help="write the numbers into README.md")
    args = ap.parse_args()
    hz = args.control_hz
    load_before = os.getloadavg()[0]
    env_rate(hz, 1)  # untimed: this process loads the compiled kernels (the env's and the flight's own)
    flight_rate(hz)
    steps = round(8.0 * hz)
    names = ("env", "async x1", "async x2", "flight loop", "raw mj_step")
    runs: dict[str, list[tuple[float, float]]] = {k: [] for k in names}
    for _ in range(args.repeats):
        runs["raw mj_step"].append(raw_rate(hz))
        runs["flight loop"].append(flight_rate(hz))
        runs["env"].append(env_rate(hz, args.episodes))
        runs["async x1"].append(async_rate(hz, 1, steps))
        runs["async x2"].append(async_rate(hz, 2, steps))
    med = {k: (statistics.median(r[0] for r in v), statistics.median(r[1] for r in v)) for k, v in runs.items()}
    lines = [
        f"uavctl.gym on {SCENARIO.name}, torque level at {hz} Hz, physics 1 kHz; {cpu_model()}, "
        f"{os.cpu_count()} logical CPUs; median of {args.repeats} repeats; "
        f"1-min load average {load_before:.1f} before, {os.getloadavg()[0]:.1f} after",
    ]
    for k, (sps, rtf) in med.items():
        lines.append(f"  {k:12s} {sps:10.0f} steps/s  {rtf:7.1f}x real time")
    env = med["env"][0]
    lines.append(
        f"  env / flight loop {env / med['flight loop'][0]:.2f}; env / raw mj_step {env / med['raw mj_step'][0]:.3f}; "
        f"async x2 / async x1 {med['async x2'][0] / med['async x1'][0]:.2f}"
    )
    text = "\n".join(lines)
    print(text)
    if args.readme:
        command = f"$ python tools/gym_bench.py --control-hz {hz}"
        docblock.write(ROOT / "README.md", "gym-bench", f"```\n{command}\n{text}\n```")
        print("wrote README.md")


if __name__ == "__main__":
    main()
