"""Speed of the simulation core: raw physics of a one-MagBot scene on the 4 x 3 layout versus the simulation's
control loop at the default 40 ms period (set-point planning, rollout, collision checks).

The control loop drives the MagBot to a new random gripper pose every 0.4 s; "raw" replays exactly the
controls it produced, step by step, with ``mj_step`` (same physics, no Python work per control period).
Run: ``python benchmarks/bench_simulation.py [--repeats 7] [--seconds 4]``. Prints medians over the repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np

from magbot_rl.model.kinematics import sample_reachable_poses
from magbot_rl.sim.simulation import Simulation


def control_loop(sim: Simulation, targets: np.ndarray, periods_per_target: int) -> tuple[float, np.ndarray]:
    """Steps per second through :meth:`Simulation.step`, and the controls it applied ``(steps, nu)``."""
    sim.reset()
    controls = []
    start = time.perf_counter()
    for target in targets:
        sim.magbots[0].command_gripper(target)
        for _ in range(periods_per_target):
            sim.step()
            controls.append(sim.last_controls())
    elapsed = time.perf_counter() - start
    controls = np.concatenate(controls)
    return len(controls) / elapsed, controls


def raw_mj_step(sim: Simulation, controls: np.ndarray) -> float:
    """Steps per second of plain ``mj_step`` replaying ``controls`` ``(steps, nu)`` on the same model."""
    sim.reset()
    model, data = sim.model, sim.data
    start = time.perf_counter()
    for ctrl in controls:
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
    return len(controls) / (time.perf_counter() - start)


def hold_mj_step(sim: Simulation, n_steps: int) -> float:
    """Steps per second of ``mj_step(nstep=n)`` with the MagBot standing still (for reference)."""
    sim.reset()
    start = time.perf_counter()
    mujoco.mj_step(sim.model, sim.data, nstep=n_steps)
    return n_steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="runs per figure; the median is printed")
    parser.add_argument("--seconds", type=float, default=4.0, help="simulated seconds per run")
    args = parser.parse_args()
    sim = Simulation()
    periods_per_target = 10
    n_targets = max(1, int(round(args.seconds / (periods_per_target * sim.control_period_s))))
    targets = sample_reachable_poses(np.random.default_rng(0), n_targets, sim.scene.layout, gamma_range_rad=(-0.5, 0.5))
    loop, raw, hold = [], [], []
    for _ in range(args.repeats):  # interleaved, so that machine noise hits all figures alike
        rate, controls = control_loop(sim, targets, periods_per_target)
        loop.append(rate)
        raw.append(raw_mj_step(sim, controls))
        hold.append(hold_mj_step(sim, len(controls)))
    loop_rate, raw_rate, hold_rate = (statistics.median(x) for x in (loop, raw, hold))
    ratio = statistics.median(raw_run / loop_run for raw_run, loop_run in zip(raw, loop))
    print(f"scene: 1 Gripper MagBot, 3 movers, 4 x 3 tiles; nq={sim.model.nq} nv={sim.model.nv} nu={sim.model.nu}")
    print(f"runs: {args.repeats} x {len(controls)} physics steps of 1 ms, new gripper target every 0.4 s")
    print(f"raw mj_step, same controls:  {raw_rate:9.0f} steps/s  ({raw_rate / 1000:5.1f} x real time)")
    print(f"control loop, 40 ms period:  {loop_rate:9.0f} steps/s  ({loop_rate / 1000:5.1f} x real time)")
    print(f"mj_step holding still:       {hold_rate:9.0f} steps/s  (reference)")
    print(f"cost ratio loop / raw:       {ratio:9.3f}  (median of per-run ratios; target <= 1.25)")


if __name__ == "__main__":
    main()
