"""What reading contacts costs on a shared floor: 4 MagBots and 4 free movers (16 movers) on 8 x 6 tiles.

The same 40-step periods, with the same controls, are rolled out back to back on three models: as built (one
contact sensor per mover and per MagBot), the same without its contact sensors, and with the n^2 pair sensors of
the old design (one per pair of movers, 120 here). The classification in Python (:meth:`Simulation._collisions`)
is timed on its own. Figures are medians over the periods, in ms per period.

    python benchmarks/bench_contacts.py --periods 200 --repeats 5
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import numpy as np
from mujoco import rollout

from magbot_rl.model.layout import TileLayout
from magbot_rl.model.scene import MagBotConfig, SceneConfig, build_spec
from magbot_rl.sim.simulation import Simulation

SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
CTRL = int(mujoco.mjtState.mjSTATE_CTRL)


def floor_scene() -> SceneConfig:
    magbots = tuple(
        MagBotConfig((0.45 + 0.95 * (b % 2), 0.42 + 0.6 * (b // 2), 0.38, 0.0, 0.0, 0.0, 0.01)) for b in range(4)
    )
    free = tuple((0.2 + 0.5 * k, 1.30, 0.0) for k in range(4))
    return SceneConfig(layout=TileLayout.grid(8, 6), magbots=magbots, free_movers=free)


def _without_contact_sensors(scene: SceneConfig, pairs: bool) -> mujoco.MjModel:
    spec = build_spec(scene)
    for sensor in list(spec.sensors):
        if sensor.type == mujoco.mjtSensor.mjSENS_CONTACT:
            spec.delete(sensor)
    if pairs:
        body = mujoco.mjtObj.mjOBJ_BODY
        for a in range(scene.n_movers):
            for b in range(a + 1, scene.n_movers):
                spec.add_sensor(
                    name=f"pair{a}-{b}", type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=body, objname=f"mover{a}/mover",
                    reftype=body, refname=f"mover{b}/mover", intprm=[1, 0, 1],
                )  # fmt: skip
    return spec.compile()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    scene = floor_scene()
    sim = Simulation(scene, seed=0)
    rng = np.random.default_rng(0)
    # Record the periods: every MagBot wanders around its start, the free movers patrol a lane.
    starts, records = [np.array(m.pose) for m in scene.magbots], []
    for period in range(args.periods):
        if period % 10 == 0:
            for magbot, start in zip(sim.magbots, starts):
                magbot.command_gripper(start + rng.normal(0, [0.05, 0.05, 0.01, 0.1, 0.3, 0.2, 0.003]))
            for k, mover in enumerate(sim.free_movers):
                mover.command(np.array([0.2 + 0.5 * k + 0.15 * np.sin(period / 20), 1.30, 0.0]))
        state = np.zeros(mujoco.mj_stateSize(sim.model, SPEC))
        mujoco.mj_getState(sim.model, sim.data, state, SPEC)
        sim.step()
        records.append((state, sim.last_controls()))
    models = {
        "per-agent sensors (as built)": sim.model,
        "no contact sensors": _without_contact_sensors(scene, pairs=False),
        "n^2 mover-pair sensors": _without_contact_sensors(scene, pairs=True),
    }
    runner, steps = rollout.Rollout(nthread=0), sim.steps_per_period
    timings = {name: [] for name in models}
    classify = []
    buffers = {
        name: (mujoco.MjData(model), np.zeros((1, steps, mujoco.mj_stateSize(model, SPEC))),
               np.zeros((1, steps, model.nsensordata)))
        for name, model in models.items()
    }  # fmt: skip
    for _ in range(args.repeats):
        for state, controls in records:  # the three models back to back on each period: they share the load
            for name, model in models.items():
                data, states, sensors = buffers[name]
                start = time.perf_counter()
                runner.rollout([model], [data], state[None], controls[None], control_spec=CTRL, skip_checks=True,
                               nstep=steps, state=states, sensordata=sensors)  # fmt: skip
                timings[name].append(time.perf_counter() - start)
        for state, controls in records:  # the classification of each recorded period, as step() does it
            mujoco.mj_setState(sim.model, sim.data, state, SPEC)
            sim._ctrl[0] = controls
            sim._rollout.rollout([sim.model], [sim.data], state[None], sim._ctrl, control_spec=CTRL, skip_checks=True,
                                 nstep=steps, state=sim._states, sensordata=sim._sensors)  # fmt: skip
            start = time.perf_counter()
            sim._collisions()
            classify.append(time.perf_counter() - start)
    base = statistics.median(timings["no contact sensors"]) * 1e3
    ratio = {
        name: statistics.median(np.array(v) / np.array(timings["no contact sensors"])) for name, v in timings.items()
    }
    print(f"floor: {len(scene.magbots)} MagBots, {scene.n_movers} movers, nsensor as built {sim.model.nsensor}")
    print(f"{'rollout of one 40 ms period':34s} {'ms':>8s} {'x no sensors':>14s}")
    for name, values in timings.items():
        print(f"{name:34s} {statistics.median(values) * 1e3:8.3f} {ratio[name]:14.3f}")
    read = statistics.median(classify) * 1e3
    print(f"{'classification in Python':34s} {read:8.3f}")
    cost = ratio["per-agent sensors (as built)"] - 1.0 + read / base
    print(f"contact reading (sensors + classification) / physics: {cost:.3f} (target at most 0.10)")
    print("x no sensors: median over the periods of each period's ratio (the models ran back to back)")


if __name__ == "__main__":
    main()
