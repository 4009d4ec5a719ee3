"""Demo: drive one Gripper MagBot through a few gripper poses and both modes, and print the tracking error.

Run: ``python -m magbot_rl.demo`` (about 20 s of simulated time; a few seconds of wall time).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from magbot_rl.sim.simulation import Simulation

# (label, gripper pose x, y, z, alpha, beta, gamma, f in m/rad, single-track mode)
WAYPOINTS = (
    ("paper's payload pose", (0.480, 0.360, 0.36173, 0.0, 0.0, 0.0, 0.0), False),
    ("open fingers 10 mm", (0.480, 0.360, 0.38, 0.0, 0.0, 0.0, 0.010), False),
    ("tilt alpha -40 deg", (0.480, 0.460, 0.33, np.radians(-40), 0.0, 0.0, 0.010), False),
    ("turn beta 30, gamma 10 deg", (0.500, 0.460, 0.36, np.radians(-20), np.radians(30), np.radians(10), 0.005), False),
    ("single-track mode", (0.480, 0.360, 0.37, 0.0, 0.0, 0.0, 0.008), True),
    ("single-track, gamma -10 deg", (0.430, 0.360, 0.39, 0.0, 0.0, np.radians(-10), 0.008), True),
    ("back to default mode", (0.480, 0.360, 0.38, 0.0, 0.0, 0.0, 0.010), False),
)
_SCALE = np.array([1e3, 1e3, 1e3, np.degrees(1), np.degrees(1), np.degrees(1), 1e3])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hold-s", type=float, default=2.0, help="simulated seconds given to each waypoint")
    args = parser.parse_args(argv)
    sim = Simulation()
    periods = int(round(args.hold_s / sim.control_period_s))
    print(f"{'waypoint':30s} {'mode':>12s} | error after {args.hold_s:g} s: x y z [mm]  alpha beta gamma [deg]  f [mm]")
    start = time.perf_counter()
    worst = np.zeros(7)
    for label, pose, single_track in WAYPOINTS:
        sim.magbots[0].command_gripper(np.array(pose), single_track)
        collisions = sim.step(periods)
        while sim.magbots[0].switching_mode():
            collisions = collisions.union(sim.step(periods))
        error = (sim.magbots[0].gripper_pose() - np.array(pose)) * _SCALE
        worst = np.maximum(worst, np.abs(error))
        mode = "single-track" if sim.magbots[0].single_track() else "default"
        note = f"  collisions: {collisions.counts()}" if collisions else ""
        print(f"{label:30s} {mode:>12s} | " + " ".join(f"{e:+7.3f}" for e in error) + note)
    wall = time.perf_counter() - start
    print("worst |error|:" + " " * 31 + " ".join(f"{e:7.3f}" for e in worst))
    print(f"simulated {sim.time_s:.1f} s in {wall:.1f} s of wall time ({sim.time_s / wall:.1f} x real time)")
    if sim.warnings():
        print(f"MuJoCo warnings: {sim.warnings()}")


if __name__ == "__main__":
    main()
