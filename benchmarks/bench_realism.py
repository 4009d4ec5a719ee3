"""What the realism mode costs per control period: the ideal model against ``realism="xplanar"`` (and each part
alone), one MagBot streaming a slow sine in x, side by side in one run.

Run: ``python benchmarks/bench_realism.py [--periods 200] [--repeats 5]``; prints the best of the repeats in ms per
40 ms period and the ratio to the ideal model. ``--ideal-only --src DIR`` times the ideal model of another checkout
(for example ``git worktree add /tmp/old <commit>``), to compare the ideal model before and after a change.
"""

from __future__ import annotations

import argparse
import sys
import time


def per_period_ms(realism, periods: int, repeats: int) -> float:
    """Best of ``repeats`` runs of ``periods`` control periods, in ms per period."""
    import numpy as np

    from magbot_rl.model.scene import SceneConfig
    from magbot_rl.sim.simulation import Simulation

    scene = SceneConfig() if realism is None else SceneConfig(realism=realism)
    sim = Simulation(scene, seed=0)
    magbot = sim.magbots[0]
    rest = magbot.gripper_target()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for i in range(periods):
            pose = rest.copy()
            pose[0] += 0.02 * np.sin(i / 10)
            magbot.command_gripper(pose)
            sim.step()
        best = min(best, (time.perf_counter() - start) / periods * 1000.0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--ideal-only", action="store_true", help="time the ideal model only")
    parser.add_argument("--src", help="import magbot_rl from this checkout instead")
    args = parser.parse_args()
    if args.src:
        sys.path.insert(0, args.src)
    ideal = per_period_ms(None, args.periods, args.repeats)
    print(f"ideal: {ideal:.3f} ms per period")
    if args.ideal_only:
        return
    from magbot_rl.model.realism import Realism

    parts = ["low_level_pid", "yaw_torque_by_angle", "play", "friction", "leg_compliance", "tile_offsets", "noise"]
    rows = [("xplanar (rotation zones off)", Realism.xplanar(rotation_zones=False)), ("xplanar", Realism.xplanar())]
    rows += [(part, Realism(**{part: True})) for part in parts]
    for name, realism in rows:
        ms = per_period_ms(realism, args.periods, args.repeats)
        print(f"{name}: {ms:.3f} ms per period, {ms / ideal:.2f}x the ideal model")


if __name__ == "__main__":
    main()
