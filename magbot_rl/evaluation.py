"""Evaluation of trained checkpoints and of the scripted experts (the logic behind ``eval.py``).

Metrics per run of N seeded episodes: success rate with a 95 % Wilson interval, return mean and std, episode
length, collisions per episode by kind, the mean simulated duration of a successful episode (the paper's time per
task), the throughput (successes per hour of all the simulated time, failed episodes included), and the gripper
tracking error (measured gripper point to its set-point, every step). Policies act deterministically (their mean
action) unless asked to sample, as training's own evaluations do.
"""

from __future__ import annotations

import functools
import json
import math
import os
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import yaml

from magbot_rl import persistence
from magbot_rl.config import ALGORITHMS, ConfigError, TrainConfig, config_from_dict
from magbot_rl.multiagent import PARALLEL_ENVS, SHARED_TASK_ENVS, is_parallel_env, make_parallel_env, stacked
from magbot_rl.tasks import COLLISION_KINDS, TASKS
from magbot_rl.training import ENVS_MODULE, read_run_config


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


@dataclass
class TeamEpisode:
    """One episode of a PettingZoo env, per agent: success, return, collisions by kind (its own, while it acted);
    and whether anything collided at all (also what no agent's own kinds name: the movers env's MagBot body)."""

    success: dict[str, bool]
    return_: dict[str, float]
    collisions: dict[str, dict[str, int]]
    length: int  # env steps until the last agent finished
    time_s: float  # simulated
    collided: bool = False


def run_agent_episodes(env, act, episodes: int, seed: int, frames: list | None = None, video_episodes: int = 0,
                       progress: bool = False) -> list[TeamEpisode]:  # fmt: skip
    """:func:`run_episodes` for a PettingZoo parallel env: ``act(observations) -> actions`` (dicts by agent, for
    the live agents), ``act.reset()`` (if it has one) at each start."""
    from tqdm import tqdm

    records = []
    for episode in tqdm(range(episodes), desc="episodes", unit="ep", disable=None if progress else True,
                        leave=False):  # fmt: skip
        observations, _ = env.reset(seed=seed + episode)
        if hasattr(act, "reset"):
            act.reset()
        agents = list(env.possible_agents)
        record = TeamEpisode(dict.fromkeys(agents, False), dict.fromkeys(agents, 0.0),
                             {a: dict.fromkeys(COLLISION_KINDS, 0) for a in agents}, 0, 0.0)  # fmt: skip
        recording = frames is not None and episode < video_episodes
        if recording:
            frames.append(env.render())
        while env.agents:
            observations, rewards, _, _, infos = env.step(act(observations))
            record.length += 1
            for agent, info in infos.items():
                record.return_[agent] += rewards[agent]
                record.success[agent] = bool(info["is_success"])
                for kind, count in info["collisions"].items():
                    record.collisions[agent][kind] += count
                team = info.get("team_collisions", info["collisions"])  # the movers env's agents share one MagBot
                record.collided |= any(info["collisions"].values()) or any(team.values())
            if recording:
                frames.append(env.render())
        record.time_s = record.length * env.unwrapped.sim.control_period_s
        records.append(record)
    return records


def summarize_agents(records: list[TeamEpisode], shared_task: bool) -> dict:
    """Metrics of PettingZoo episodes: each agent's success rate, the team's (every agent successful; also with no
    collision at all), returns per agent, collisions per episode by agent and kind, and the throughput: tasks done
    (products delivered, passages made) per hour of all the simulated time, failures included. ``shared_task``: the
    agents do one task together (a team success is one task), else each agent its own."""
    n = len(records)
    agents = list(records[0].success) if records else []
    team = [all(r.success.values()) for r in records]
    clean = [t and not r.collided for t, r in zip(team, records)]
    low, high = wilson_interval(sum(team), n)
    clean_low, clean_high = wilson_interval(sum(clean), n)
    total_s = float(sum(r.time_s for r in records))
    done = sum(team) if shared_task else sum(sum(r.success.values()) for r in records)
    team_times = [r.time_s for r, t in zip(records, team) if t]
    return {
        "episodes": n,
        "agents": agents,
        "team_success_rate": sum(team) / n if n else 0.0,
        "team_success_rate_95ci": [low, high],
        "team_success_without_collision_rate": sum(clean) / n if n else 0.0,
        "team_success_without_collision_rate_95ci": [clean_low, clean_high],
        "success_rate_by_agent": {a: float(np.mean([r.success[a] for r in records])) for a in agents},
        "return_mean_by_agent": {a: float(np.mean([r.return_[a] for r in records])) for a in agents},
        "collisions_per_episode_by_agent": {
            a: {k: float(np.mean([r.collisions[a][k] for r in records])) for k in COLLISION_KINDS} for a in agents
        },
        "episode_length_mean": float(np.mean([r.length for r in records])) if n else 0.0,
        "time_per_team_success_s": float(np.mean(team_times)) if team_times else None,
        "simulated_time_s": total_s,
        "tasks_per_hour": 3600.0 * done / total_s if total_s else 0.0,
    }


def format_agents_table(metrics: dict, title: str) -> str:
    m = metrics
    low, high = m["team_success_rate_95ci"]
    clean_low, clean_high = m["team_success_without_collision_rate_95ci"]
    rows = [
        ("team success", f"{m['team_success_rate']:.3f}  (95 % CI {low:.3f} to {high:.3f}; every agent successful)"),
        ("... and no collision", f"{m['team_success_without_collision_rate']:.3f}  "
                                 f"(95 % CI {clean_low:.3f} to {clean_high:.3f})"),
        ("episode length", f"{m['episode_length_mean']:.1f} steps"),
        ("time per team success", "n/a (no success)" if m["time_per_team_success_s"] is None else
         f"{m['time_per_team_success_s']:.2f} s simulated"),
        ("throughput", f"{m['tasks_per_hour']:.0f} tasks/h (products delivered or passages made, per hour of all "
                       f"{m['simulated_time_s']:.0f} s simulated, failures included)"),
    ]  # fmt: skip
    for agent in m["agents"]:
        collisions = ", ".join(f"{k} {v:.2f}" for k, v in m["collisions_per_episode_by_agent"][agent].items() if v)
        success, return_ = m["success_rate_by_agent"][agent], m["return_mean_by_agent"][agent]
        rows.append((agent, f"success {success:.3f}, return {return_:.2f}, collisions/episode: {collisions or 'none'}"))
    return "\n".join([title, *(f"  {name:24s} {value}" for name, value in rows)])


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
    """The model file of ``path`` and the run folder it belongs to (None for a loose file). A run folder gives its
    ``best/`` unit, else ``final/``, else its newest checkpoint; a unit folder gives its ``model.zip``. A unit is
    checked against its manifest (sizes, SHA-256) before it is used."""
    from magbot_rl.training import checkpoints

    path = Path(path)
    if path.is_dir():
        if (path / persistence.MANIFEST).is_file() or (path / persistence.MODEL_FILE).is_file():
            unit, run_dir = path, _run_folder_of(path)
        else:
            units = [path / "best", path / "final", *(unit for _, unit in reversed(checkpoints(path)))]
            unit = next((u for u in units if u.is_dir()), None)
            if unit is None:
                old = [name for name in ("best_model.zip", "final_model.zip") if (path / name).is_file()]
                if old:  # the layout before whole-or-ignored units
                    return path / old[0], path
                raise EvalError(f"{str(path)!r} holds no best/, final/ or checkpoints/<N>_steps/ (is it a run folder?)")
            run_dir = path
        try:
            persistence.read_manifest(unit)
        except persistence.BrokenCheckpointError as error:
            raise EvalError(f"{error}: that checkpoint is incomplete or damaged; name another one") from None
        return unit / persistence.MODEL_FILE, run_dir
    if not path.is_file():
        raise EvalError(f"checkpoint {str(path)!r} does not exist")
    if (path.parent / persistence.MANIFEST).is_file():  # a model inside a unit: checked as the unit is
        return find_checkpoint(path.parent)
    return path, _run_folder_of(path.parent)


def _run_folder_of(folder: Path) -> Path | None:
    """The run folder (with config.yaml) that ``folder`` is, or lies in (a unit, or a checkpoint unit)."""
    for candidate in (folder, folder.parent, folder.parent.parent):
        if (candidate / "config.yaml").is_file():
            return candidate
    return None


def _normalisation_file(model_file: Path, trust_pickle: bool) -> Path:
    """The normalisation statistics saved beside a model: ``vecnormalize.npz``; an older run's pickle
    (``best_vecnormalize.pkl`` or ``vecnormalize.pkl``) only with ``trust_pickle``."""
    plain = model_file.with_name(persistence.NORMALISATION_FILE)
    if plain.is_file():
        return plain
    name = model_file.name  # the older layout's names: best_model.zip, final_model.zip, model_<N>_steps.zip
    pickled = model_file.with_name(
        "best_vecnormalize.pkl" if name == "best_model.zip" else
        name.replace("model_", "vecnormalize_").replace(".zip", ".pkl") if name.startswith("model_") else
        "vecnormalize.pkl"
    )  # fmt: skip
    if pickled.is_file():
        if not trust_pickle:
            raise EvalError(f"the normalisation statistics {str(pickled)!r} are a pickle (an older run's format), "
                            f"which can run code when read: pass --trust-pickle only for a file you trust")  # fmt: skip
        return pickled
    raise EvalError(f"the run normalised its observations, but {str(plain)!r} (their statistics) is missing")


def load_policy(model_file: Path, env: gym.Env, deterministic: bool, config: TrainConfig | None = None,
                trust_pickle: bool = False):  # fmt: skip
    """``act(observation) -> action`` of a model file (see :func:`find_checkpoint`), loaded without unpickling: its
    pickled entries are rebuilt from ``config`` (the run's; None for a loose file: every algorithm is tried) and the
    env's spaces. Raises :class:`EvalError` if the file is unreadable, needs unpickling (unless ``trust_pickle``)
    or was trained on other spaces than ``env``'s."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from magbot_rl.training import policy_kwargs

    if not zipfile.is_zipfile(model_file):
        raise EvalError(f"checkpoint {str(model_file)!r} is not a Stable-Baselines3 model (not a zip file)")
    try:
        mismatches = persistence.space_mismatches(model_file, env.observation_space, env.action_space)
    except (KeyError, ValueError, zipfile.BadZipFile) as error:
        raise EvalError(f"checkpoint {str(model_file)!r} is not a Stable-Baselines3 model ({error})") from None
    if mismatches:
        raise EvalError(f"checkpoint {str(model_file)!r} was trained with {'; '.join(mismatches)}: evaluate it on the "
                        f"env (and kwargs) it was trained on")  # fmt: skip
    names = [config.algorithm.name] if config else list(ALGORITHMS)
    # Acting needs no replay buffer: load without it (a HER buffer would also need the env).
    no_buffer = {"replay_buffer_kwargs": {}, "buffer_size": 1}
    model, errors = None, []
    for name in names:
        rebuilt = persistence.rebuilt_entries(
            name, env.observation_space, env.action_space, config.algorithm.policy if config else None,
            policy_kwargs(config) if config else None, config.algorithm.kwargs if config else {},
        )  # fmt: skip
        try:
            model = persistence.load_model(model_file, name, rebuilt, trust_pickle=trust_pickle, extra=no_buffer)
            break
        except persistence.UnsafeFileError as error:
            raise EvalError(str(error)) from None
        except Exception as error:  # noqa: BLE001  (SB3 raises many kinds for a file of another class)
            errors.append(f"{name}: {type(error).__name__}: {error}")
    if model is None:
        raise EvalError(f"checkpoint {str(model_file)!r} could not be loaded ({'; '.join(errors)[:500]})")
    normalise = None
    if config is not None and config.env.normalize_observation:
        statistics = _normalisation_file(model_file, trust_pickle)
        try:
            if statistics.suffix == ".pkl":  # trusted by the user
                normalise = VecNormalize.load(str(statistics), DummyVecEnv([lambda: env]))
                normalise.training = False
            else:
                normalise = persistence.load_normalisation(statistics, DummyVecEnv([lambda: env]))
        except persistence.BrokenCheckpointError as error:
            raise EvalError(str(error)) from None

    def act(observation):
        if normalise is not None:
            observation = normalise.normalize_obs(observation)
        return model.predict(observation, deterministic=deterministic)[0]

    return act


# ---------------------------------------------------------------------- plots
def plot_run(run_dir: Path, path: Path) -> None:
    """Learning curves of a run: training and evaluation return, and success rate, against env steps (agent steps
    for a PettingZoo env, whose returns and successes are then per agent)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    demos_file = run_dir / "demos.json"
    dagger = json.loads(demos_file.read_text()).get("dagger", []) if demos_file.is_file() else []
    fig, axes = plt.subplots(1, 3 if dagger else 2, figsize=(16 if dagger else 11, 4))
    ax_return, ax_success = axes[:2]
    if dagger:  # the policy's success in each DAgger round, before that round's cloning
        rounds = np.arange(1, len(dagger) + 1)
        axes[2].plot(rounds, [r["successes"] / r["episodes"] for r in dagger], "o-", label="policy, DAgger round")
        axes[2].set_xlabel(f"DAgger round ({dagger[0]['episodes']} episodes each)")
        axes[2].set_ylabel("success rate")
        axes[2].set_ylim(-0.02, 1.02)
        axes[2].grid(alpha=0.3)
        axes[2].legend()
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
    agents = is_parallel_env(str(read_run_config(run_dir).get("env", {}).get("id", "")))
    for ax, label in ((ax_return, "episode return"), (ax_success, "success rate")):
        ax.set_xlabel("agent steps (each agent's return and success)" if agents else "environment steps")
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
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="also read pickled parts of a checkpoint (older runs' vecnormalize.pkl, unknown entries of an SB3 zip); "
        "unpickling can run any code: only for files you trust",
    )
    args = parser.parse_args(argv)
    try:
        metrics = evaluate_from_args(args)
    except (EvalError, ConfigError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0 if metrics is not None else 1


def _check_outputs(args) -> dict[str, Path]:
    """The output files asked for, each checked (its folder made) before any episode runs."""
    outputs = {}
    for option, suffixes in (("json", ()), ("video", (".mp4", ".gif", ".webm")), ("plot", (".png", ".pdf", ".svg"))):
        value = getattr(args, option)
        if not value:
            continue
        path = Path(value)
        if suffixes and path.suffix.lower() not in suffixes:
            raise EvalError(f"--{option} {value!r}: expected a file ending in {' or '.join(suffixes)}")
        if path.is_dir():
            raise EvalError(f"--{option} {value!r} is a folder; give a file name")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise EvalError(f"--{option} {value!r}: cannot create its folder ({error.strerror or error})") from None
        if not os.access(path.parent, os.W_OK):
            raise EvalError(f"--{option} {value!r}: its folder is not writable")
        outputs[option] = path
    return outputs


def evaluate_from_args(args) -> dict:
    from magbot_rl.experts import expert_for

    if args.episodes < 1:
        raise EvalError(f"--episodes must be at least 1, got {args.episodes}")
    env_kwargs = yaml.safe_load(args.env_kwargs) if args.env_kwargs else {}
    if not isinstance(env_kwargs, dict):
        raise EvalError(f"--env-kwargs must be a YAML mapping such as '{{flip: true}}', got {args.env_kwargs!r}")
    outputs = _check_outputs(args)
    config, checkpoint, run_dir = None, None, None
    if args.policy == "scripted":
        if args.env is None:
            raise EvalError(
                "--policy scripted needs --env, one of " + str([t.name for t in TASKS] + list(PARALLEL_ENVS))
            )
        env_id = args.env
    else:
        if args.checkpoint is None:
            raise EvalError("give a run folder or checkpoint to evaluate, or --policy scripted --env ID")
        from magbot_rl import rllib

        if rllib.run_folder_of(Path(args.checkpoint)) is not None:  # trained with engine: rllib
            return rllib.evaluate_run(args, env_kwargs, outputs)
        checkpoint, run_dir = find_checkpoint(Path(args.checkpoint))
        if run_dir is not None:
            config = config_from_dict(read_run_config(run_dir))
            env_id = args.env or config.env.id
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
    if is_parallel_env(env_id):
        return _evaluate_agents(args, env_id, env_kwargs, config, checkpoint, run_dir, outputs)
    env = gym.make(f"{ENVS_MODULE}:{env_id}", render_mode="rgb_array" if args.video else None, **env_kwargs)
    try:
        if args.policy == "scripted":
            act = expert_for(env)
        else:
            act = load_policy(checkpoint, env, not args.stochastic, config, args.trust_pickle)
        return _run_and_report(args, env, act, (run_episodes, summarize, format_table), env_id, env_kwargs, outputs,
                               run_dir)  # fmt: skip
    finally:
        env.close()


def _run_and_report(args, env, act, kind, env_id: str, env_kwargs: dict, outputs: dict, run_dir) -> dict:
    """Run ``args.episodes`` episodes with ``act``, print and write what ``args`` ask for; ``kind``: the episode
    runner, summary and table of the env's kind (Gymnasium or PettingZoo). Returns the metrics."""
    run, summarise, table = kind
    frames: list | None = [] if args.video else None
    if args.stochastic:  # the sampled actions follow --seed, as the episodes do (Ray and RLlib draw from torch too)
        import torch

        torch.manual_seed(args.seed)
    records = run(env, act, args.episodes, args.seed, frames, args.video_episodes, progress=True)
    metrics = summarise(records)
    source = "scripted expert" if args.policy == "scripted" else str(args.checkpoint)
    mode = "" if args.policy == "scripted" else ", stochastic" if args.stochastic else ", deterministic"
    print(table(metrics, f"{env_id} {env_kwargs or ''} | {source} | {args.episodes} episodes from seed {args.seed}"
                         f"{mode}"))  # fmt: skip
    if outputs.get("json"):
        report = {"env_id": env_id, "env_kwargs": env_kwargs, "policy": source, "seed": args.seed,
                  "deterministic": not args.stochastic, **metrics}  # fmt: skip
        persistence.write_atomic(outputs["json"], json.dumps(report, indent=2).encode())
        print(f"metrics: {args.json}")
    if args.video:
        write_video(frames, Path(args.video), env.metadata["render_fps"])
        print(f"video: {args.video} ({len(frames)} frames)")
    if args.plot:
        plot_run(run_dir, Path(args.plot))
        print(f"plot: {args.plot}")
    return metrics


class _AgentSpaces(gym.Env):
    """A stand-in with the spaces of the agents a policy acts for, to load the policy of a PettingZoo run."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space, self.action_space = observation_space, action_space


def parallel_expert_for(env):
    """The scripted expert of a PettingZoo env: ``expert(observations) -> actions`` of the live agents."""
    from magbot_rl.experts import MoverTeamExpert
    from magbot_rl.fleet_experts import fleet_expert_for

    return {"magbot_movers_v0": MoverTeamExpert, "magbot_fleet_v0": fleet_expert_for}[env.metadata["name"]](env)


def shared_policy(env, policy):
    """``act(observations) -> actions`` of the agents acting in ``env``, one ``policy`` (a batch of observations
    ``(n, obs)`` -> actions ``(n, act)``) for all of them. The agents are ``env.agents``: an agent gets an
    observation on the step it finishes, and then must get no action."""

    def act(observations):
        live = list(env.agents)
        return dict(zip(live, policy(stacked(observations, live))))

    return act


def _evaluate_agents(args, env_id: str, env_kwargs: dict, config, checkpoint, run_dir, outputs) -> dict:
    """:func:`evaluate_from_args` for a PettingZoo env: one policy (or the expert) acts for every agent."""
    env = make_parallel_env(env_id, {**env_kwargs, "render_mode": "rgb_array" if args.video else None})
    try:
        if args.policy == "scripted":
            act = parallel_expert_for(env)
        else:
            first = env.possible_agents[0]
            spaces = _AgentSpaces(env.observation_space(first), env.action_space(first))
            act = shared_policy(env, load_policy(checkpoint, spaces, not args.stochastic, config, args.trust_pickle))

        summarise = functools.partial(summarize_agents, shared_task=env_id in SHARED_TASK_ENVS)
        kind = (run_agent_episodes, summarise, format_agents_table)
        return _run_and_report(args, env, act, kind, env_id, env_kwargs, outputs, run_dir)
    finally:
        env.close()
