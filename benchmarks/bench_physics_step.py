"""Cost of one 1 ms physics step (issue 13, part 5): the scenes as built against the settings they had before.

The scripted expert runs ``--episodes`` episodes of MagBot/Reach-v0 and of MagBot/PickPlace-v0 (seeds 1000..); every
episode's start state and the controls of all its physics steps are recorded, then replayed open loop with plain
``mj_step`` on two models of the same scene: as built, and as built before (:func:`previous_spec`: MagBot legs
colliding with the tiles, the cube as two colliding halves, constraint islands on, one collision box per tile).
Printed per scene:

- steps per second of one core (CPU time of this thread), old and new, and the speed-up: the median of the ratios
  of 500-step chunks run back to back on both models, so that both see the machine's load of the moment;
- MuJoCo's own timers (``data.timer``, wall clock, microseconds per step, of each model's quickest pass);
- contacts, constraint rows and solver iterations per step;
- how far the new model's trajectories leave the old one's under the same controls (gripper point and cube centre).

Run: ``python benchmarks/bench_physics_step.py [--episodes 3] [--repeats 3] [--try movers_off_tiles ...]``; ``--try``
adds edits of the new model that were tried and not kept (:data:`TRIALS`) as further columns. For instruction counts,
free of the machine's load: ``--save rec.npz --replay-only new`` records once, then
``valgrind --tool=callgrind --toggle-collect=mj_step python benchmarks/bench_physics_step.py --load rec.npz
--replay-only old --scene MagBot/Reach-v0`` counts only the replay's ``mj_step`` (divide by the recorded steps).
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

import envs  # noqa: F401  (registers the environments)
from magbot_rl.experts import expert_for
from magbot_rl.model.scene import TILE_BLOCK_PREFIX, SceneConfig, build_spec, tile_position_m

# The full physics state plus the solver's warm start; not the applied body forces (always zero here), whose size
# is the number of bodies, which the old and the new model do not share.
SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION) & ~int(mujoco.mjtState.mjSTATE_XFRC_APPLIED)
SCENES = ("MagBot/Reach-v0", "MagBot/PickPlace-v0")
CHUNK_STEPS = 500
Recording = tuple[np.ndarray, np.ndarray, dict]  # start state, controls (steps, nu), body positions by name
TIMERS = ("STEP", "POS_KINEMATICS", "POS_INERTIA", "POS_COLLISION", "COL_BROAD", "COL_NARROW", "POS_MAKE",
          "VELOCITY", "ACTUATION", "CONSTRAINT", "ADVANCE")  # fmt: skip

# Contact bits before issue 13 part 5: (contype, conaffinity) by the geom's role.
_PREVIOUS_BITS = {"tile": (1, 30), "mover": (2, 31), "magbot": (4, 23), "pad": (8, 31), "object": (16, 31)}


def _role(name: str) -> str | None:
    prefix, _, part = name.partition("/")
    if prefix.startswith("tile"):
        return "tile"
    if prefix.startswith("mover"):
        return "mover" if part == "shell" else None
    if prefix.startswith("magbot"):
        return "pad" if part.startswith("pad") else "magbot"
    if prefix.startswith(("cube", "pedestal")):
        return "object"
    return None


def previous_spec(config: SceneConfig) -> mujoco.MjSpec:
    """The scene of ``config`` with the physics settings it had before issue 13 part 5: every MagBot part collides
    with the tiles, each tile collides as its own box (not one box per block of tiles), each cube collides as its
    two halves (2 g each, the box's contact parameters), MuJoCo finds constraint islands, and each tile is a body
    of its own. Joints, masses and names are those of :func:`build_spec`."""
    spec = build_spec(config)
    _tile_bodies(spec, config)
    spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    for geom in spec.geoms:
        role = _role(geom.name)
        if geom.name.startswith(TILE_BLOCK_PREFIX):
            geom.contype = geom.conaffinity = 0
        elif role is not None and (geom.contype or geom.conaffinity or geom.name.endswith("/surface")):
            geom.contype, geom.conaffinity = _PREVIOUS_BITS[role]
    for c in range(len(config.cubes)):
        box = spec.geom(f"cube{c}/box")
        for half in ("white_half", "red_half"):
            geom = spec.geom(f"cube{c}/{half}")
            geom.contype, geom.conaffinity = _PREVIOUS_BITS["object"]
            geom.mass = box.mass / 2
            geom.condim, geom.priority = box.condim, box.priority
            geom.friction, geom.solref, geom.solimp = box.friction, box.solref, box.solimp
        box.contype = box.conaffinity = 0
        box.mass = 0.0
    return spec


# What a tile's geom in tile.xml sets (the rest are MuJoCo's defaults there).
_TILE_GEOM_FIELDS = ("type", "size", "pos", "rgba", "contype", "conaffinity", "friction", "solref", "solimp", "condim",
                     "priority", "margin", "gap")  # fmt: skip


def _tile_bodies(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    """Each tile's geom back in a body of its own, ``tile<i>_<j>/tile`` (the scene before the tiles shared one)."""
    for i, j in zip(*np.nonzero(config.layout.mask)):
        geom = spec.geom(f"tile{i}_{j}/surface")
        attributes = {field: getattr(geom, field) for field in _TILE_GEOM_FIELDS}
        spec.delete(geom)
        body = spec.body("tiles").add_body(name=f"tile{i}_{j}/tile", pos=tile_position_m(config.layout, i, j))
        body.add_geom(name=f"tile{i}_{j}/surface", **attributes)


def _movers_off_tiles(model: mujoco.MjModel) -> None:
    for g in range(model.ngeom):
        name = model.geom(g).name
        if name.startswith("tile"):
            model.geom_conaffinity[g] &= ~2
        elif name.endswith("/shell"):
            model.geom_conaffinity[g] &= ~1
    _update_body_bits(model)


def _per_tile(model: mujoco.MjModel) -> None:
    for g in range(model.ngeom):
        name = model.geom(g).name
        if name.startswith(TILE_BLOCK_PREFIX):
            model.geom_contype[g] = model.geom_conaffinity[g] = 0
        elif name.startswith("tile") and name.endswith("/surface"):
            model.geom_contype[g], model.geom_conaffinity[g] = _PREVIOUS_BITS["tile"]
    _update_body_bits(model)


def _update_body_bits(model: mujoco.MjModel) -> None:
    for b in range(model.nbody):  # the broadphase filters by the bodies' bits: the OR of their geoms'
        geoms = slice(model.body_geomadr[b], model.body_geomadr[b] + model.body_geomnum[b])
        if model.body_geomnum[b]:
            model.body_contype[b] = np.bitwise_or.reduce(model.geom_contype[geoms])
            model.body_conaffinity[b] = np.bitwise_or.reduce(model.geom_conaffinity[geoms])


def _set_option(field: str, value) -> callable:
    return lambda model: setattr(model.opt, field, value)


def _disable(flag: mujoco.mjtDisableBit) -> callable:
    return lambda model: setattr(model.opt, "disableflags", model.opt.disableflags | int(flag))


# Edits of the new model tried and not kept: description, edit of a compiled model.
TRIALS = {
    "per_tile": ("one collision box per tile instead of per block of tiles (the scene before the blocks)", _per_tile),
    "movers_off_tiles": ("movers never tested against the tiles (they can touch them when tilted)", _movers_off_tiles),
    "cg": ("conjugate-gradient solver instead of Newton", _set_option("solver", mujoco.mjtSolver.mjSOL_CG)),
    "pgs": ("projected Gauss-Seidel solver instead of Newton", _set_option("solver", mujoco.mjtSolver.mjSOL_PGS)),
    "sparse": ("sparse constraint Jacobian (auto picks dense below 60 DoF)",
               _set_option("jacobian", mujoco.mjtJacobian.mjJAC_SPARSE)),
    "no_warmstart": ("solver warm start off", _disable(mujoco.mjtDisableBit.mjDSBL_WARMSTART)),
    "tolerance_1e-6": ("solver tolerance 1e-6 instead of 1e-8", _set_option("tolerance", 1e-6)),
    "contacts_off": ("no contacts at all: a bound on what collision pruning can give, not a candidate",
                     _disable(mujoco.mjtDisableBit.mjDSBL_CONTACT)),
}  # fmt: skip


def record(env_id: str, episodes: int, seed: int) -> tuple[SceneConfig, list[Recording]]:
    """The scene of ``env_id`` and, per expert episode, its start state, controls ``(steps, nu)`` and body positions
    by name (a task's reset moves the pedestals in the model)."""
    env = gym.make(env_id)
    act, sim = expert_for(env), env.unwrapped.sim
    recordings = []
    for episode in range(episodes):
        observation, _ = env.reset(seed=seed + episode)
        if hasattr(act, "reset"):
            act.reset()
        start = np.zeros(mujoco.mj_stateSize(sim.model, SPEC))
        mujoco.mj_getState(sim.model, sim.data, start, SPEC)
        controls, done = [], False
        while not done:
            observation, _, terminated, truncated, _ = env.step(act(observation))
            done = terminated or truncated
            controls.append(sim.last_controls())
        positions = {sim.model.body(b).name: sim.model.body_pos[b].copy() for b in range(sim.model.nbody)}
        recordings.append((start, np.concatenate(controls), positions))
    scene = sim.scene
    env.close()
    return scene, recordings


def chunks(recordings: list[Recording], model: mujoco.MjModel) -> list[Recording]:
    """The recordings cut into runs of at most :data:`CHUNK_STEPS` steps, each with its start state (on ``model``)."""
    data, pieces = mujoco.MjData(model), []
    for start, controls, body_pos in recordings:
        begin_episode(model, data, start, body_pos)
        for begin in range(0, len(controls), CHUNK_STEPS):
            state = np.zeros_like(start)
            mujoco.mj_getState(model, data, state, SPEC)
            pieces.append((state, controls[begin : begin + CHUNK_STEPS], body_pos))
            replay(model, data, controls[begin : begin + CHUNK_STEPS])
    return pieces


def begin_episode(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray, body_pos: dict) -> None:
    for b in range(model.nbody):
        model.body_pos[b] = body_pos.get(model.body(b).name, model.body_pos[b])
    mujoco.mj_setState(model, data, state, SPEC)


def replay(model: mujoco.MjModel, data: mujoco.MjData, controls: np.ndarray) -> None:
    for ctrl in controls:
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)


def timings(models: dict[str, mujoco.MjModel], pieces, repeats: int) -> tuple[dict, dict]:
    """CPU seconds per chunk, and per model MuJoCo's timers (us per step) of its quickest pass over all chunks."""
    datas = {name: mujoco.MjData(model) for name, model in models.items()}
    seconds = {name: [] for name in models}
    passes = {name: [] for name in models}  # per pass: timer seconds summed over the chunks
    n_steps = sum(len(controls) for _, controls, _ in pieces)
    for _ in range(repeats):
        for name in models:
            passes[name].append(dict.fromkeys(TIMERS, 0.0))
        for state, controls, body_pos in pieces:
            for name, model in models.items():  # back to back: both share the load of the moment
                data = datas[name]
                begin_episode(model, data, state, body_pos)
                before = [data.timer[getattr(mujoco.mjtTimer, f"mjTIMER_{t}")].duration for t in TIMERS]
                begin = time.thread_time()
                replay(model, data, controls)
                seconds[name].append(time.thread_time() - begin)
                for t, start in zip(TIMERS, before):
                    passes[name][-1][t] += data.timer[getattr(mujoco.mjtTimer, f"mjTIMER_{t}")].duration - start
    timer_us = {}
    for name, totals in passes.items():
        quickest = min(totals, key=lambda pass_: pass_["STEP"])
        timer_us[name] = {t: quickest[t] / n_steps * 1e6 for t in TIMERS}
    return seconds, timer_us


def step_statistics(model: mujoco.MjModel, recordings) -> tuple[dict[str, float], np.ndarray]:
    """Mean contacts, constraint rows and solver iterations per step, and the trajectory of the gripper point and
    of the first cube's centre (zeros without a cube) over all recordings ``(steps, 6)``."""
    data = mujoco.MjData(model)
    gripper = model.site("magbot0/gripper").id
    cube = model.body("cube0/cube").id if "cube0/cube" in [model.body(b).name for b in range(model.nbody)] else None
    counts, path = [], []
    for start, controls, body_pos in recordings:
        begin_episode(model, data, start, body_pos)
        for ctrl in controls:
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data)
            counts.append((data.ncon, data.nefc, data.solver_niter[0]))
            path.append(np.concatenate([data.site_xpos[gripper], data.xpos[cube] if cube is not None else np.zeros(3)]))
    mean = np.mean(counts, axis=0)
    return {"contacts": mean[0], "rows": mean[1], "iterations": mean[2]}, np.array(path)


def candidate_pairs(model: mujoco.MjModel) -> int:
    """Geom pairs that MuJoCo's filters let through to a distance test: on different bodies that are not both fixed
    to the world or welded parent and child, passing the contype/conaffinity test, their bodies not excluded (MJX
    reserves contacts for each of these in every step)."""
    excluded = {(int(sig) >> 16, int(sig) & 0xFFFF) for sig in model.exclude_signature}
    weld, parent = model.body_weldid, model.body_parentid
    geoms = [g for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g]]
    count = 0
    for i, a in enumerate(geoms):
        for b in geoms[i + 1 :]:
            body_a, body_b = sorted((int(model.geom_bodyid[a]), int(model.geom_bodyid[b])))
            weld_a, weld_b = weld[body_a], weld[body_b]
            if weld_a == weld_b or (
                weld_a and weld_b and (weld_a == weld[parent[weld_b]] or weld_b == weld[parent[weld_a]])
            ):
                continue
            if not (
                model.geom_contype[a] & model.geom_conaffinity[b] or model.geom_contype[b] & model.geom_conaffinity[a]
            ):
                continue
            count += (body_a, body_b) not in excluded
    return count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3, help="expert episodes per scene (seeds 1000..)")
    parser.add_argument("--repeats", type=int, default=3, help="passes over the recorded chunks")
    parser.add_argument("--save", help="add the recordings to this .npz file")
    parser.add_argument("--load", help="read the recordings from this .npz file instead of running the experts")
    parser.add_argument(
        "--replay-only", choices=("old", "new", *TRIALS), help="only replay the recordings on one model"
    )
    parser.add_argument("--try", dest="try_", nargs="+", choices=TRIALS, help="also time these edits of the new model")
    parser.add_argument("--scene", choices=SCENES, help="only this scene")
    args = parser.parse_args()
    for env_id in [args.scene] if args.scene else SCENES:
        if args.load:
            stored = np.load(args.load, allow_pickle=True)
            scene = stored[f"{env_id}/scene"].item()
            starts, controls, positions = (stored[f"{env_id}/{key}"] for key in ("starts", "controls", "body_pos"))
            if not all(isinstance(p, dict) for p in positions):
                raise SystemExit(f"{args.load}: recorded before body positions were kept by name: record anew (--save)")
            recordings = [
                (np.asarray(a, float), np.asarray(c, float), p) for a, c, p in zip(starts, controls, positions)
            ]
        else:
            scene, recordings = record(env_id, args.episodes, seed=1000)
        if args.save:
            saved = dict(np.load(args.save, allow_pickle=True)) if Path(args.save).exists() else {}
            saved[f"{env_id}/scene"] = np.array(scene, dtype=object)
            for index, key in enumerate(("starts", "controls", "body_pos")):
                saved[f"{env_id}/{key}"] = np.array([recording[index] for recording in recordings], dtype=object)
            np.savez(args.save, **saved)
        models = {"old": previous_spec(scene).compile(), "new": build_spec(scene).compile()}
        replayed = [args.replay_only] if args.replay_only in TRIALS else []
        for name in dict.fromkeys([*(args.try_ or ()), *replayed]):  # a replayed trial needs no --try
            models[name] = copy.deepcopy(models["new"])
            TRIALS[name][1](models[name])
        if args.replay_only:
            model = models[args.replay_only]
            data = mujoco.MjData(model)
            for start, controls, body_pos in recordings:
                begin_episode(model, data, start, body_pos)
                replay(model, data, controls)
            continue
        seconds, timer_us = timings(models, chunks(recordings, models["old"]), args.repeats)
        n_steps = sum(len(recording[1]) for recording in recordings)
        print(f"\n{env_id}: {len(recordings)} expert episodes, {n_steps} physics steps, {args.repeats} passes")
        header = "".join(f"{name:>18s}" for name in models)
        print(f"  {'':28s}{header}")
        rate = "".join(f"{CHUNK_STEPS / statistics.median(values):18.0f}" for values in seconds.values())
        print(f"  {'steps/s of one core':28s}{rate}")
        old = np.array(seconds["old"])
        speedup = "".join(f"{statistics.median(old / np.array(values)):18.3f}" for values in seconds.values())
        print(f"  {'speed-up over old':28s}{speedup}")
        print("  MuJoCo timers (us/step):")
        for t in TIMERS:
            print(f"  {t.lower():28s}" + "".join(f"{timer_us[name][t]:18.2f}" for name in models))
        stats, paths = {}, {}
        for name, model in models.items():
            stats[name], paths[name] = step_statistics(model, recordings)
        print(f"  {'candidate geom pairs':28s}" + "".join(f"{candidate_pairs(model):18d}" for model in models.values()))
        for key in ("contacts", "rows", "iterations"):
            print(f"  {key + ' per step':28s}" + "".join(f"{stats[name][key]:18.2f}" for name in models))
        for name in list(models)[1:]:
            gripper = np.linalg.norm(paths[name][:, :3] - paths["old"][:, :3], axis=1).max()
            cube = np.linalg.norm(paths[name][:, 3:] - paths["old"][:, 3:], axis=1).max()
            print(
                f"  same controls, {name} vs old: gripper point within {gripper * 1e3:.4f} mm, cube {cube * 1e3:.4f} mm"
            )
    if not args.replay_only:
        print(
            "\nold: MagBot legs collide with the tiles, one collision box per tile, the cube collides as two halves, "
            "constraint islands on"
        )
        for name in args.try_ or ():
            print(f"{name}: {TRIALS[name][0]}")


if __name__ == "__main__":
    main()
