"""What the PettingZoo environments share: agents and their spaces, checking an action dict, rendering.

Each env is a module with a version suffix (``envs.magbot_movers_v0``, ``envs.magbot_fleet_v0``) holding
``parallel_env(**kwargs)`` and ``env(**kwargs)`` (the AEC form, through PettingZoo's own conversion). Like the
Gymnasium env, an env here only routes: the robots' handles, the action maps and the tasks do the work.
"""

from __future__ import annotations

from collections.abc import Mapping

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils import conversions

from magbot_rl.config import check_env_options
from magbot_rl.control.action_maps import validated_action
from magbot_rl.rendering import SceneView
from magbot_rl.tasks.base import OptionError

RENDER_FPS = 25  # one frame per 40 ms control period


def box(low: np.ndarray, high: np.ndarray) -> gym.spaces.Box:
    """A float32 Box with these bounds."""
    return gym.spaces.Box(np.asarray(low, np.float32), np.asarray(high, np.float32), dtype=np.float32)


def clipped(values: np.ndarray, space: gym.spaces.Box) -> np.ndarray:
    """``values`` clipped into ``space`` as float32, as the Gymnasium env clips: fmax/fmin drop NaN (bad physics,
    which also truncates the episode), so a NaN entry becomes the lower bound; the bounds are finite."""
    return np.fmin(np.fmax(values, space.low), space.high).astype(np.float32)


def check_max_cycles(max_cycles) -> int | None:
    """``max_cycles`` as an int of at least 1, or None (the task's episode length); OptionError otherwise."""
    if max_cycles is None:
        return None
    if isinstance(max_cycles, bool | np.bool_) or not isinstance(max_cycles, int | np.integer) or max_cycles < 1:
        raise OptionError("max_cycles", f"must be an int of at least 1 or None (the task's), got {max_cycles!r}")
    return int(max_cycles)


class MagBotParallelEnv(ParallelEnv):
    """Base of the PettingZoo envs: ``possible_agents``, ``observation_space(agent)`` and ``action_space(agent)``
    (the same object every call), ``check_actions``, the episodes' seeded ``np_random``, ``control_period_s`` and
    rendering of ``self.sim``. Subclasses set ``metadata``'s name, build ``self.sim`` and call
    :meth:`_setup_view` and :meth:`_set_spaces`."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": RENDER_FPS, "name": ""}
    _np_random: np.random.Generator | None = None

    @property
    def np_random(self) -> np.random.Generator:
        """The episodes' random generator, seeded by ``reset(seed=...)`` (at random before the first seed)."""
        if self._np_random is None:
            self._np_random, _ = seeding.np_random()
        return self._np_random

    def _reseed(self, seed: int | None) -> None:
        """Seed :attr:`np_random` (reset's ``seed``; None keeps the generator going)."""
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)

    @property
    def control_period_s(self) -> float:
        """Simulated seconds per step."""
        return self.sim.control_period_s

    def _set_spaces(self, observation_spaces: dict[str, gym.spaces.Box], action_spaces: dict[str, gym.spaces.Box]):
        self.possible_agents = list(observation_spaces)
        self.agents: list[str] = []
        self.observation_spaces, self.action_spaces = dict(observation_spaces), dict(action_spaces)

    def _setup_view(self, render_mode: str | None, width: int, height: int) -> None:
        check_env_options({"render_mode": render_mode, "width": width, "height": height})  # as the Gymnasium env's
        self.render_mode = render_mode
        self._view = SceneView(render_mode, width, height, RENDER_FPS)

    def _known(self, agent: str) -> str:
        if agent not in self.observation_spaces:
            raise ValueError(f"unknown agent {agent!r}; agents: {self.possible_agents}")
        return agent

    def observation_space(self, agent: str) -> gym.spaces.Box:
        return self.observation_spaces[self._known(agent)]

    def action_space(self, agent: str) -> gym.spaces.Box:
        return self.action_spaces[self._known(agent)]

    def check_actions(self, actions) -> dict[str, np.ndarray]:
        """The step's actions, one per live agent, each float64 clipped into its space; ValueError naming the
        problem for anything else: not a mapping, an unknown agent, an agent that has finished (terminated or
        truncated: leave it out), a live agent without an action, a wrong shape, NaN or inf; and a step with no agent
        acting (before reset, after the episode's end)."""
        if not self.agents:
            raise ValueError("no agent is acting: every agent has finished this episode (or none has started one); "
                             "call reset() before step()")  # fmt: skip
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
        for agent in actions:
            self._known(agent)
        finished = [a for a in actions if a not in self.agents]
        if finished:
            raise ValueError(f"agents {finished} have finished this episode: leave them out; acting: {self.agents}")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for {missing}: every agent in env.agents acts each step")
        checked = {}
        for agent in self.agents:
            try:
                checked[agent] = validated_action(actions[agent], self.action_spaces[agent])
            except ValueError as error:
                raise ValueError(f"agent {agent!r}: {error}") from None
        return checked

    def render(self):
        """An rgb frame of the whole floor (``render_mode="rgb_array"``), the viewer (``"human"``), else None."""
        return self._view.render(self.sim.model, self.sim.data)

    def close(self) -> None:
        self._view.close()


def aec_factory(parallel_factory):
    """``env(**kwargs)``: the AEC form of ``parallel_factory``'s env (PettingZoo's conversion, order-enforcing)."""

    def env(**kwargs):
        return conversions.parallel_to_aec(parallel_factory(**kwargs))

    env.__doc__ = f"The AEC form of :func:`{parallel_factory.__name__}` (PettingZoo's conversion)."
    return env
