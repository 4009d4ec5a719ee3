"""What a run writes to disk and how it is read back: checkpoints as whole-or-ignored folders, normalisation
statistics in a plain ``.npz``, and Stable-Baselines3 models loaded without unpickling anything.

A checkpoint (also ``best/`` and ``final/`` of a run) is a folder written under a temporary name and renamed into
place when every file in it is complete; its ``manifest.json``, written last, lists each file's size and SHA-256,
so a file damaged later is found before it is used. An SB3 zip holds, beside its ``torch`` tensors (read with
``weights_only=True``), cloudpickled entries (spaces, schedules, the policy class): :func:`load_model` replaces
every one of them with a value rebuilt from the run's config and the env's spaces, and refuses a zip with a pickled
entry it does not know, unless the caller trusts the file.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import signal
import threading
import zipfile
from pathlib import Path

import numpy as np

MANIFEST = "manifest.json"
MODEL_FILE = "model.zip"
NORMALISATION_FILE = "vecnormalize.npz"
REPLAY_BUFFER_FILE = "replay_buffer.pkl"  # a pickle: read only when resuming one's own run
POSITIONS_FILE = "positions.json"  # sizes of the run's monitor files at the checkpoint
TEMPORARY_PREFIX = ".tmp-"  # folders being written; never read, removed on the next start


# The entries of the ``data`` JSON that SB3 (2.9) writes for PPO, SAC, TD3 and TQC (all set at construction, none
# during learning). ``load`` copies every entry onto the model, and some are not inert (a string ``env`` is given
# to ``gym.make``, which imports the module it names), so a zip with any other entry is refused.
SB3_DATA_KEYS = frozenset(
    """
    _current_progress_remaining _episode_num _last_episode_starts _last_obs _last_original_obs _n_updates
    _num_timesteps_at_start _stats_window_size _total_timesteps action_noise action_space actor_batch_norm_stats
    actor_batch_norm_stats_target batch_norm_stats batch_norm_stats_target batch_size buffer_size clip_range
    clip_range_vf critic_batch_norm_stats critic_batch_norm_stats_target ent_coef ep_info_buffer ep_success_buffer
    gae_lambda gamma gradient_steps learning_rate learning_starts lr_schedule max_grad_norm n_envs n_epochs n_steps
    normalize_advantage num_timesteps observation_space optimize_memory_usage policy_class policy_delay
    policy_kwargs replay_buffer_class replay_buffer_kwargs rollout_buffer_class rollout_buffer_kwargs
    sde_sample_freq seed start_time target_entropy target_kl target_noise_clip target_policy_noise
    target_update_interval tau tensorboard_log top_quantiles_to_drop_per_net train_freq use_sde use_sde_at_warmup
    verbose vf_coef
""".split()
)


class UnsafeFileError(ValueError):
    """A file that could only be read by unpickling it (which can run any code)."""


class BrokenCheckpointError(ValueError):
    """A checkpoint folder whose manifest is missing or whose files do not match it."""


# ---------------------------------------------------------------------- whole-or-ignored folders
def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _fsync_folder(folder: Path) -> None:
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary name beside ``path``, flush it to disk and rename it into place."""
    path = Path(path)
    temporary = path.with_name(f"{TEMPORARY_PREFIX}{path.name}-{os.getpid()}")
    try:
        with open(temporary, "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def begin_unit(parent: Path, name: str) -> Path:
    """A fresh temporary folder in ``parent`` to write the unit ``name`` into (see :func:`commit_unit`)."""
    temporary = Path(parent) / f"{TEMPORARY_PREFIX}{name}-{os.getpid()}"
    shutil.rmtree(temporary, ignore_errors=True)
    temporary.mkdir(parents=True)
    return temporary


def commit_unit(temporary: Path, name: str, meta: dict) -> Path:
    """Seal a folder from :func:`begin_unit`: write its manifest (every file's size and SHA-256, plus ``meta``), flush
    it to disk and rename it to ``name``, replacing a unit of that name only once the new one is whole."""
    temporary = Path(temporary)
    files = {}
    for path in sorted(temporary.iterdir()):
        with open(path, "rb") as file:
            os.fsync(file.fileno())
        files[path.name] = {"bytes": path.stat().st_size, "sha256": _sha256(path)}
    write_atomic(temporary / MANIFEST, json.dumps({**meta, "files": files}, indent=1).encode())
    _fsync_folder(temporary)
    final = temporary.parent / name
    with _signals_held():
        if final.exists():  # replaced (best/, final/): the old one goes only once the new one is in its place
            retired = temporary.parent / f"{TEMPORARY_PREFIX}{name}-retired-{os.getpid()}"
            os.replace(final, retired)
            try:
                os.replace(temporary, final)
            except BaseException:
                os.replace(retired, final)
                raise
            shutil.rmtree(retired, ignore_errors=True)
        else:
            os.replace(temporary, final)
    _fsync_folder(final.parent)
    return final


@contextlib.contextmanager
def _signals_held():
    """Hold SIGINT and SIGTERM (delivered on leaving) where a unit changes its name, so that no name is left empty."""
    held = {signal.SIGINT, signal.SIGTERM}
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def read_manifest(unit: Path, verify: bool = True) -> dict:
    """A unit's manifest; with ``verify``, every file it lists checked for size and SHA-256.
    Raises :class:`BrokenCheckpointError` saying what is wrong."""
    unit = Path(unit)
    try:
        manifest = json.loads((unit / MANIFEST).read_text())
        files = manifest["files"]
    except FileNotFoundError:
        raise BrokenCheckpointError(f"{unit} has no {MANIFEST} (not a complete checkpoint)") from None
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as error:
        raise BrokenCheckpointError(f"{unit / MANIFEST} is unreadable ({error})") from None
    if verify:
        for name, expected in files.items():
            path = unit / name
            if not path.is_file():
                raise BrokenCheckpointError(f"{path} is missing")
            size = path.stat().st_size
            if size != expected["bytes"]:
                raise BrokenCheckpointError(f"{path} is {size} bytes, its checkpoint recorded {expected['bytes']}")
            if _sha256(path) != expected["sha256"]:
                raise BrokenCheckpointError(f"{path} does not match its recorded SHA-256 (damaged)")
    return manifest


def drop_file(unit: Path, name: str) -> None:
    """Remove one file from a sealed unit (an older checkpoint's replay buffer), manifest first."""
    unit = Path(unit)
    manifest = read_manifest(unit, verify=False)
    if name in manifest["files"]:
        del manifest["files"][name]
        manifest["dropped"] = sorted({*manifest.get("dropped", []), name})
        write_atomic(unit / MANIFEST, json.dumps(manifest, indent=1).encode())
    (unit / name).unlink(missing_ok=True)


def remove_temporaries(folder: Path) -> list[Path]:
    """Delete what interrupted writers left in ``folder`` (``.tmp-*``), except a retired unit whose name is empty
    (a process killed between the two renames of :func:`commit_unit`), which gets its name back; returns what was
    removed."""
    removed = []
    for path in sorted(Path(folder).glob(f"{TEMPORARY_PREFIX}*")):
        name, retired, _ = path.name.removeprefix(TEMPORARY_PREFIX).rpartition("-retired-")
        if retired and path.is_dir() and not (path.parent / name).exists():
            os.replace(path, path.parent / name)
            continue
        shutil.rmtree(path) if path.is_dir() else path.unlink(missing_ok=True)
        removed.append(path)
    return removed


# ---------------------------------------------------------------------- normalisation statistics
def save_normalisation(vec_normalize, path: Path) -> None:
    """VecNormalize's statistics and settings as a plain ``.npz`` (no pickle), written atomically."""
    import io

    arrays = {
        "norm_obs": np.array(vec_normalize.norm_obs),
        "norm_reward": np.array(vec_normalize.norm_reward),
        "clip_obs": np.array(vec_normalize.clip_obs, float),
        "clip_reward": np.array(vec_normalize.clip_reward, float),
        "gamma": np.array(vec_normalize.gamma, float),
        "epsilon": np.array(vec_normalize.epsilon, float),
    }
    keys = vec_normalize.norm_obs_keys
    statistics = {"ret": vec_normalize.ret_rms}
    if isinstance(vec_normalize.obs_rms, dict):
        arrays["norm_obs_keys"] = np.array(list(keys), dtype=str)
        statistics.update({f"obs.{k}": vec_normalize.obs_rms[k] for k in keys})
    else:
        statistics["obs"] = vec_normalize.obs_rms
    for name, rms in statistics.items():
        arrays[f"{name}.mean"], arrays[f"{name}.var"] = np.asarray(rms.mean, float), np.asarray(rms.var, float)
        arrays[f"{name}.count"] = np.array(rms.count, float)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_atomic(Path(path), buffer.getvalue())


def load_normalisation(path: Path, venv, training: bool = False):
    """A VecNormalize over ``venv`` with the statistics of :func:`save_normalisation`'s file (read without pickle).
    A pickled ``vecnormalize.pkl`` (older runs) is refused: it could run code when read."""
    from stable_baselines3.common.vec_env import VecNormalize

    path = Path(path)
    if path.suffix == ".pkl":
        raise UnsafeFileError(f"{path} is a pickle (an older run's format), which can run code when read")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise BrokenCheckpointError(f"normalisation statistics {path} are unreadable ({error})") from None
    keys = [str(k) for k in arrays["norm_obs_keys"]] if "norm_obs_keys" in arrays else None
    vec_normalize = VecNormalize(
        venv, training=training, norm_obs=bool(arrays["norm_obs"]), norm_reward=bool(arrays["norm_reward"]),
        clip_obs=float(arrays["clip_obs"]), clip_reward=float(arrays["clip_reward"]), gamma=float(arrays["gamma"]),
        epsilon=float(arrays["epsilon"]), norm_obs_keys=keys,
    )  # fmt: skip
    statistics = {"ret": vec_normalize.ret_rms}
    if isinstance(vec_normalize.obs_rms, dict):
        statistics.update({f"obs.{k}": vec_normalize.obs_rms[k] for k in vec_normalize.obs_rms})
    else:
        statistics["obs"] = vec_normalize.obs_rms
    for name, rms in statistics.items():
        mean = arrays.get(f"{name}.mean")
        if mean is None or np.shape(mean) != np.shape(rms.mean):
            raise BrokenCheckpointError(
                f"normalisation statistics {path} do not fit this env ({name}: {np.shape(mean)} for "
                f"{np.shape(rms.mean)})"
            )
        rms.mean, rms.var, rms.count = mean, arrays[f"{name}.var"], float(arrays[f"{name}.count"])
    return vec_normalize


# ---------------------------------------------------------------------- SB3 models without unpickling
def _data(path: Path) -> dict:
    """An SB3 zip's ``data`` entry, read as JSON (nothing unpickled)."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (KeyError, ValueError, zipfile.BadZipFile, OSError) as error:
        raise BrokenCheckpointError(f"{path} is not a Stable-Baselines3 model ({error})") from None
    if not isinstance(data, dict):
        raise BrokenCheckpointError(f"{path} is not a Stable-Baselines3 model (its data is not a mapping)")
    return data


def pickled_entries(path: Path) -> list[str]:
    """Names of the cloudpickled entries of an SB3 zip's ``data``."""
    return sorted(k for k, v in _data(path).items() if isinstance(v, dict) and ":serialized:" in v)


def rebuilt_entries(algorithm: str, observation_space, action_space, policy: str | None,
                    policy_kwargs: dict | None, algorithm_kwargs: dict, replay_buffer_class=None) -> dict:  # fmt: skip
    """Values for every pickled entry SB3 writes, rebuilt from a run's config and its env's spaces (``policy_kwargs``
    None: unknown, not rebuilt). Schedules are given as their config values: SB3's ``_setup_model`` turns them into
    schedules again."""
    from gymnasium import spaces

    from magbot_rl.config import algorithm_class

    cls = algorithm_class(algorithm)
    name = policy or ("MultiInputPolicy" if isinstance(observation_space, spaces.Dict) else "MlpPolicy")
    train_freq = algorithm_kwargs.get("train_freq", 1)
    target_entropy = algorithm_kwargs.get("target_entropy", "auto")
    if target_entropy == "auto":  # SAC's and TQC's own rule, which needs the env that a loaded model lacks
        target_entropy = -float(np.prod(action_space.shape))
    rebuilt = {} if policy_kwargs is None else {"policy_kwargs": policy_kwargs}
    return rebuilt | {
        "env": None,  # never written by SB3; a string here would be given to gym.make
        "policy_class": cls.policy_aliases[name],
        "observation_space": observation_space,
        "action_space": action_space,
        "lr_schedule": None,  # rebuilt from learning_rate
        "clip_range": algorithm_kwargs.get("clip_range", 0.2),
        "clip_range_vf": algorithm_kwargs.get("clip_range_vf"),
        "train_freq": tuple(train_freq) if isinstance(train_freq, list) else train_freq,
        "target_entropy": float(target_entropy),
        "replay_buffer_class": replay_buffer_class,
        "rollout_buffer_class": None,  # chosen from the observation space
        "action_noise": None,  # training sets its own again
        "_last_obs": None,  # the environments are reset on resume
        "_last_original_obs": None,
        "_last_episode_starts": None,
        "ep_info_buffer": None,  # episode statistics for SB3's logger; restarted empty
        "ep_success_buffer": None,
    }


def load_model(path: Path, algorithm: str, rebuilt: dict, env=None, device: str = "cpu",
               trust_pickle: bool = False, extra: dict | None = None):  # fmt: skip
    """Load an SB3 zip with every pickled entry replaced by ``rebuilt`` (see :func:`rebuilt_entries`) and ``extra``
    (overrides such as ``buffer_size``); an entry with no rebuilt value is refused with :class:`UnsafeFileError`
    unless ``trust_pickle`` (then SB3 unpickles it)."""
    from magbot_rl.config import algorithm_class

    unexpected = sorted(set(_data(path)) - SB3_DATA_KEYS)
    unknown = [k for k in pickled_entries(path) if k not in rebuilt]
    if (unexpected or unknown) and not trust_pickle:
        raise UnsafeFileError(
            f"{path} holds entries that SB3 does not write or that cannot be rebuilt from the run's config "
            f"({unexpected + unknown}); loading them can run any code: pass --trust-pickle only for a file you trust"
        )
    return algorithm_class(algorithm).load(path, env=env, device=device, custom_objects={**rebuilt, **(extra or {})})


def _describe_stored_space(entry: dict) -> str:
    if "spaces" in entry:
        return f"Dict({entry['spaces']})"
    return f"Box({entry.get('low')}, {entry.get('high')}, {tuple(entry.get('_shape') or ())})"


def _same_space(entry: dict, space) -> bool:
    """Whether a stored space entry (its plain attributes, not its pickle) describes ``space``."""
    from gymnasium import spaces

    if isinstance(space, spaces.Dict):
        return entry.get("spaces") == repr(space.spaces)
    if isinstance(space, spaces.Box):
        return (entry.get("_shape") == list(space.shape) and entry.get("low") == str(space.low)
                and entry.get("high") == str(space.high))  # fmt: skip
    return False


def space_mismatches(path: Path, observation_space, action_space) -> list[str]:
    """What differs between the spaces an SB3 zip was trained on (read from its JSON) and the given ones."""
    data = _data(path)
    found = []
    for what, space in (("observation", observation_space), ("action", action_space)):
        entry = data.get(f"{what}_space")
        if isinstance(entry, dict) and not _same_space(entry, space):
            found.append(f"{what} space {_describe_stored_space(entry)}, but the environment has {space}")
    return found
