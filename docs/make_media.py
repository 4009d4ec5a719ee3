"""Render the README's pictures: ``python docs/make_media.py [--seed 0]`` writes ``docs/media/magbot.png`` (the
Gripper MagBot on its tiles, beside the PickPlace pedestals) and ``docs/media/pickplace.gif`` (the scripted expert
doing ``MagBot/PickPlace-v0``). Works without a display: importing magbot_rl chooses an offscreen MUJOCO_GL.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from magbot_rl.experts import expert_for  # before mujoco: importing magbot_rl chooses MUJOCO_GL, read on import

# isort: split
import gymnasium as gym
import mujoco
import numpy as np
from PIL import Image

MEDIA = Path(__file__).resolve().parent / "media"
ENV_ID = "envs:MagBot/PickPlace-v0"
PICTURE_SIZE = (800, 500)  # width, height in pixels
GIF_SIZE = (400, 300)
GIF_EVERY = 2  # render every 2nd 40 ms step: 12.5 frames a second
GIF_HOLD_S = 1.5  # the last frame stays this long before the loop restarts


def free_camera(lookat, distance_m: float, azimuth_deg: float, elevation_deg: float) -> mujoco.MjvCamera:
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = lookat
    camera.distance, camera.azimuth, camera.elevation = distance_m, azimuth_deg, elevation_deg
    return camera


def pedestal_midpoint(env) -> np.ndarray:
    """Halfway between the cube's start and its goal, just below the carrying height: what the GIF looks at."""
    sim = env.unwrapped.sim
    cube = sim.data.xpos[next(i for i in range(sim.model.nbody) if "cube" in sim.model.body(i).name)]
    return (cube + env.unwrapped.task.goal[:3]) / 2 - [0.0, 0.0, 0.01]


def picture(env, seed: int) -> Image.Image:
    """The MagBot, its three movers and tiles, and both pedestals, right after a reset."""
    env.reset(seed=seed)
    sim = env.unwrapped.sim
    renderer = mujoco.Renderer(sim.model, PICTURE_SIZE[1], PICTURE_SIZE[0])
    platform = sim.data.xpos[sim.model.body("magbot0/platform").id]
    lookat = (platform + pedestal_midpoint(env)) / 2 * [1.0, 1.0, 0.5]  # the MagBot's middle, lower: its movers
    renderer.update_scene(sim.data, camera=free_camera(lookat, 0.58, -135.0, -30.0))
    image = Image.fromarray(renderer.render())
    renderer.close()
    return image


def expert_frames(env, seed: int) -> list[Image.Image]:
    """Frames of one scripted PickPlace episode, from the reset to its end."""
    act = expert_for(env)
    observation, _ = env.reset(seed=seed)
    act.reset()
    sim = env.unwrapped.sim
    renderer = mujoco.Renderer(sim.model, GIF_SIZE[1], GIF_SIZE[0])
    camera = free_camera(pedestal_midpoint(env), 0.30, -100.0, -22.0)  # from beyond the pedestals, at the pads
    frames, step, done = [], 0, False
    while True:
        if step % GIF_EVERY == 0 or done:
            renderer.update_scene(sim.data, camera=camera)
            frames.append(Image.fromarray(renderer.render()))
        if done:
            break
        observation, _, terminated, truncated, info = env.step(act(observation))
        step, done = step + 1, terminated or truncated
    renderer.close()
    if not info["is_success"]:
        raise RuntimeError(f"the expert failed PickPlace with seed {seed}: pick another seed")
    return frames


def write_gif(frames: list[Image.Image], path: Path, frame_s: float) -> None:
    """One palette for all frames (taken from a few of them), so that colours do not flicker between frames."""
    sample = np.concatenate([np.asarray(f) for f in frames[:: max(1, len(frames) // 6)]], axis=0)
    palette = Image.fromarray(sample).quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    indexed = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    durations_ms = [round(1000 * frame_s)] * (len(indexed) - 1) + [round(1000 * GIF_HOLD_S)]
    indexed[0].save(path, save_all=True, append_images=indexed[1:], duration=durations_ms, loop=0, optimize=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0, help="seed of the PickPlace reset (default 0)")
    args = parser.parse_args(argv)
    MEDIA.mkdir(exist_ok=True)
    env = gym.make(ENV_ID)
    picture(env, args.seed).save(MEDIA / "magbot.png", optimize=True)
    frames = expert_frames(env, args.seed)
    write_gif(frames, MEDIA / "pickplace.gif", GIF_EVERY * env.unwrapped.control_period_s)
    env.close()
    for name in ("magbot.png", "pickplace.gif"):
        print(f"{MEDIA / name}: {(MEDIA / name).stat().st_size / 1e3:.0f} kB")


if __name__ == "__main__":
    main()
