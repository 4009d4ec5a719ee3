"""What the PettingZoo environments share: agents and their spaces, checking an action dict, rendering.

Each env is a module with a version suffix (``envs.magbot_movers_v0``, ``envs.magbot_fleet_v0``) holding
``parallel_env(**kwargs)`` and ``env(**kwargs)`` (the AEC form, through PettingZoo's own conversion). Like the
Gymnasium env, an env here only routes: the robots' handles, the action maps and the tasks do the work.
"""

from __future__ import annotations

from collections.abc import Mapping

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv
from pettingzoo.utils import conversions

from magbot_rl.control.action_maps import validated_action
from magbot_rl.rendering import SceneView

RENDER_FPS = 25  # one frame per 40 ms control period


class MagBotParallelEnv(ParallelEnv):
    """Base of the PettingZoo envs: ``possible_agents``, ``observation_space(agent)`` and ``action_space(agent)``
    (the same object every call), ``check_actions`` and rendering of ``self.sim``. Subclasses set ``metadata``'s
    name, build ``self.sim`` and call :meth:`_set_spaces`."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": RENDER_FPS, "name": ""}

    def _set_spaces(self, observation_spaces: dict[str, gym.spaces.Box], action_spaces: dict[str, gym.spaces.Box]):
        self.possible_agents = list(observation_spaces)
        self.agents: list[str] = []
        self.observation_spaces, self.action_spaces = dict(observation_spaces), dict(action_spaces)

    def _setup_view(self, render_mode: str | None, width: int, height: int) -> None:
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
        truncated: leave it out), a live agent without an action, a wrong shape, NaN or inf."""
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
