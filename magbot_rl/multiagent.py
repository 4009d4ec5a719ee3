"""PettingZoo envs in Stable-Baselines3: parameter-shared training through SuperSuit, and evaluation per agent.

Training: each agent of each env copy is one slot of an SB3 vector env (SuperSuit's
``pettingzoo_env_to_vec_env_v1``, then its concatenation of copies, as ``concat_vec_envs_v1`` builds it), so one
policy acts for every agent (parameter sharing). An agent that has finished (terminated or truncated) before the
others waits: its slot sees its last observation, reward 0 and the info ``{"waiting": True}`` until the whole
episode ends, when every slot gets ``done`` and its agent's ``is_success``. SuperSuit's own ``black_death_v3``
(3.11.0) does the waiting with zero observations but ends the episode only when every agent is terminated *and*
truncated (``(terminations & truncations).all()``), which agents that succeed never are: the episode then ends one
step late, through a step with no agent left (fixed upstream in SuperSuit PR #265, not released at the time of
writing). :class:`FinishedAgentsWait` is that wrapper with the episode's end as PettingZoo defines it. And
``concat_vec_envs_v1`` copies a built env with cloudpickle, which a MuJoCo rollout object does not survive, so the
copies are built here from a factory with the same SuperSuit constructor it uses. SuperSuit's SB3 wrapper also
returns ``dones`` as uint8 (SB3's ``VecNormalize`` indexes with them) and no ``TimeLimit.truncated``: both are
given as SB3 expects them here.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

PARALLEL_ENVS = ("magbot_movers_v0", "magbot_fleet_v0")  # the PettingZoo envs of the envs package
SHARED_TASK_ENVS = ("magbot_movers_v0",)  # whose agents do one task together: a team success is one task done
ENVS_PACKAGE = "envs"


def is_parallel_env(env_id: str) -> bool:
    """Whether ``env_id`` names one of the PettingZoo envs (the Gymnasium ids have a namespace, ``MagBot/...``)."""
    return env_id in PARALLEL_ENVS


def make_parallel_env(env_id: str, kwargs: dict):
    """The parallel env ``env_id`` (one of :data:`PARALLEL_ENVS`) made with ``kwargs``."""
    if not is_parallel_env(env_id):
        raise ValueError(f"unknown PettingZoo env {env_id!r}; allowed: {list(PARALLEL_ENVS)}")
    return importlib.import_module(f"{ENVS_PACKAGE}.{env_id}").parallel_env(**kwargs)


class FinishedAgentsWait(BaseParallelWrapper):
    """Every possible agent in every step until the episode ends: a finished agent's slot gets its last
    observation, reward 0 and the info ``{"waiting": True}``; the episode ends, for every agent at once, when each
    has terminated or been truncated, and then each agent's termination and truncation are its own and its info
    carries its ``is_success``. Its reward terms and collisions are in the info of the step it finished, once."""

    def reset(self, seed=None, options=None):
        observations, _ = self.env.reset(seed=seed, options=options)
        self.agents = list(self.env.possible_agents)
        self._last = dict(observations)
        self._outcome: dict[str, tuple[bool, bool, bool]] = {}  # agent: (terminated, truncated, is_success)
        # No reset infos: SuperSuit merges them into the infos of the step that ended the episode before, over its
        # keys, and the envs' reset info {"is_success": False} would hide every success from SB3.
        return observations, {a: {} for a in self.agents}

    def step(self, actions):
        live = {agent: actions[agent] for agent in self.env.agents}
        observations, rewards, terminations, truncations, infos = self.env.step(live)
        self._last.update(observations)
        for agent in live:
            if terminations[agent] or truncations[agent]:
                success = bool(infos[agent].get("is_success", False))
                self._outcome[agent] = (bool(terminations[agent]), bool(truncations[agent]), success)
        ended = len(self._outcome) == len(self.agents)
        agents = self.agents
        out_rewards = {a: float(rewards[a]) if a in live else 0.0 for a in agents}
        out_infos = {a: dict(infos[a]) if a in live else {"waiting": True} for a in agents}
        if ended:
            for a in agents:
                out_infos[a].setdefault("is_success", self._outcome[a][2])
        out_terminations = {a: ended and self._outcome[a][0] for a in agents}
        out_truncations = {a: ended and not self._outcome[a][0] for a in agents}
        observations = {a: self._last[a] for a in agents}
        if ended:
            self.agents = []
        return observations, out_rewards, out_terminations, out_truncations, out_infos


def agent_vec_env(factory: Callable[[], object], n_envs: int, n_processes: int = 0):
    """An SB3 VecEnv of ``n_envs`` copies of the parallel env ``factory()``, one slot per agent and copy
    (``n_envs * len(possible_agents)`` in all, copy-major); ``n_processes`` > 0 steps the copies in that many
    subprocesses. Seeded through ``venv.seed(seed)`` (copy i: ``seed + i``) at the next reset."""
    import supersuit
    from supersuit.vector import MakeCPUAsyncConstructor
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    def make():
        return supersuit.pettingzoo_env_to_vec_env_v1(FinishedAgentsWait(factory()))

    first = make()
    spaces = first.observation_space, first.action_space
    base = first.par_env.unwrapped
    # The env's constants, the same in every copy; training renders nothing.
    constants = {"render_mode": None, **{n: getattr(base, n) for n in ("control_period_s",) if hasattr(base, n)}}
    first.close()
    copies = MakeCPUAsyncConstructor(min(n_processes, n_envs))([make] * n_envs, *spaces)

    class SeededAgentVecEnv(SB3VecEnvWrapper):
        """SuperSuit's SB3 wrapper with SB3's ``seed`` (the seed is used by the next reset), ``get_attr`` of the
        env's constants (SuperSuit's concatenation passes none through) and SB3's ``dones``: bool, with
        ``info["TimeLimit.truncated"]`` where a slot's episode was truncated, so that SB3 bootstraps there (SuperSuit
        gives uint8 dones, which SB3's ``VecNormalize`` reads as indices, and no truncation flag)."""

        _next_seed: int | None = None

        def get_attr(self, attr_name: str, indices=None) -> list:
            if attr_name not in constants:
                raise AttributeError(f"{attr_name!r}: the agents' vector env passes on only {sorted(constants)}")
            return [constants[attr_name]] * len(list(self._get_indices(indices)))

        def step_wait(self):
            observations, rewards, terminations, truncations, infos = self.venv.step_wait()
            terminations, truncations = np.asarray(terminations, bool), np.asarray(truncations, bool)
            for info, terminated, truncated in zip(infos, terminations, truncations):
                if terminated or truncated:
                    info["TimeLimit.truncated"] = bool(truncated and not terminated)
            return observations, rewards, terminations | truncations, infos

        def seed(self, seed: int | None = None) -> list:
            self._next_seed = seed
            return [None if seed is None else seed + i for i in range(n_envs)]

        def reset(self, seed=None, options=None):
            seed, self._next_seed = (self._next_seed if seed is None else seed), None
            observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
            return observations

    return SeededAgentVecEnv(copies)


def stacked(observations: dict, agents: list[str]) -> np.ndarray:
    """Observations of ``agents`` as one batch ``(len(agents), obs_dim)``, in that order."""
    return np.stack([observations[a] for a in agents])
