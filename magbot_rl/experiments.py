"""The paper's experiments in simulation, for the ideal model and the XPlanar realism mode side by side.

``python -m magbot_rl.experiments NAME [--quick] [--out DIR]`` runs one (``accuracy``, ``docking``,
``oscillation``, ``payload``, ``pick_place``) and writes ``NAME.json`` and ``NAME.png`` under
``docs/experiments/`` (``--quick``: a short variant, the one the tests run, written as ``NAME_quick.*``). The
paper's figures come from SPEC section 6.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from magbot_rl.model.kinematics import check_workspace, inverse_kinematics
from magbot_rl.model.realism import Realism
from magbot_rl.model.scene import CubeConfig, DockingStationConfig, MagBotConfig, SceneConfig
from magbot_rl.sim.simulation import Simulation

OUT_DIR = Path(__file__).resolve().parent.parent / "docs" / "experiments"
AXES = ("x", "y", "z", "alpha", "beta", "gamma", "fingers")
_POSE_INDEX = dict(zip(AXES, range(7)))
_ANGULAR = {"alpha", "beta", "gamma"}
# The paper's Table II: mean absolute error and its standard deviation, mm or deg, per mode (None: not measured).
PAPER_ACCURACY = {
    "default": {"x": (0.427, 0.379), "y": (0.792, 0.568), "z": (0.441, 0.322), "alpha": (2.141, 1.625),
                "beta": (14.905, 7.89), "gamma": (0.084, 0.064), "fingers": (0.544, 0.508)},
    "single_track": {"x": (0.46, 0.409), "y": (1.266, 0.931), "z": (0.357, 0.338), "alpha": None, "beta": None,
                     "gamma": (0.09, 0.068), "fingers": (0.975, 1.173)},
}  # fmt: skip
PAPER_TRAJECTORIES_MM = {
    "default": {"circle": 1.069, "helix": 2.621},
    "single_track": {"circle": 1.631, "helix": 4.569},
}
# The paper's sweep ranges (m, rad, m of opening).
SWEEPS = {"x": (0.335, 0.625), "y": (0.248, 0.641), "z": (0.36173, 0.41437), "alpha": (math.radians(-40), 0.0),
          "beta": (math.radians(-30), math.radians(30)), "gamma": (math.radians(-10), math.radians(10)),
          "fingers": (0.0, 0.010)}  # fmt: skip
# Where the other axes rest during a sweep: the paper's payload pose raised to mid-height, fingers half open (the
# paper does not give its sweeps' rest pose: an assumption).
REST_POSE = (0.48, 0.36, 0.39, 0.0, 0.0, 0.0, 0.005)
PAYLOAD_POSE = (0.480, 0.360, 0.36173, 0.0, 0.0, 0.0)  # the paper's, gripper pointing up
MODES = {"default": False, "single_track": True}


def _realisms(quick: bool) -> dict[str, Realism]:
    del quick
    return {"ideal": Realism(), "xplanar": Realism.xplanar()}


def _scene(pose: tuple, single_track: bool, realism: Realism, **fields) -> SceneConfig:
    return SceneConfig(magbots=(MagBotConfig(tuple(pose), single_track),), realism=realism, **fields)


def _zones_for(poses: np.ndarray, single_track: bool, realism: Realism) -> Realism:
    """``realism`` with a rotation zone around each mover's path over a sweep's ``poses`` ``(N, 7)`` (tile-relative
    centres, the radius the farthest point plus 10 mm): the paper ran the sweeps that turn movers where its tiles
    allowed full turns."""
    if not realism.rotation_zones:
        return realism
    movers = inverse_kinematics(np.asarray(poses, dtype=float), 0.001, single_track)[..., :2]  # (N, 3, 2)
    centres = movers.mean(axis=0)
    radius = float(np.linalg.norm(movers - centres, axis=-1).max()) + 0.01
    zones = tuple(tuple(float(v) for v in np.mod(c, 0.24)) for c in centres)
    return dataclasses.replace(realism, zone_centres_m=zones, zone_radius_m=radius)


def _error(measured: np.ndarray, commanded: np.ndarray, axis: str) -> float:
    """Signed error of one axis in mm or deg."""
    i = _POSE_INDEX[axis]
    difference = measured[i] - commanded[i]
    return math.degrees(difference) if axis in _ANGULAR else 1000.0 * difference


def _sweep_points(axis: str, mode: bool, points: int) -> np.ndarray:
    """Set points ``(points, 7)`` of one axis's sweep. Where the paper's range leaves our layout (the lab's grid has
    its own origin) or the workspace, the sweep keeps the part of it around the rest pose that every check passes
    (the JSON gives the range used)."""
    index, (low, high) = _POSE_INDEX[axis], SWEEPS[axis]
    rest = np.array(REST_POSE)
    if axis == "alpha":  # pointing down at -40 deg the rest height would put the platform above its top
        rest[2] = 0.375
    dense = np.tile(rest, (201, 1))
    dense[:, index] = np.linspace(low, high, 201)
    scene = SceneConfig()
    feasible = check_workspace(dense, mode, scene.layout, scene.z_m, mover_size_m=0.155 + 0.004) == 0
    middle = int(np.argmin(np.abs(dense[:, index] - np.clip(rest[index], low, high))))
    if not feasible[middle]:
        raise ValueError(f"the {axis} sweep's rest pose {rest.tolist()} is outside the workspace")
    first, last = middle, middle
    while first > 0 and feasible[first - 1]:
        first -= 1
    while last < 200 and feasible[last + 1]:
        last += 1
    poses = np.tile(rest, (points, 1))
    poses[:, index] = np.linspace(dense[first, index], dense[last, index], points)
    return poses


def _statistics(errors: list[float]) -> dict:
    values = np.abs(np.asarray(errors, dtype=float))
    return {"mean_abs": float(values.mean()), "std_abs": float(values.std()), "max_abs": float(values.max())}


def _track(sim: Simulation, targets: Callable[[float], np.ndarray], duration_s: float, feedforward: bool = False):
    """Stream ``targets(t)`` (7,) to MagBot 0 once per control period for ``duration_s``: the pose at the period's
    end, or with ``feedforward`` the pose at its start and the path's rate (``command_gripper(velocity=...)``). The
    poses the path had at the periods' ends and those measured then, ``(periods, 7)`` each."""
    magbot, commanded, measured, period_s = sim.magbots[0], [], [], sim.control_period_s
    for period in range(int(round(duration_s / period_s))):
        start, end = period * period_s, (period + 1) * period_s
        if feedforward:
            rate = (targets(start + 1e-3) - targets(start - 1e-3)) / 2e-3
            magbot.command_gripper(targets(start), velocity=rate)
        else:
            magbot.command_gripper(targets(end))
        sim.step()
        commanded.append(targets(end))
        measured.append(magbot.gripper_pose())
    return np.array(commanded), np.array(measured)


def _sweep_simulation(axis: str, mode: bool, realism: Realism, poses: np.ndarray) -> Simulation:
    """A simulation at the first of a sweep's ``poses``. For the fingers, movers 1 and 2 fly at 3.5 mm as the paper's
    did, which takes mover 3's load off (without it, xplanar's mover 3 cannot turn the fingers in single-track)."""
    start = poses[0]
    sim = Simulation(_scene(start, mode, _zones_for(poses, mode, realism)), seed=0)
    if axis == "fingers":
        sim.magbots[0].command_flight_altitudes([0.0035, 0.0035, 0.001])
        _track(sim, lambda t: start, 0.5)
    return sim


def _quasi_static(axis: str, mode: bool, realism: Realism, points: int, hold_s: float) -> dict:
    poses = _sweep_points(axis, mode, points)
    sim = _sweep_simulation(axis, mode, realism, poses)
    errors = []
    for pose in poses:
        commanded, measured = _track(sim, lambda t, p=pose: p, hold_s)
        errors.append(_error(measured[-5:].mean(axis=0), pose, axis))  # the last 0.2 s of the hold
    return {**_statistics(errors), "range": [float(poses[0, _POSE_INDEX[axis]]), float(poses[-1, _POSE_INDEX[axis]])],
            "warnings": sim.warnings()}  # fmt: skip


def _continuous(axis: str, mode: bool, realism: Realism, duration_s: float) -> dict:
    poses = _sweep_points(axis, mode, 9)
    low, high = poses[0], poses[-1]
    sim = _sweep_simulation(axis, mode, realism, poses)

    def target(t: float) -> np.ndarray:
        return low + (high - low) * 0.5 * (1.0 - math.cos(2.0 * math.pi * t / duration_s))

    commanded, measured = _track(sim, target, duration_s)
    errors = [_error(m, c, axis) for m, c in zip(measured, commanded)]
    return {**_statistics(errors), "warnings": sim.warnings()}


def _trajectory(name: str, mode: bool, realism: Realism, quick: bool) -> dict:
    """The paper's two simultaneous-motion paths (its Fig. 7; sizes and speeds are assumptions, the paper gives
    none): an xy circle (r 50 mm, 10 s a turn) with a z sine (10 mm, 5 s), and a helix whose radius grows from 10
    to 70 mm over four 2.5 s turns while z rises 30 mm. Error: the 3-D position error (mm) at every period's end,
    streamed pose by pose and fed forward (pose and rate)."""
    x0, y0, z0 = 0.48, 0.36, 0.38
    rest = np.array([x0, y0, z0, 0.0, 0.0, 0.0, 0.005])
    duration = {"circle": 10.0, "helix": 10.0}[name] * (0.4 if quick else 1.0)

    def target(t: float) -> np.ndarray:
        pose = rest.copy()
        if name == "circle":
            angle, radius = 2 * math.pi * t / 10.0, 0.05
            pose[2] = z0 + 0.01 * math.sin(2 * math.pi * t / 5.0)
        else:
            angle, radius = 2 * math.pi * t / 2.5, 0.01 + 0.06 * t / 10.0
            pose[2] = z0 - 0.015 + 0.03 * t / 10.0
        pose[0], pose[1] = x0 + radius * math.cos(angle), y0 + radius * math.sin(angle)
        return pose

    result = {}
    for key, feedforward in (("streamed", False), ("fed_forward", True)):
        sim = Simulation(_scene(target(0.0), mode, realism), seed=0)
        commanded, measured = _track(sim, target, duration, feedforward)
        errors = 1000.0 * np.linalg.norm(measured[:, :3] - commanded[:, :3], axis=1)
        result[key] = {**_statistics(errors.tolist()), "warnings": sim.warnings()}
    return result


def accuracy(quick: bool = False) -> dict:
    """The paper's Table II protocol: each axis swept min to max alone, quasi-static (9 set points held 2 s) and
    continuous (a cosine min -> max -> min over 40 s), in both modes, and the two simultaneous-motion paths."""
    points, hold_s, duration_s = (3, 0.6, 4.0) if quick else (9, 2.0, 40.0)
    axes = ("x", "beta") if quick else AXES
    result = {"protocol": {"points": points, "hold_s": hold_s, "continuous_s": duration_s, "rest_pose": REST_POSE},
              "paper": PAPER_ACCURACY, "paper_trajectories_mm": PAPER_TRAJECTORIES_MM, "runs": {}}  # fmt: skip
    for realism_name, realism in _realisms(quick).items():
        for mode_name, mode in MODES.items():
            rows = {}
            for axis in axes:
                rows[axis] = {"quasi_static": _quasi_static(axis, mode, realism, points, hold_s),
                              "continuous": _continuous(axis, mode, realism, duration_s)}  # fmt: skip
                _progress(f"accuracy {realism_name} {mode_name} {axis}", rows[axis])
            for name in ("circle",) if quick else ("circle", "helix"):
                rows[name] = _trajectory(name, mode, realism, quick)
                _progress(f"accuracy {realism_name} {mode_name} {name}", rows[name])
            result["runs"][f"{realism_name}/{mode_name}"] = rows
    return result


def _progress(label: str, row: dict) -> None:
    print(f"  {label}: {json.dumps(row, default=float)[:160]}", file=sys.stderr, flush=True)


def oscillation(quick: bool = False) -> dict:
    """Single-track mode held still after a 1 mm sideways step, with the tilt axes on parameter set 0 and on set 1
    (the paper's Fig. 8): the gripper's y and mover 1's alpha torque over time, their amplitude and frequency."""
    duration_s = 3.0 if quick else 10.0
    result = {"duration_s": duration_s, "runs": {}}
    pose = np.array([*PAYLOAD_POSE, 0.005])
    # Single-track with set 0 and with set 1, and default mode with set 0, which the third mover keeps steady.
    for key, single_track, parameter_set in (("set0", True, 0), ("set1", True, 1), ("default_mode_set0", False, 0)):
        realism = Realism(low_level_pid=True, parameter_sets=(0, parameter_set))
        sim = Simulation(_scene(pose, single_track, realism), control_period_s=0.002, seed=0)
        magbot, times, y, torque = sim.magbots[0], [], [], []
        stepped = pose.copy()
        stepped[1] += 0.001
        for period in range(int(round(duration_s / sim.control_period_s))):
            magbot.command_gripper(stepped if period * sim.control_period_s >= 0.5 else pose)
            sim.step()
            times.append(sim.time_s)
            y.append(magbot.gripper_pose()[1])
            torque.append(float(magbot.mover_wrenches()[0, 3]))
        y_mm, torque_nm = 1000.0 * (np.array(y) - stepped[1]), np.array(torque)
        tail = np.array(times) >= duration_s / 2
        result["runs"][key] = {
            "y_amplitude_mm": float(np.ptp(y_mm[tail]) / 2),
            "torque_amplitude_nm": float(np.ptp(torque_nm[tail]) / 2),
            "frequency_hz": _dominant_frequency(y_mm[tail], sim.control_period_s),
            # The curves every 10 ms (the figures above come from every 2 ms period): the JSON stays small.
            "time_s": np.round(times[::5], 3).tolist(), "y_mm": np.round(y_mm[::5], 5).tolist(),
            "alpha_torque_nm": np.round(torque_nm[::5], 5).tolist(), "warnings": sim.warnings(),
        }  # fmt: skip
        _progress(f"oscillation {key}", {k: v for k, v in result["runs"][key].items() if not isinstance(v, list)})
    return result


def _dominant_frequency(signal: np.ndarray, step_s: float) -> float:
    spectrum = np.abs(np.fft.rfft(signal - signal.mean()))
    frequencies = np.fft.rfftfreq(len(signal), step_s)
    return float(frequencies[1:][np.argmax(spectrum[1:])])


def _movers_on_tiles(sim: Simulation) -> int:
    """How many contacts between a mover and a tile there are now: a mover that leans on the tiles passes part of
    its load to them, outside its wrenches."""
    model, data = sim.model, sim.data
    names = [(model.geom(c.geom1).name, model.geom(c.geom2).name) for c in data.contact[: data.ncon]]
    return sum(1 for pair in names if any(n.startswith("tile") for n in pair) and any("/shell" in n for n in pair))


def _held_wrenches(pose: np.ndarray, mode: bool, payload_kg: float, realism: Realism, seconds: float):
    """Mean mover wrenches ``(3, 6)`` over the last half of ``seconds`` held still with a payload in the gripper, and
    the mover-tile contacts at the end (:func:`_movers_on_tiles`)."""
    cube = CubeConfig(position_m=(0.1, 0.1, 0.008), mass_kg=max(payload_kg, 1e-6))  # "0 g": a weightless cube
    sim = Simulation(_scene(pose, mode, realism, cubes=(cube,)), seed=0)
    sim.grip_cube()
    wrenches = []
    for period in range(int(round(seconds / sim.control_period_s))):
        sim.magbots[0].command_gripper(pose)
        sim.step()
        if period * sim.control_period_s >= seconds / 2:
            wrenches.append(sim.magbots[0].mover_wrenches())
    return np.mean(wrenches, axis=0), _movers_on_tiles(sim)


def _pca_projection(features: np.ndarray) -> np.ndarray:
    """1-D PCA scores of ``features`` ``(n, 6)``, signed so that the last row scores above the first."""
    centred = features - features.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    scores = centred @ vt[0]
    return scores if scores[-1] >= scores[0] else -scores


def payload(quick: bool = False) -> dict:
    """0-70 g held still at the paper's pose in both modes: PCA of the mean mover wrenches as the paper does it
    (default: mover 1 minus mover 2; single-track: the mean of the three), and our pose-independent estimate, the
    payload's weight from the movers' total lift, at several poses."""
    payloads_g = [0, 30, 70] if quick else list(range(0, 80, 10))
    seconds = 1.0 if quick else 2.0
    closed = 0.012  # the fingers commanded 4 mm inside the 16 mm cube: the pads' springs squeeze it
    result = {"payloads_g": payloads_g, "runs": {}}
    poses = {"paper": (*PAYLOAD_POSE, closed), "off_centre": (0.40, 0.42, 0.375, 0.0, 0.0, 0.3, closed),
             "tilted": (0.50, 0.40, 0.37, -0.3, 0.0, 0.0, closed)}  # fmt: skip
    for realism_name, realism in _realisms(quick).items():
        for mode_name, mode in MODES.items():
            measured = poses if not quick else {"paper": poses["paper"]}
            runs = {name: [_held_wrenches(np.array(p), mode, g / 1000.0, realism, seconds) for g in payloads_g]
                    for name, p in measured.items()}  # fmt: skip
            held = {name: np.array([wrench for wrench, _ in rows]) for name, rows in runs.items()}
            on_tiles = {name: [contacts for _, contacts in rows] for name, rows in runs.items()}
            paper = held["paper"]
            features = paper[:, 0] - paper[:, 1] if not mode else paper.mean(axis=1)
            scores = _pca_projection(features)
            empty = held["paper"][0, :, 2].sum()  # total lift with the empty gripper, at the paper's pose
            estimates = {name: ((w[:, :, 2].sum(axis=1) - empty) / 9.81 * 1000.0).tolist() for name, w in held.items()}
            errors = [abs(e - g) for values in estimates.values() for e, g in zip(values, payloads_g)]
            result["runs"][f"{realism_name}/{mode_name}"] = {
                "pca_scores": scores.tolist(), "pca_ascending": bool(np.all(np.diff(scores) > 0)),
                "lift_estimate_g": estimates, "lift_estimate_max_error_g": float(max(errors)),
                "mover_tile_contacts": on_tiles,
            }  # fmt: skip
            _progress(f"payload {realism_name} {mode_name}", result["runs"][f"{realism_name}/{mode_name}"])
    return result


def pick_place(quick: bool = False) -> dict:
    """The paper's simulated pick-and-place (cube turned white side up onto a second platform of another height,
    ``flip=True``) and the real robot's 4+1-DoF version (no turn, ``flip=False``), by the scripted expert in the
    ideal model, xplanar, and xplanar without rotation zones: success and simulated time per success, against the
    paper's 19.661 s (simulation) and 1.142 min (real robot, 4+1 DoF)."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids)
    from magbot_rl.experts import expert_for

    episodes = 2 if quick else 10
    result = {"paper_s": {"flip": 19.661, "no_flip_real_robot": 68.52}, "episodes": episodes, "runs": {}}
    variants = {"ideal": "ideal", "xplanar": "xplanar",
                "xplanar_without_zones": {"preset": "xplanar", "rotation_zones": False}}  # fmt: skip
    for flip in (True, False):
        for name, realism in variants.items():
            env = gym.make("MagBot/PickPlace-v0", flip=flip, realism=realism)
            expert = expert_for(env.unwrapped)
            times, reasons = [], []
            for episode in range(episodes):
                observation, info = env.reset(seed=1_000_000 + episode)
                done, steps = False, 0
                while not done:
                    observation, _, terminated, truncated, info = env.step(expert(observation))
                    steps, done = steps + 1, terminated or truncated
                if info["is_success"]:
                    times.append(steps * env.unwrapped.control_period_s)
                reasons.append(info["termination_reason"] or info["truncation_reason"] or "time limit")
            env.close()
            key = f"{'flip' if flip else 'no_flip'}/{name}"
            result["runs"][key] = {"success_rate": len(times) / episodes, "endings": sorted(set(reasons)),
                                   "time_per_success_s": float(np.mean(times)) if times else None}  # fmt: skip
            _progress(f"pick_place {key}", result["runs"][key])
    return result


# Docking, on a 5 x 4 layout (the 4 x 3 leaves no room to park three movers beside a docked MagBot): the station's
# pose, the parking spots of legs 1, 2 and 3's movers in a row along the top, and the lane between them and the
# legs, which keeps 180 mm from both (footprints are 155 mm squares).
DOCKING_LAYOUT = (5, 4)
STATION_POSE = (0.60, 0.48, 0.39, 0.0, 0.0, 0.0, 0.0)
PARKING_XY_M = ((0.24, 0.84), (0.96, 0.84), (0.60, 0.84))
LANE_Y_M = 0.66
SETTLE_S = 3.0  # long enough for xplanar's yaw (accelerations within its torque) to turn the fingers 8 mm and settle
CARRIED_M = 0.005  # a picked-up MagBot follows its movers' command to within this on the position axes
CARRIED_FINGERS_M = 0.002  # and its fingers open to within this (xplanar's dead band leaves 0.8 mm)


def _drive(sim: Simulation, mover: int, waypoints: list, seconds_each: float = 1.0) -> bool:
    """Drive a free mover through (x, y) ``waypoints`` with its yaw kept; whether it collided on the way."""
    collided = False
    for x, y in waypoints:
        yaw = sim.movers[mover].setpoint()[2]
        sim.movers[mover].command(np.array([x, y, yaw]))
        collided |= bool(sim.step(int(round(seconds_each / sim.control_period_s))))
    return collided


def docking(quick: bool = False) -> dict:
    """Drop-offs and pick-ups at a docking station (``magbot_rl/assets/docking_cradle.xml``), the paper's 15 and 15,
    in the ideal model and in xplanar mode without rotation zones (the pick-up's test pose turns the fingers): the
    MagBot parks, its movers drive to parking spots, and come back in another order each time (the six orders of the
    three movers in turn: roles switch, as the paper's second pin allows). A drop-off counts where the station takes
    the MagBot and holds it within 1 mm and 1 deg while the movers leave; a pick-up where the movers take it back and
    carry it: it follows a command 50 mm away to within CARRIED_M (a leg left in its cradle would hold it back by
    centimetres) and opens its fingers 8 mm to within CARRIED_FINGERS_M. Any collision or MuJoCo warning in a cycle
    fails both. How well it then reaches that pose is reported beside it (``pose_error_m``): that is the realism's
    accuracy, which the accuracy experiment measures."""
    realisms = {"ideal": Realism(), "xplanar_without_zones": Realism.xplanar(rotation_zones=False)}
    result = {"cycles": 3 if quick else 15, "runs": {}}
    for name, realism in realisms.items():
        result["runs"][name] = _docking_cycles(result["cycles"], realism, name)
    return result


def _docking_cycles(cycles: int, realism: Realism, label: str) -> dict:
    from itertools import permutations

    from magbot_rl.model.layout import TileLayout

    scene = SceneConfig(layout=TileLayout.grid(*DOCKING_LAYOUT), magbots=(MagBotConfig(STATION_POSE),),
                        docking_stations=(DockingStationConfig(STATION_POSE),), realism=realism)  # fmt: skip
    sim = Simulation(scene, seed=0)
    magbot, rest = sim.magbots[0], np.array(STATION_POSE)
    away = rest + np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.008])
    cradles = [tuple(xy) for xy in inverse_kinematics(rest, sim.scene.z_m, False)[:, :2].tolist()]
    orders = list(permutations(range(3)))  # which parking spot serves legs 1, 2, 3
    result = {"drop_offs": 0, "pick_ups": 0, "failures": [], "movers_on_legs": [], "pose_error_m": []}
    _track(sim, lambda t: rest, SETTLE_S)  # settled: xplanar's integral terms take a second or so
    _, measured = _track(sim, lambda t: away, SETTLE_S)  # the same move before any docking, for comparison
    result["pose_error_before_m"] = float(np.linalg.norm(measured[-1, :3] - away[:3]))
    _track(sim, lambda t: rest, SETTLE_S)
    for cycle in range(cycles):
        warnings_before = sim.warnings()  # counted since the reset: a cycle fails on its own warnings only
        try:
            sim.dock(0)
        except ValueError as error:
            result["failures"].append(f"cycle {cycle} drop-off: {error}")
            break
        legs = list(magbot.mover_indices)  # the mover on each leg now
        collided = False
        for leg in (2, 0, 1):
            (x, y), (px, py) = cradles[leg], PARKING_XY_M[leg]
            collided |= _drive(sim, legs[leg], [(x, LANE_Y_M), (px, LANE_Y_M), (px, py)])
        held = magbot.gripper_pose() - rest
        if not collided and np.abs(held[:3]).max() < 1e-3 and np.degrees(np.abs(held[3:6])).max() < 1.0:
            result["drop_offs"] += 1
        else:
            result["failures"].append(f"cycle {cycle} drop-off: moved {held.round(5).tolist()}, collided {collided}")
        order = orders[cycle % len(orders)]
        new = [legs[order[leg]] for leg in range(3)]  # parking spot order[leg] held leg order[leg]'s mover
        collided = False
        for leg in (2, 0, 1):
            (x, y), (px, _) = cradles[leg], PARKING_XY_M[order[leg]]
            collided |= _drive(sim, new[leg], [(px, LANE_Y_M), (x, LANE_Y_M), (x, y)])
        sim.step(25)
        try:
            sim.undock(0, tuple(new))
        except ValueError as error:
            result["failures"].append(f"cycle {cycle} pick-up: {error}")
            break
        _, measured = _track(sim, lambda t: away, SETTLE_S)
        reached = np.abs(measured[-1] - away)
        result["pose_error_m"].append(float(np.linalg.norm(reached[:3])))
        _track(sim, lambda t: rest, SETTLE_S)
        collided |= sim.warnings() != warnings_before
        if not collided and reached[:3].max() < CARRIED_M and reached[6] < CARRIED_FINGERS_M:
            result["pick_ups"] += 1
        else:
            result["failures"].append(f"cycle {cycle} pick-up: off by {reached.round(5).tolist()}, collided {collided}")
        result["movers_on_legs"].append([int(k) for k in new])
        _progress(f"docking {label} cycle {cycle}", {"movers_on_legs": new, "drop_offs": result["drop_offs"],
                                                     "pick_ups": result["pick_ups"]})  # fmt: skip
    result["drop_off_success"] = result["drop_offs"] / cycles
    result["pick_up_success"] = result["pick_ups"] / cycles
    return result


EXPERIMENTS = {
    "accuracy": accuracy, "docking": docking, "oscillation": oscillation, "payload": payload, "pick_place": pick_place,
}  # fmt: skip


def plot(name: str, result: dict, path: Path) -> None:
    """The experiment's figure as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if name == "oscillation":
        figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for key, run in result["runs"].items():
            top.plot(run["time_s"], run["y_mm"], label=key)
            bottom.plot(run["time_s"], run["alpha_torque_nm"], label=key)
        top.set_ylabel("gripper y - target (mm)")
        bottom.set_ylabel("mover 1 alpha torque (N m)")
        bottom.set_xlabel("time (s)")
        top.legend()
        top.set_title("Held still after a 1 mm sideways step (single-track unless named)")
    elif name == "accuracy":
        runs = result["runs"]
        figure, panels = plt.subplots(1, 2, figsize=(12, 4.5))
        for panel, mode in zip(panels, MODES):
            axes = [a for a in AXES if a in runs.get(f"ideal/{mode}", {})]
            x = np.arange(len(axes))
            paper = [(result["paper"][mode][a] or (np.nan,))[0] for a in axes]
            panel.bar(x - 0.27, paper, 0.27, label="paper (real robot)")
            for offset, realism in ((0.0, "ideal"), (0.27, "xplanar")):
                values = [runs[f"{realism}/{mode}"][a]["quasi_static"]["mean_abs"] for a in axes]
                panel.bar(x + offset, np.maximum(values, 1e-4), 0.27, label=f"sim {realism}, quasi-static")
            panel.set_xticks(x, axes)
            panel.set_yscale("log")
            panel.set_ylabel("mean abs error (mm or deg)")
            panel.set_title(f"{mode} mode")
            panel.legend(fontsize=8)
    else:
        figure, panel = plt.subplots(figsize=(8, 4.5))
        if name == "payload":
            for key, run in result["runs"].items():
                panel.plot(result["payloads_g"], run["pca_scores"], marker="o", label=key)
            panel.set_xlabel("payload (g)")
            panel.set_ylabel("first PCA score of the mean wrenches")
        elif name == "docking":
            labels = [f"{run} {kind}" for run in result["runs"] for kind in ("drop-offs", "pick-ups")]
            counts = [r[k] for r in result["runs"].values() for k in ("drop_offs", "pick_ups")]
            panel.bar(labels, counts)
            panel.axhline(result["cycles"], color="k", linestyle="--", label=f"{result['cycles']} tried")
            panel.set_ylabel("successful")
            panel.tick_params(axis="x", labelsize=7)
        else:
            names = list(result["runs"])
            times = [result["runs"][n]["time_per_success_s"] or 0.0 for n in names]
            panel.bar(names + ["paper (sim, flip)"], times + [result["paper_s"]["flip"]])
            panel.set_ylabel("simulated s per success (0: none)")
            panel.tick_params(axis="x", labelrotation=30, labelsize=7)
        panel.legend() if name in ("payload", "docking") else None
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m magbot_rl.experiments", description=__doc__.splitlines()[0])
    parser.add_argument("name", choices=sorted(EXPERIMENTS), help="which experiment")
    parser.add_argument("--quick", action="store_true", help="the short variant (the tests run it)")
    parser.add_argument("--out", type=Path, default=OUT_DIR, help=f"folder for NAME.json and NAME.png ({OUT_DIR})")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    result = EXPERIMENTS[args.name](args.quick)
    result["wall_s"] = round(time.perf_counter() - started, 1)
    stem = args.name + ("_quick" if args.quick else "")
    args.out.mkdir(parents=True, exist_ok=True)
    json_path = args.out / f"{stem}.json"
    json_path.write_text(json.dumps(result, indent=1, default=float) + "\n")
    plot(args.name, result, args.out / f"{stem}.png")
    print(f"wrote {json_path} and {stem}.png in {result['wall_s']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
