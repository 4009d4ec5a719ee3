"""The native vector env (:class:`envs.vector.MagBotVectorEnv`) as a Stable-Baselines3 ``VecEnv``, for
``env.vec_env: native`` in a training config.

It gives what SB3's ``DummyVecEnv`` over ``gymnasium.make`` of the same id gives, step for step on the same seeds
(tests/test_vector.py): an env that ends is reset in the same step, its last observation in the info's
``terminal_observation`` and ``TimeLimit.truncated`` set where the time limit (not the task) ended it; the reset's
info in :attr:`reset_infos`.
"""

from __future__ import annotations

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv


class NativeVecEnv(VecEnv):
    """``num_envs`` envs of ``env_id`` (``"MagBot/<Task>-v0"``) with ``env_kwargs``, stepped by the native vector env
    with ``num_threads`` physics threads beside the calling thread (None: :func:`envs.vector.default_threads`).
    ``get_attr``, ``env_method`` and ``env_is_wrapped`` see the unwrapped MagBot envs (no Monitor or TimeLimit:
    the time limit is the vector env's, the monitor a VecMonitor over this)."""

    def __init__(self, env_id: str, num_envs: int, env_kwargs: dict | None = None, num_threads: int | None = None):
        import gymnasium as gym

        import envs  # noqa: F401  (registers the MagBot ids)

        self.vector = gym.make_vec(
            env_id, num_envs, vectorization_mode="vector_entry_point", autoreset_mode=AutoresetMode.SAME_STEP,
            num_threads=num_threads, copy=False, **dict(env_kwargs or {}),
        )  # fmt: skip
        self.envs = self.vector.envs  # the unwrapped MagBot envs
        self.render_mode = self.vector.render_mode
        super().__init__(num_envs, self.vector.single_observation_space, self.vector.single_action_space)
        self.metadata = self.vector.metadata  # render_fps for SB3's VecVideoRecorder
        self._actions: np.ndarray | None = None

    def reset(self):
        observations = []
        for i in range(self.num_envs):
            options = self._options[i] or None
            observation, self.reset_infos[i] = self.vector._reset_env(i, self._seeds[i], options)
            observations.append(observation)
        self._reset_seeds()
        self._reset_options()
        return self.vector._batch(observations)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        steps = self.vector.step_each(self._actions)
        observations, infos = [], []
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        dones = np.zeros(self.num_envs, dtype=bool)
        for i, (observation, reward, terminated, truncated, info) in enumerate(steps):
            rewards[i], dones[i] = reward, terminated or truncated
            if dones[i]:  # SAME_STEP: the info holds the ended episode's last observation and info
                self.reset_infos[i] = {k: v for k, v in info.items() if k not in ("final_obs", "final_info")}
                info = {**info["final_info"], "terminal_observation": info["final_obs"]}
                info["TimeLimit.truncated"] = bool(truncated and not terminated)
            else:
                info = {**info, "TimeLimit.truncated": False}
            observations.append(observation)
            infos.append(info)
        return self.vector._batch(observations), rewards, dones, infos

    def close(self) -> None:
        self.vector.close()

    def get_images(self):
        if self.render_mode != "rgb_array":
            raise ValueError(f"get_images needs render_mode='rgb_array' in the env kwargs, got {self.render_mode!r}")
        return list(self.vector.render())

    def _targets(self, indices) -> list:
        return [self.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(env, attr_name) for env in self._targets(indices)]

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        for env in self._targets(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        return [getattr(env, method_name)(*method_args, **method_kwargs) for env in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [isinstance(env, wrapper_class) for env in self._targets(indices)]

    def seed(self, seed: int | None = None):
        """Seeds for the next reset, ``seed + i`` for env i (as SB3's vector envs); the action spaces too."""
        if seed is not None:
            for i, env in enumerate(self.envs):
                env.action_space.seed(seed + i)
        return super().seed(seed)
