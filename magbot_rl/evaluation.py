"""Evaluation of trained checkpoints and of the scripted experts (the logic behind ``eval.py``).

Metrics per run of N seeded episodes: success rate with a 95 % Wilson interval, return mean and std, episode
length, collisions per episode by kind, the mean simulated duration of a successful episode (the paper's time per
task), the throughput (successes per hour of all the simulated time, failed episodes included), and the gripper
tracking error (measured gripper point to its set-point, every step). Policies act deterministically (their mean
action) unless asked to sample, as training's own evaluations do.
"""

from __future__ import annotations

import json
import math
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import yaml

from magbot_rl.config import ALGORITHMS, ConfigError, algorithm_class, config_from_dict
from magbot_rl.tasks import COLLISION_KINDS, TASKS
from magbot_rl.training import ENVS_MODULE


class EvalError(ValueError):
    """A checkpoint that is missing, unreadable or made for another environment."""


@dataclass
class Episode:
    success: bool
    return_: float
    length: int
    collisions: dict[str, int]
    time_s: float  # simulated
    tracking_error_m: list[float] = field(default_factory=list)  # per step


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % (z = 1.96) Wilson score interval of a success rate."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def run_episodes(env: gym.Env, act, episodes: int, seed: int, frames: list | None = None,
                 video_episodes: int = 0, progress: bool = False) -> list[Episode]:  # fmt: skip
    """Run ``episodes`` episodes seeded ``seed, seed + 1, ...``; ``act(observation) -> action``, with
    ``act.reset()`` (if it has one) called at each start. Frames of the first ``video_episodes`` go to ``frames``;
    ``progress`` shows a progress bar where stderr is a terminal."""
    from tqdm import tqdm

    sim = env.unwrapped.sim
    records = []
    for episode in tqdm(range(episodes), desc="episodes", unit="ep", disable=None if progress else True,
                        leave=False):  # fmt: skip
        observation, _ = env.reset(seed=seed + episode)
        if hasattr(act, "reset"):
            act.reset()
        record = Episode(False, 0.0, 0, dict.fromkeys(COLLISION_KINDS, 0), 0.0)
        recording = frames is not None and episode < video_episodes
        if recording:
            frames.append(env.render())
        done = False
        while not done:
            observation, reward, terminated, truncated, info = env.step(act(observation))
            done = terminated or truncated
            record.return_ += reward
            record.length += 1
            for kind, count in info["collisions"].items():
                record.collisions[kind] += count
            magbot = sim.magbots[0]
            record.tracking_error_m.append(
                float(np.linalg.norm(magbot.gripper_pose()[:3] - magbot.gripper_setpoint()[:3]))
            )
            if recording:
                frames.append(env.render())
        record.success, record.time_s = bool(info["is_success"]), record.length * sim.control_period_s
        records.append(record)
    return records


def summarize(records: list[Episode]) -> dict:
    """The metrics of a list of episodes (plain floats, ready for JSON)."""
    n = len(records)
    successes = [r for r in records if r.success]
    returns = np.array([r.return_ for r in records])
    lengths = np.array([r.length for r in records])
    tracking = np.concatenate([r.tracking_error_m for r in records]) if n else np.zeros(1)
    low, high = wilson_interval(len(successes), n)
    time_s = float(np.mean([r.time_s for r in successes])) if successes else None
    total_s = float(sum(r.time_s for r in records))
    return {
        "episodes": n,
        "success_rate": len(successes) / n if n else 0.0,
        "success_rate_95ci": [low, high],
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "episode_length_mean": float(lengths.mean()),
        "episode_length_std": float(lengths.std()),
        "collisions_per_episode": {k: float(np.mean([r.collisions[k] for r in records])) for k in COLLISION_KINDS},
        "time_per_success_s": time_s,  # mean simulated duration of the successful episodes
        "simulated_time_s": total_s,  # of all episodes
        "products_per_hour": 3600.0 * len(successes) / total_s if total_s else 0.0,  # failures' time included
        "tracking_error_mean_mm": float(tracking.mean() * 1e3),
        "tracking_error_max_mm": float(tracking.max() * 1e3),
    }


def format_table(metrics: dict, title: str) -> str:
    m = metrics
    low, high = m["success_rate_95ci"]
    rows = [
        ("success rate", f"{m['success_rate']:.3f}  (95 % CI {low:.3f} to {high:.3f})"),
        ("return", f"{m['return_mean']:.3f} +- {m['return_std']:.3f}"),
        ("episode length", f"{m['episode_length_mean']:.1f} +- {m['episode_length_std']:.1f} steps"),
        ("collisions / episode", ", ".join(f"{k} {v:.2f}" for k, v in m["collisions_per_episode"].items())),
        ("time per success", "n/a (no success)" if m["time_per_success_s"] is None else
         f"{m['time_per_success_s']:.2f} s simulated (mean of the successful episodes)"),
        ("throughput", f"{m['products_per_hour']:.0f} products/h (successes per hour of all "
                       f"{m['simulated_time_s']:.0f} s simulated, failures included)"),
        ("gripper tracking error",
         f"mean {m['tracking_error_mean_mm']:.2f} mm, max {m['tracking_error_max_mm']:.2f} mm"),
    ]  # fmt: skip
    return "\n".join([title, *(f"  {name:24s} {value}" for name, value in rows)])


# ---------------------------------------------------------------------- loading checkpoints
def find_checkpoint(path: Path) -> tuple[Path, Path | None]:
    """The checkpoint file of ``path`` (a run folder: best_model.zip, else final_model.zip, else the newest
    checkpoint) and the run folder it belongs to (None for a loose file)."""
    from magbot_rl.training import checkpoints

    path = Path(path)
    if path.is_dir():
        for name in ("best_model.zip", "final_model.zip"):
            if (path / name).is_file():
                return path / name, path
        found = checkpoints(path)
        if found:
            return found[-1][1], path
        raise EvalError(f"{str(path)!r} holds no best_model.zip, final_model.zip or checkpoints/model_<N>_steps.zip")
    if not path.is_file():
        raise EvalError(f"checkpoint {str(path)!r} does not exist")
    for folder in (path.parent, path.parent.parent):
        if (folder / "config.yaml").is_file():
            return path, folder
    return path, None


def _normalisation_file(checkpoint: Path) -> Path:
    """Where the normalisation statistics saved with a checkpoint lie (see :mod:`magbot_rl.training`)."""
    from magbot_rl.training import CHECKPOINT_PATTERN

    match = CHECKPOINT_PATTERN.search(checkpoint.name)
    if match:
        return checkpoint.with_name(f"vecnormalize_{match.group(1)}_steps.pkl")
    return checkpoint.with_name("best_vecnormalize.pkl" if checkpoint.name == "best_model.zip" else "vecnormalize.pkl")


def load_policy(checkpoint: Path, env: gym.Env, deterministic: bool, algorithm: str | None = None,
                normalised: bool = False):  # fmt: skip
    """``act(observation) -> action`` of a checkpoint file (see :func:`find_checkpoint`), with its normalisation
    (``normalised``: the run used it); raises :class:`EvalError` if the file is unreadable or was trained on other
    spaces than ``env``'s."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    if not zipfile.is_zipfile(checkpoint):
        raise EvalError(f"checkpoint {str(checkpoint)!r} is not a Stable-Baselines3 model (not a zip file)")
    names = [algorithm] if algorithm else list(ALGORITHMS)
    model, errors = None, []
    for name in names:
        try:
            # Acting needs no replay buffer: load without it (a HER buffer would also need the env).
            no_buffer = {"replay_buffer_class": None, "replay_buffer_kwargs": {}, "buffer_size": 1}
            model = algorithm_class(name).load(checkpoint, device="cpu", custom_objects=no_buffer)
            break
        except Exception as error:  # noqa: BLE001  (SB3 raises many kinds for a file of another class)
            errors.append(f"{name}: {type(error).__name__}: {error}")
    if model is None:
        raise EvalError(f"checkpoint {str(checkpoint)!r} could not be loaded ({'; '.join(errors)[:500]})")
    for what, trained, here in (("observation", model.observation_space, env.observation_space),
                                ("action", model.action_space, env.action_space)):  # fmt: skip
        if trained != here:
            raise EvalError(
                f"checkpoint {str(checkpoint)!r} was trained with {what} space {trained}, but the environment has "
                f"{here}: evaluate it on the env (and kwargs) it was trained on"
            )
    statistics = _normalisation_file(checkpoint)
    normalise = None
    if normalised and not statistics.is_file():
        raise EvalError(f"the run normalised its observations, but {str(statistics)!r} (their statistics) is missing")
    if normalised:
        normalise = VecNormalize.load(str(statistics), DummyVecEnv([lambda: env]))
        normalise.training = False

    def act(observation):
        if normalise is not None:
            observation = normalise.normalize_obs(observation)
        return model.predict(observation, deterministic=deterministic)[0]

    return act


# ---------------------------------------------------------------------- plots
def plot_run(run_dir: Path, path: Path) -> None:
    """Learning curves of a run: training and evaluation return, and success rate, against env steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    fig, (ax_return, ax_success) = plt.subplots(1, 2, figsize=(11, 4))
    monitor = _training_episodes(run_dir / "monitor")
    if len(monitor):
        window = max(1, len(monitor) // 20)
        ax_return.plot(monitor["steps"], monitor["r"].rolling(window, min_periods=1).mean(),
                       label=f"training (mean of {window} episodes)")  # fmt: skip
        if "is_success" in monitor:
            success = monitor["is_success"].astype(float).rolling(window, min_periods=1).mean()
            ax_success.plot(monitor["steps"], success, label="training")
    evaluations = run_dir / "eval" / "evaluations.npz"
    if evaluations.is_file():
        data = np.load(evaluations)
        results = np.asarray(data["results"])
        ax_return.errorbar(data["timesteps"], results.mean(axis=1), results.std(axis=1), label="evaluation", capsize=2)
        if "successes" in data:
            ax_success.plot(data["timesteps"], np.asarray(data["successes"]).mean(axis=1), "o-", label="evaluation")
    for ax, label in ((ax_return, "episode return"), (ax_success, "success rate")):
        ax.set_xlabel("environment steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend()
    ax_success.set_ylim(-0.02, 1.02)
    config = yaml.safe_load((run_dir / "config.yaml").read_text()) if (run_dir / "config.yaml").is_file() else {}
    fig.suptitle(f"{config.get('name', run_dir.name)}: {config.get('env', {}).get('id', '')} "
                 f"({config.get('algorithm', {}).get('name', '')})")  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _training_episodes(folder: Path):
    """Training episodes of all monitor files in order, with the env step they ended at (``steps``)."""
    import pandas

    files = sorted(Path(folder).glob("*.monitor.csv"))
    frames = []
    for path in files:
        frame = pandas.read_csv(path, comment="#")
        # Episodes end at this env's cumulative length; the envs step in lockstep, so times their number.
        frame["steps"] = frame["l"].cumsum() * len(files)
        frames.append(frame)
    return pandas.concat(frames).sort_values("steps") if frames else pandas.DataFrame()


def write_video(frames: list[np.ndarray], path: Path, fps: int) -> None:
    from moviepy import ImageSequenceClip

    ImageSequenceClip(frames, fps=fps).write_videofile(str(path), codec="libx264", audio=False, logger=None)


# ---------------------------------------------------------------------- command line
def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="Evaluate a checkpoint (or the scripted expert) on a MagBot env.")
    parser.add_argument("checkpoint", nargs="?", help="a run folder or a model .zip")
    parser.add_argument("--policy", choices=("checkpoint", "scripted"), default="checkpoint")
    parser.add_argument("--env", help="env id (default: the run's); needed for --policy scripted")
    parser.add_argument("--env-kwargs", default=None, help="env options as a YAML mapping, e.g. '{flip: true}'")
    parser.add_argument("--episodes", type=int, default=100)
    sampling = parser.add_mutually_exclusive_group()
    sampling.add_argument(
        "--deterministic",
        dest="stochastic",
        action="store_false",
        help="act with the policy's mean action (the default, as training's evaluations do)",
    )
    sampling.add_argument("--stochastic", dest="stochastic", action="store_true",
                          help="sample the policy's actions instead")  # fmt: skip
    parser.set_defaults(stochastic=False)
    parser.add_argument("--seed", type=int, default=1_000_000, help="first episode seed (then +1 per episode)")
    parser.add_argument("--video", help="record episodes offscreen to this .mp4")
    parser.add_argument("--video-episodes", type=int, default=2, help="episodes recorded with --video")
    parser.add_argument("--json", help="write the metrics to this file")
    parser.add_argument("--plot", help="draw the run's learning curves to this .png")
    args = parser.parse_args(argv)
    try:
        metrics = evaluate_from_args(args)
    except (EvalError, ConfigError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0 if metrics is not None else 1


def evaluate_from_args(args) -> dict:
    from magbot_rl.experts import expert_for

    if args.episodes < 1:
        raise EvalError(f"--episodes must be at least 1, got {args.episodes}")
    env_kwargs = yaml.safe_load(args.env_kwargs) if args.env_kwargs else {}
    if not isinstance(env_kwargs, dict):
        raise EvalError(f"--env-kwargs must be a YAML mapping such as '{{flip: true}}', got {args.env_kwargs!r}")
    algorithm, normalised, checkpoint, run_dir = None, False, None, None
    if args.policy == "scripted":
        if args.env is None:
            raise EvalError("--policy scripted needs --env, one of " + str([t.name for t in TASKS]))
        env_id = args.env
    else:
        if args.checkpoint is None:
            raise EvalError("give a run folder or checkpoint to evaluate, or --policy scripted --env ID")
        checkpoint, run_dir = find_checkpoint(Path(args.checkpoint))
        if run_dir is not None:
            config = config_from_dict(yaml.safe_load((run_dir / "config.yaml").read_text()))
            env_id, algorithm = args.env or config.env.id, config.algorithm.name
            normalised = config.env.normalize_observation
            env_kwargs = {**config.env.kwargs, **env_kwargs}
        elif args.env is None:
            raise EvalError(f"{args.checkpoint!r} is not inside a run folder (no config.yaml): pass --env ID")
        else:
            env_id = args.env
    if args.stochastic and args.policy == "scripted":
        raise EvalError("--stochastic samples a trained policy's actions; the scripted expert has none to sample")
    env_kwargs.pop("render_mode", None)  # eval.py renders when --video asks for it
    if args.plot and run_dir is None:
        raise EvalError("--plot draws a training run's curves: give a run folder or a checkpoint inside one")
    config_from_dict({"env": {"id": env_id, "kwargs": env_kwargs}})  # the same checks as train.py's
    env = gym.make(f"{ENVS_MODULE}:{env_id}", render_mode="rgb_array" if args.video else None, **env_kwargs)
    try:
        if args.policy == "scripted":
            act, source = expert_for(env), "scripted expert"
        else:
            act = load_policy(checkpoint, env, not args.stochastic, algorithm, normalised)
            source = str(args.checkpoint)
        frames: list | None = [] if args.video else None
        records = run_episodes(env, act, args.episodes, args.seed, frames, args.video_episodes, progress=True)
        metrics = summarize(records)
        mode = "" if args.policy == "scripted" else ", stochastic" if args.stochastic else ", deterministic"
        title = f"{env_id} {env_kwargs or ''} | {source} | {args.episodes} episodes from seed {args.seed}{mode}"
        print(format_table(metrics, title))
        if args.json:
            report = {"env_id": env_id, "env_kwargs": env_kwargs, "policy": source, "seed": args.seed,
                      "deterministic": not args.stochastic, **metrics}  # fmt: skip
            Path(args.json).write_text(json.dumps(report, indent=2))
            print(f"metrics: {args.json}")
        if args.video:
            write_video(frames, Path(args.video), env.metadata["render_fps"])
            print(f"video: {args.video} ({len(frames)} frames)")
        if args.plot:
            plot_run(run_dir, Path(args.plot))
            print(f"plot: {args.plot}")
    finally:
        env.close()
    return metrics
