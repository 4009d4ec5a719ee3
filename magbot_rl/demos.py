"""Expert demonstrations: recorded from the scripted experts as Minari datasets, read back as arrays, and used by
``train.py`` (the config's ``demos:``) to pre-fill an off-policy replay buffer and to pre-train the policy by
behaviour cloning.

A dataset holds, per step, what the env really produced: the observation, the action it was given (the expert's,
plus Gaussian noise where ``noise_std`` asks, to visit states off the expert's path), the reward, the episode flags,
and in ``infos`` the expert's own action (the behaviour-cloning label), ``released``, ``is_success`` and the
``reward_<term>`` values (what HER's ``compute_reward`` reads). Command line::

    python -m magbot_rl.demos record --env MagBot/PickPlace-v0 --episodes 200 --out demos/pickplace-expert-v0
    python -m magbot_rl.demos show demos/pickplace-expert-v0
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

EVAL_SEED = 1_000_000  # eval.py's first episode seed: demonstrations stay below it
DAGGER_SEED = 500_000  # DAgger's episodes: seeds from here plus the run's seed, below EVAL_SEED (checked by config)
INFO_FLAGS = ("released", "is_success")


class DemoError(ValueError):
    """A dataset that is missing, malformed, or recorded on another env than the one it is used with."""


@dataclass(frozen=True)
class Demos:
    """Transitions of whole episodes, in order. ``N`` transitions, observations ``(N, ...)`` (a dict of them for
    goal-conditioned envs), ``actions`` the executed ones and ``labels`` the expert's, both ``(N, A)``."""

    observations: np.ndarray | dict[str, np.ndarray]
    next_observations: np.ndarray | dict[str, np.ndarray]
    actions: np.ndarray
    labels: np.ndarray
    rewards: np.ndarray  # (N,)
    terminated: np.ndarray  # (N,) bool
    truncated: np.ndarray  # (N,) bool
    infos: list[dict]  # (N) the step infos HER needs: released, is_success, reward_<term>
    episodes: int
    successes: int

    def __len__(self) -> int:
        return len(self.actions)


# ---------------------------------------------------------------------------------------------- recording
def _dataset_location(out: str | Path) -> tuple[Path, str]:
    """Minari's (datasets root, dataset id) for a dataset folder ``.../<name>-v<N>``."""
    from minari.dataset.minari_dataset import parse_dataset_id

    out = Path(out)
    try:
        parse_dataset_id(out.name)
    except (ValueError, TypeError):  # Minari 0.5 raises TypeError for a name without a version
        raise DemoError(f"dataset folder {str(out)!r}: its name must be <name>-v<version>, e.g. "
                        f"pickplace-expert-v0 (Minari's dataset id)") from None  # fmt: skip
    if out.exists():
        raise DemoError(f"dataset folder {str(out)!r} exists already; a dataset is never overwritten: remove it or "
                        f"give another name")  # fmt: skip
    return out.parent.resolve(), out.name


@contextlib.contextmanager
def _minari_root(root: Path):
    """Minari finds its datasets under $MINARI_DATASETS_PATH: point it at ``root`` for the duration."""
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if before is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def _step_data_callback(reward_keys: tuple[str, ...], action_size: int):
    """Minari's step-data callback keeping a fixed set of infos (Minari wants the same keys every step; reset's
    info has none of them, so they are zero there) and the expert's action, read from the ``_Label`` wrapper."""
    from minari.data_collector.callbacks import StepDataCallback

    class DemoStep(StepDataCallback):
        def __call__(self, env, obs, info, action=None, **rest):
            data = super().__call__(env, obs=obs, info=info, action=action, **rest)
            stepped = action is not None
            label = env.get_wrapper_attr("expert_action") if stepped else np.zeros(action_size)
            data["info"] = {
                "expert_action": np.asarray(label, dtype=np.float32),
                **{k: np.bool_(info[k] if stepped else False) for k in INFO_FLAGS},
                **{k: np.float64(info[k] if stepped else 0.0) for k in reward_keys},
            }
            return data

    return DemoStep


def record(env_id: str, out: str | Path, episodes: int, seed: int = 0, env_kwargs: dict | None = None,
           noise_std: float = 0.0, progress: bool = True) -> dict:  # fmt: skip
    """Run the env's scripted expert for ``episodes`` episodes (seeds ``seed``, ``seed + 1``, ...) and write them as
    a Minari dataset at ``out``; ``noise_std`` (the standard deviation as a share of half the action range: on
    [-1, 1], the std itself) perturbs the executed action, never the label. Returns a summary: episodes, steps,
    successes."""
    from minari import DataCollector

    from magbot_rl.experts import expert_for
    from magbot_rl.training import make_env

    if episodes < 1:
        raise DemoError(f"episodes must be at least 1, got {episodes}")
    if not np.isfinite(noise_std) or noise_std < 0:
        raise DemoError(f"noise_std must be a finite number >= 0, got {noise_std}")
    if seed < 0 or seed + episodes > EVAL_SEED:
        raise DemoError(f"seeds {seed} to {seed + episodes - 1}: demonstrations must use seeds from 0 to "
                        f"{EVAL_SEED - 1}; eval.py evaluates on {EVAL_SEED} and up")  # fmt: skip
    root, dataset_id = _dataset_location(out)
    env = make_env(env_id, dict(env_kwargs or {}))
    if not isinstance(env.action_space, gym.spaces.Box):
        raise DemoError(f"{env_id}: demonstrations need a Box action space, got {env.action_space}")
    expert = expert_for(env)
    env.reset(seed=seed)
    expert.reset()
    reward_keys = tuple(sorted(k for k in env.step(expert(None))[-1] if k.startswith("reward_")))  # fixed per env
    labelled = _Label(env)
    low, high = env.action_space.low, env.action_space.high
    rng = np.random.default_rng(seed)
    successes, steps = 0, 0
    with _minari_root(root):
        collector = DataCollector(labelled, step_data_callback=_step_data_callback(reward_keys, low.size),
                                  record_infos=True, data_format="hdf5")  # fmt: skip
        bar = _progress(episodes, progress, f"recording {env_id}")
        for index in range(episodes):
            observation, _ = collector.reset(seed=seed + index)
            expert.reset()
            done = False
            while not done:
                label = np.asarray(expert(observation), dtype=np.float32)
                labelled.expert_action = label
                action = label
                if noise_std:
                    action = np.clip(label + rng.normal(0.0, noise_std * (high - low) / 2), low, high)
                observation, _, terminated, truncated, info = collector.step(action.astype(np.float32))
                done, steps = terminated or truncated, steps + 1
            successes += bool(info["is_success"])
            bar.update(1)
        bar.close()
        with warnings.catch_warnings():  # Minari's reminders of metadata a local dataset has no use for
            warnings.filterwarnings("ignore", message=".*is set to None", category=UserWarning)
            collector.create_dataset(
                dataset_id=dataset_id, algorithm_name="magbot_rl.experts (scripted)", author="magbot-rl",
                description=f"{episodes} episodes of {env_id}'s scripted expert, seeds {seed} to "
                            f"{seed + episodes - 1}, env options {dict(env_kwargs or {})}, action noise {noise_std}",
            )  # fmt: skip
        collector.close()
    return {"path": str(out), "episodes": episodes, "steps": steps, "successes": successes}


class _Label(gym.Wrapper):
    """Holds the expert's action of the current step for the step-data callback; changes nothing."""

    expert_action: np.ndarray | None = None


def _progress(total: int, shown: bool, what: str, unit: str = "episode"):
    from tqdm import tqdm

    return tqdm(total=total, desc=what, unit=unit, disable=not shown, file=sys.stderr)


# ---------------------------------------------------------------------------------------------- reading
def _rows(batch, rows):
    """Rows of an observation batch (an array, or a dict of arrays for goal-conditioned envs)."""
    return {k: v[rows] for k, v in batch.items()} if isinstance(batch, dict) else batch[rows]


def _stack(batches: list):
    """Concatenate observation batches (arrays, or dicts of them)."""
    if isinstance(batches[0], dict):
        return {k: np.concatenate([b[k] for b in batches]) for k in batches[0]}
    return np.concatenate(batches)


def load(path: str | Path, env=None, episodes: int | None = None) -> Demos:
    """The transitions of a dataset written by :func:`record` (its first ``episodes`` episodes; None: all).
    With ``env`` (a Gymnasium env or vector env), DemoError unless the dataset was recorded on the same env id with
    the same options and spaces. Reads HDF5 arrays and JSON metadata only: nothing in the file runs as code."""
    import minari

    data = Path(path) / "data"
    if not (data / "metadata.json").is_file():
        raise DemoError(f"no demonstration dataset at {str(path)!r} (expected {str(data / 'metadata.json')!r}); "
                        f"record one: python -m magbot_rl.demos record --env ID --episodes N --out {path}")  # fmt: skip
    try:
        dataset = minari.MinariDataset(data)
    except Exception as error:  # noqa: BLE001  (whatever h5py or Minari raise on a damaged file)
        raise DemoError(f"demonstration dataset {str(path)!r} is unreadable: {type(error).__name__}: {error}") from None
    if env is not None:
        _check_matches(dataset, env, path)
    total = dataset.total_episodes
    if episodes is not None and not 1 <= episodes <= total:
        raise DemoError(f"{episodes} episodes asked of {str(path)!r}, which holds {total} (allowed: 1 to {total})")
    chosen = [dataset[i] for i in range(total if episodes is None else episodes)]
    if any("expert_action" not in e.infos for e in chosen):
        raise DemoError(f"{str(path)!r} lacks the expert's labels (infos['expert_action']): record it with "
                        f"python -m magbot_rl.demos record")  # fmt: skip
    step_infos = [{k: v[1:] for k, v in e.infos.items()} for e in chosen]  # infos[0] is reset's
    info_keys = [k for k in chosen[0].infos if k in INFO_FLAGS or k.startswith("reward_")]
    infos = [
        {k: (bool(i[k][t]) if k in INFO_FLAGS else float(i[k][t])) for k in info_keys}
        for i in step_infos for t in range(len(i["expert_action"]))
    ]  # fmt: skip
    return Demos(
        observations=_stack([_rows(e.observations, slice(None, -1)) for e in chosen]),
        next_observations=_stack([_rows(e.observations, slice(1, None)) for e in chosen]),
        actions=np.concatenate([e.actions for e in chosen]).astype(np.float32),
        labels=np.concatenate([i["expert_action"] for i in step_infos]).astype(np.float32),
        rewards=np.concatenate([e.rewards for e in chosen]).astype(np.float64),
        terminated=np.concatenate([e.terminations for e in chosen]).astype(bool),
        truncated=np.concatenate([e.truncations for e in chosen]).astype(bool),
        infos=infos,
        episodes=len(chosen),
        successes=int(sum(bool(i["is_success"][-1]) for i in step_infos)),
    )


RENDER_OPTIONS = ("render_mode", "width", "height")  # options that change no step


def resolved_options(env_class: type, env_id: str, options: dict) -> dict:
    """Every env and task option of ``env_id`` (an ``env_class``) made with ``options``, defaults filled in
    (render options left out, lists as tuples), so that two ways of writing the same env compare equal."""
    import dataclasses
    import inspect

    from magbot_rl.tasks import TASKS

    task = next(t for t in TASKS if t.name == env_id)
    defaults = {name: p.default for name, p in inspect.signature(env_class.__init__).parameters.items()
                if p.default is not inspect.Parameter.empty}  # fmt: skip
    merged = {**defaults, **dataclasses.asdict(task.config_type()), **options}
    return {k: tuple(v) if isinstance(v, list) else v for k, v in merged.items() if k not in RENDER_OPTIONS}


def _check_matches(dataset, env, path) -> None:
    """DemoError unless ``dataset`` was recorded on ``env``'s id, options and spaces."""
    spec, theirs = dataset.env_spec, getattr(env, "spec", None)
    if spec is None:
        raise DemoError(f"{str(path)!r} records no env spec; record it with python -m magbot_rl.demos record")
    if theirs is not None:
        options = {k: v for k, v in (spec.kwargs or {}).items() if k != "task"}
        wanted = {k: v for k, v in (theirs.kwargs or {}).items() if k != "task"}
        env_class = type(env.unwrapped)
        if spec.id != theirs.id or resolved_options(env_class, spec.id, options) != resolved_options(
            env_class, theirs.id, wanted
        ):
            raise DemoError(f"{str(path)!r} was recorded on {spec.id} with options {options}; this run's env is "
                            f"{theirs.id} with options {wanted}: record demonstrations on the run's env")  # fmt: skip
    single = lambda space: getattr(env, "single_" + space, None) or getattr(env, space)  # noqa: E731
    for space in ("observation_space", "action_space"):
        if getattr(dataset, space) != single(space):
            raise DemoError(f"{str(path)!r}: its {space} {getattr(dataset, space)} differs from the env's "
                            f"{single(space)}")  # fmt: skip


# ---------------------------------------------------------------------------------------------- using
def prefill(model, demos: Demos) -> int:
    """Add the demonstrations' transitions to an off-policy SB3 model's replay buffer (HER's too, episode by
    episode, with the step infos its relabelling needs); returns how many went in. The buffer holds raw
    observations and rewards, as SB3 stores them under VecNormalize. A buffer of n envs takes n transitions per
    add: the last ``len(demos) % n`` are left out (a HER buffer takes only one env: its episodes are per env)."""
    from stable_baselines3 import HerReplayBuffer

    buffer = model.replay_buffer
    n_envs = buffer.n_envs
    if isinstance(buffer, HerReplayBuffer) and n_envs != 1:
        raise DemoError(f"pre-filling a HER replay buffer needs one env (its episodes are per env), not {n_envs}")
    usable = len(demos) - len(demos) % n_envs
    if usable > buffer.buffer_size * n_envs:
        raise DemoError(f"{usable} demonstration transitions exceed the replay buffer ({buffer.buffer_size} x "
                        f"{n_envs}); raise algorithm.kwargs.buffer_size or use fewer demos.episodes")  # fmt: skip
    actions = model.policy.scale_action(demos.actions)  # what SB3 stores: the action in [-1, 1]
    timeouts = demos.truncated & ~demos.terminated
    for start in range(0, usable, n_envs):
        rows = slice(start, start + n_envs)
        infos = [{**info, "TimeLimit.truncated": bool(timeout)}
                 for info, timeout in zip(demos.infos[rows], timeouts[rows], strict=True)]  # fmt: skip
        buffer.add(_rows(demos.observations, rows), _rows(demos.next_observations, rows), actions[rows],
                   demos.rewards[rows], (demos.terminated | demos.truncated)[rows], infos)  # fmt: skip
    return usable


def take_in_statistics(venv, observations) -> None:
    """Under VecNormalize, let the observation statistics take in ``observations`` (a batch), so that a policy
    cloned on them sees them as it will see the env's."""
    from stable_baselines3.common.vec_env import VecNormalize

    if not (isinstance(venv, VecNormalize) and venv.norm_obs):
        return
    if isinstance(observations, dict):
        for key in venv.norm_obs_keys:
            venv.obs_rms[key].update(observations[key])
    else:
        venv.obs_rms.update(observations)


def _normalised(venv, observations):
    from stable_baselines3.common.vec_env import VecNormalize

    return venv.normalize_obs(observations) if isinstance(venv, VecNormalize) and venv.norm_obs else observations


def behaviour_clone(model, observations, labels: np.ndarray, epochs: int, batch_size: int, learning_rate: float,
                    venv=None, progress: bool = True) -> list[float]:  # fmt: skip
    """Train the policy's deterministic action on the expert's ``labels`` ``(N, A)`` for raw ``observations``
    ``(N, ...)`` (normalised as ``venv`` does, if it is a VecNormalize): mean squared error, Adam, ``epochs``
    passes in shuffled mini-batches. Returns the mean loss of each pass. A TD3 actor's target network is then
    set to the cloned actor."""
    import torch as th

    observations = _normalised(venv, observations)
    policy = model.policy
    actor = getattr(policy, "actor", None) or policy  # SAC, TD3, TQC: the actor; PPO: the whole policy
    targets = th.as_tensor(policy.scale_action(labels) if policy.squash_output else labels, device=policy.device)
    optimiser = th.optim.Adam(actor.parameters(), lr=learning_rate)
    generator = np.random.default_rng(model.seed)
    policy.set_training_mode(True)
    losses = []
    bar = _progress(epochs, progress, "behaviour cloning", "epoch")
    for _ in range(epochs):
        order, total = generator.permutation(len(labels)), 0.0
        for start in range(0, len(order), batch_size):
            rows = order[start : start + batch_size]
            batch = policy.obs_to_tensor(_rows(observations, rows))[0]
            loss = th.nn.functional.mse_loss(policy._predict(batch, deterministic=True), targets[rows])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(rows)
        losses.append(total / len(order))
        bar.set_postfix(loss=f"{losses[-1]:.4f}")
        bar.update(1)
    bar.close()
    policy.set_training_mode(False)
    if hasattr(model, "actor_target"):  # TD3
        model.actor_target.load_state_dict(model.actor.state_dict())
    return losses


def dagger(model, env, observations, labels: np.ndarray, rounds: int, episodes: int, epochs: int, batch_size: int,
           learning_rate: float, seed: int, venv=None, progress: bool = True) -> list[dict]:  # fmt: skip
    """DAgger (Ross et al., 2011) after behaviour cloning: each round runs the policy (deterministic) for
    ``episodes`` episodes on ``env`` (seeds ``seed`` and up, a new one per episode), has the env's scripted expert
    label every state visited, adds those to the data (raw ``observations`` ``(N, ...)``, ``labels`` ``(N, A)``)
    and clones again for ``epochs`` passes. Returns, per round, the policy's episodes, successes, steps and loss."""
    from magbot_rl.experts import expert_for

    expert = expert_for(env)
    data_obs, data_labels, report = [observations], [labels], []
    for round_index in range(rounds):
        visited, wanted, successes, steps = [], [], 0, 0
        for episode in range(episodes):
            observation, _ = env.reset(seed=seed + round_index * episodes + episode)
            expert.reset()
            done = False
            while not done:
                wanted.append(np.asarray(expert(observation), dtype=np.float32))
                visited.append(observation)
                action = model.predict(_normalised(venv, observation), deterministic=True)[0]
                observation, _, terminated, truncated, info = env.step(action)
                done, steps = terminated or truncated, steps + 1
            successes += bool(info["is_success"])
        if isinstance(visited[0], dict):
            data_obs.append({k: np.stack([o[k] for o in visited]).astype(np.float32) for k in visited[0]})
        else:
            data_obs.append(np.stack(visited).astype(np.float32))
        data_labels.append(np.stack(wanted))
        losses = behaviour_clone(model, _stack(data_obs), np.concatenate(data_labels), epochs, batch_size,
                                 learning_rate, venv, progress)  # fmt: skip
        report.append({"episodes": episodes, "successes": successes, "steps": steps, "loss": losses[-1]})
        print(f"DAgger round {round_index + 1}/{rounds}: the policy succeeded in {successes} of {episodes} episodes "
              f"({steps} steps labelled); loss {losses[-1]:.4f} over {len(np.concatenate(data_labels))} states",
              flush=True)  # fmt: skip
    return report


# ---------------------------------------------------------------------------------------------- command line
def main(argv: list[str] | None = None) -> int:
    import yaml

    parser = argparse.ArgumentParser(prog="python -m magbot_rl.demos", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    rec = commands.add_parser("record", help="record the scripted expert of an env as a Minari dataset")
    rec.add_argument("--env", required=True, help="a MagBot Gymnasium env id, e.g. MagBot/PickPlace-v0")
    rec.add_argument("--env-kwargs", default=None, help="env options as a YAML mapping, e.g. '{flip: true}'")
    rec.add_argument("--episodes", type=int, default=100)
    rec.add_argument("--seed", type=int, default=0, help=f"first episode seed (then +1); below {EVAL_SEED}")
    rec.add_argument("--noise-std", type=float, default=0.0,
                     help="std of Gaussian noise on the executed action, a share of half its range")  # fmt: skip
    rec.add_argument("--out", required=True, help="the dataset folder to write, named <name>-v<N>")
    rec.add_argument("--no-progress", action="store_true")
    show = commands.add_parser("show", help="summarise a dataset")
    show.add_argument("path")
    args = parser.parse_args(argv)
    try:
        if args.command == "show":
            data = load(args.path)
            print(f"{args.path}: {data.episodes} episodes ({data.successes} successful), {len(data)} transitions, "
                  f"mean return {data.rewards.sum() / data.episodes:.2f}")  # fmt: skip
            return 0
        kwargs = yaml.safe_load(args.env_kwargs) if args.env_kwargs else {}
        if not isinstance(kwargs, dict):
            raise DemoError(f"--env-kwargs must be a YAML mapping, got {args.env_kwargs!r}")
        summary = record(args.env, args.out, args.episodes, args.seed, kwargs, args.noise_std,
                         progress=not args.no_progress)  # fmt: skip
    except (DemoError, yaml.YAMLError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except (gym.error.Error, TypeError, ValueError) as error:  # an unknown env id or option
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {summary['path']}: {summary['episodes']} episodes ({summary['successes']} successful), "
          f"{summary['steps']} steps")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
