"""magbot_movers_v0: one Gripper MagBot whose three movers are three agents (PettingZoo Parallel API).

Each agent proposes a delta of its own mover's x, y, gamma; the three proposals become one mover command that the
MagBot projects jointly onto its linkage, so no agent can tear it apart. The team's reward, success and episode end
are the Gymnasium task's (:func:`envs.magbot_env.step_outcome`); each agent adds its own collision and strain terms.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from envs.magbot_env import step_outcome
from envs.parallel import MagBotParallelEnv, aec_factory, box, check_max_cycles, clipped
from magbot_rl.control.action_maps import MoverDeltaMap
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks import PickPlaceTask, ReachTask
from magbot_rl.tasks.base import OptionError, is_finite

AGENTS = ("mover0", "mover1", "mover2")  # movers 1..3 of the paper: the MagBot's mover rows 0..2
TASKS = {"reach": ReachTask, "pick_place": PickPlaceTask}
ENV_OPTIONS = ("task", "render_mode", "width", "height", "max_cycles", "w_strain")
_PROPRIOCEPTION_MOVERS = 16  # where the per-mover part (4 per mover) of MagBot.proprioception starts
_VELOCITY_BOUND = np.array([10.0, 10.0, 100.0])  # |vx|, |vy| (m/s), |yaw rate| (rad/s) in the observation


class MagBotMoversEnv(MagBotParallelEnv):
    """One MagBot doing ``task`` (``"reach"`` or ``"pick_place"``: the Gymnasium tasks, ``task_options`` theirs),
    its movers the agents ``mover0..2``; one step is one 40 ms control period.

    Action per agent ``(3,)`` in [-1, 1]: its mover's x, y, gamma delta (a full action moves them by
    ``MOVER_STEP``: 20 mm, 20 mm, 1 rad). Observation per agent ``(3 + 10 + 29 + task,)`` float32: a one-hot of
    the agent's index; its mover's commanded target minus measured in action steps (3), position relative to the
    mover 1-2 midpoint in the platform frame (m) and cos, sin of its yaw relative to the heading (4), planar
    velocity in the world frame (m/s, rad/s) (3); the MagBot's proprioception (29); the task's observation, and for
    goal-conditioned tasks the goal. ``state()`` is the Gymnasium env's movers-mode observation (the goal appended).

    Reward per agent: the team's, the Gymnasium env's reward for the same step (its ``reward_<term>`` in every
    agent's info), plus ``reward_own_collision_<kind>`` (its mover's collisions, weighted by the task's
    ``w_collision``) and ``reward_own_strain`` (``w_strain`` times -tanh of its own proposal's strain over
    1 cm). All agents end together: when the task ends the episode (success, collision, object off the layout;
    physics warnings truncate) or after ``max_cycles`` steps (default: the task's ``max_episode_steps``). The
    success and goal terms read the goals unrounded, as ``MagBotEnv`` does (the HER variant rounds them to float32).
    """

    metadata = {**MagBotParallelEnv.metadata, "name": "magbot_movers_v0"}

    def __init__(
        self,
        task: str = "reach",
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        max_cycles: int | None = None,
        w_strain: float = 0.1,
        **task_options,
    ) -> None:
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; allowed: {list(TASKS)}")
        self._setup_view(render_mode, width, height)
        max_cycles = check_max_cycles(max_cycles)
        if not is_finite(w_strain):
            raise OptionError("w_strain", f"must be a finite number, got {w_strain!r}")
        try:
            self.task = TASKS[task](**task_options)
        except TypeError as error:
            raise TypeError(f"{error}; environment options: {list(ENV_OPTIONS)}") from None
        self.w_strain = float(w_strain)
        self.max_cycles = self.task.max_episode_steps if max_cycles is None else max_cycles
        self.action_mode, self.action_map = "movers", MoverDeltaMap()  # what the Gymnasium experts read
        self.sim = Simulation(self.task.scene())
        self.magbot = self.sim.magbots[0]
        shared_low, shared_high = self._shared_bounds()
        mover_low = np.concatenate([np.zeros(3), self.action_map.observation_bounds()[0][:3], -np.ones(4),
                                    -_VELOCITY_BOUND])  # fmt: skip
        mover_high = np.concatenate([np.ones(3), self.action_map.observation_bounds()[1][:3], np.ones(4),
                                     _VELOCITY_BOUND])  # fmt: skip
        observation = box(np.concatenate([mover_low, shared_low]), np.concatenate([mover_high, shared_high]))
        self._set_spaces(dict.fromkeys(AGENTS, observation),
                         {agent: gym.spaces.Box(-1.0, 1.0, (3,), np.float32) for agent in AGENTS})  # fmt: skip
        map_low, map_high = self.action_map.observation_bounds()
        robot_low, robot_high = self.magbot.proprioception_bounds()
        self.state_space = box(np.concatenate([robot_low, map_low, shared_low[len(robot_low) :]]),
                                np.concatenate([robot_high, map_high, shared_high[len(robot_high) :]]))  # fmt: skip
        self._steps = 0

    # ------------------------------------------------------------------ observations
    def _shared_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of what every agent sees: proprioception, task observation (and goal)."""
        parts = [self.magbot.proprioception_bounds(), self.task.observation_bounds()]
        if self.task.goal_conditioned:
            parts.append(self.task.goal_bounds())
        return np.concatenate([low for low, _ in parts]), np.concatenate([high for _, high in parts])

    def _task_part(self) -> np.ndarray:
        parts = [self.task.observation(self.sim)]
        if self.task.goal_conditioned:
            parts.append(self.task.goal)
        return np.concatenate(parts)

    def _observe(self) -> dict[str, np.ndarray]:
        proprioception = self.magbot.proprioception()
        shared = np.concatenate([proprioception, self._task_part()])
        to_target = self.action_map.observation(self.magbot).reshape(3, 3)
        velocities = self.magbot.mover_velocities()[:, [0, 1, 5]]
        observations = {}
        for k, agent in enumerate(AGENTS):
            own = proprioception[_PROPRIOCEPTION_MOVERS + 4 * k : _PROPRIOCEPTION_MOVERS + 4 * k + 4]
            flat = np.concatenate([np.eye(3)[k], to_target[k], own, velocities[k], shared])
            observations[agent] = clipped(flat, self.observation_spaces[agent])
        return observations

    def state(self) -> np.ndarray:
        """The global state ``state_space.shape``: proprioception, the movers' targets minus measured (9), the
        task's observation (and goal), clipped into ``state_space``."""
        flat = np.concatenate([self.magbot.proprioception(), self.action_map.observation(self.magbot),
                               self._task_part()])  # fmt: skip
        return clipped(flat, self.state_space)

    # ------------------------------------------------------------------ reset and step
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``options`` pin what the task would draw (``task.reset_options`` lists the keys)."""
        self._reseed(seed)
        self.task.start(self.sim, self.np_random, self.task.check_options(options))
        self._steps = 0
        self.agents = list(self.possible_agents)
        if self.render_mode == "human":
            self.render()
        return self._observe(), {agent: {"is_success": False} for agent in self.agents}

    def step(self, actions: dict):
        """One control period: ``actions`` ``{agent: (3,)}`` for every agent in ``agents``; returns observations,
        rewards, terminations, truncations and infos per agent."""
        checked = self.check_actions(actions)
        action = np.concatenate([checked[agent] for agent in AGENTS])
        report = self.action_map.apply(self.magbot, action)
        self.task.before_step(self.sim, self._steps)
        collisions = self.sim.step()
        self._steps += 1
        observations = self._observe()
        achieved, desired = self.task.achieved_goal(self.sim), self.task.goal
        _, terminated, truncated, team = step_outcome(
            self.task, self.sim, report, collisions, self._steps, self.max_cycles, achieved, desired
        )
        if self._steps >= self.max_cycles and not (terminated or truncated):
            truncated, team["truncation_reason"] = True, "max_cycles"
        infos = self._infos(team, collisions, report.mover_strains_m)
        rewards_ = {agent: float(sum(v for key, v in info.items() if key.startswith("reward_")))
                    for agent, info in infos.items()}  # fmt: skip
        terminations, truncations = dict.fromkeys(AGENTS, terminated), dict.fromkeys(AGENTS, truncated)
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards_, terminations, truncations, infos

    def _infos(self, team: dict, collisions: Collisions, strains_m: tuple[float, float, float]) -> dict[str, dict]:
        """Each agent's info: the team's ``reward_<term>``, its own terms (``Task.mover_terms``), the outcome and its
        own measurements (``collisions`` its mover's, by :meth:`Collisions.for_mover`; ``strain_m`` its own
        proposal's)."""
        team_terms = {key: value for key, value in team.items() if key.startswith("reward_")}
        outcome = {key: team[key] for key in ("is_success", "termination_reason", "truncation_reason")}
        infos = {}
        for agent, mover, strain_m in zip(AGENTS, self.magbot.mover_indices, strains_m):
            counts = collisions.for_mover(mover)
            own = {f"reward_{k}": v for k, v in self.task.mover_terms(counts, strain_m, self.w_strain).items()}
            infos[agent] = {**team_terms, **own, **outcome, "collisions": counts,
                            "team_collisions": dict(team["collisions"]), "strain_m": strain_m,
                            "projection": team["projection"], "command_refused": team["command_refused"]}  # fmt: skip
        return infos


def parallel_env(**kwargs) -> MagBotMoversEnv:
    """The Parallel env (see :class:`MagBotMoversEnv` for the options)."""
    return MagBotMoversEnv(**kwargs)


env = aec_factory(parallel_env)
