"""``magbot_fleet_v0``: a PettingZoo Parallel env of 2 to 4 Gripper MagBots sharing one tile floor.

Agents ``"magbot0"`` .. ``"magbot{N-1}"``, each acting with normalised gripper-pose deltas and a mode switch (> 0:
single-track); all MagBots are simulated in one ``sim.step()`` per env step. Tasks (:mod:`magbot_rl.tasks.fleet`):
``"passage"`` (through a one- or two-tile corridor, opposite ways) and ``"pick_place"`` (own cube, own station and
goal, crossing routes). A MagBot that succeeds (or, with ``terminate_on_collision``, is charged a collision)
terminates and leaves ``agents``, but **stays on the floor as an obstacle**, holding its last target: it takes no
further commands and still collides, and those collisions are charged to the live agents involved. ``max_cycles``
(default the task's episode length) truncates every live agent, as does a physics warning.
"""

from __future__ import annotations

import numpy as np

from envs.magbot_env import episode_end
from envs.parallel import MagBotParallelEnv, aec_factory, box, check_max_cycles, clipped
from magbot_rl.control.action_maps import GripperDeltaMap
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks.fleet_passage import PassageTask
from magbot_rl.tasks.fleet_pick_place import FleetPickPlaceTask

FLEET_TASKS = {task.name: task for task in (PassageTask, FleetPickPlaceTask)}


class MagBotFleetEnv(MagBotParallelEnv):
    """N MagBots performing a fleet task; one step is one 40 ms control period for all of them.

    Observation of an agent ``(29 + A + T,)`` float32: its proprioception, its action map's observation (commanded
    target minus measured, ``A`` = its action axes) and the task's observation for it (its goal and progress, the
    other MagBots relative to it, the shuttles). ``state()`` is the global state (``state_space``).
    """

    metadata = {**MagBotParallelEnv.metadata, "name": "magbot_fleet_v0"}

    def __init__(
        self,
        task: str = "passage",
        n_magbots: int = 2,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        max_cycles: int | None = None,
        **task_options,
    ) -> None:
        if task not in FLEET_TASKS:
            raise ValueError(f"unknown task {task!r}; allowed: {list(FLEET_TASKS)}")
        self._setup_view(render_mode, width, height)
        max_cycles = check_max_cycles(max_cycles)
        self.task = FLEET_TASKS[task](n_magbots=n_magbots, **task_options)
        self.max_cycles = max_cycles if max_cycles is not None else self.task.max_episode_steps
        self.sim = Simulation(self.task.scene())
        names = [f"magbot{b}" for b in range(self.task.n_magbots)]
        self.action_maps = {a: GripperDeltaMap(self.task.axes, mode_switch=True) for a in names}
        self._index = {a: b for b, a in enumerate(names)}
        task_low, task_high = self.task.observation_bounds()
        observation_spaces = {}
        for a in names:
            robot_low, robot_high = self.sim.magbots[self._index[a]].proprioception_bounds()
            map_low, map_high = self.action_maps[a].observation_bounds()
            bounds = np.concatenate([robot_low, map_low, task_low]), np.concatenate([robot_high, map_high, task_high])
            observation_spaces[a] = box(*bounds)
        self._set_spaces(observation_spaces, {a: m.space for a, m in self.action_maps.items()})
        self.state_space = box(*self.task.state_bounds())
        self._finished = np.zeros(self.task.n_magbots, dtype=bool)
        self._steps = 0

    def agent_index(self, agent: str) -> int:
        """The MagBot index of an agent name."""
        return self._index[self._known(agent)]

    # ------------------------------------------------------------------ observations
    def _observe(self, agent: str) -> np.ndarray:
        b = self._index[agent]
        magbot = self.sim.magbots[b]
        parts = [magbot.proprioception(), self.action_maps[agent].observation(magbot),
                 self.task.observation(self.sim, b, self._finished)]  # fmt: skip
        return clipped(np.concatenate(parts), self.observation_spaces[agent])

    def state(self) -> np.ndarray:
        """Global state ``state_space.shape``: every MagBot's goal, progress, platform, mode and whether it has
        finished, and the shuttles."""
        return clipped(self.task.state(self.sim, self._finished), self.state_space)

    # ------------------------------------------------------------------ reset and step
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``options`` pin what the task would draw (``env.task.reset_options`` lists the keys)."""
        self._reseed(seed)
        self.task.start(self.sim, self.np_random, self.task.check_options(options))
        self.agents = list(self.possible_agents)
        self._finished[:] = False
        self._steps = 0
        observations = {a: self._observe(a) for a in self.agents}
        if self.render_mode == "human":
            self.render()
        return observations, {a: {"is_success": False} for a in self.agents}

    def step(self, actions):
        """One control period for every live agent (``actions``: one per agent in ``agents``, see
        :meth:`~envs.parallel.MagBotParallelEnv.check_actions`)."""
        checked = self.check_actions(actions)
        sim, task = self.sim, self.task
        reports = {a: self.action_maps[a].apply(sim.magbots[self._index[a]], checked[a]) for a in self.agents}
        task.before_step(sim, self._steps)
        collisions = sim.step()
        self._steps += 1
        evaluation = task.evaluate(sim)
        warnings = sim.warnings()  # since reset: an instability is reported until the episode ends
        rewards, terminations, truncations, infos = {}, {}, {}, {}
        for agent in self.agents:
            b = self._index[agent]
            magbot, report = sim.magbots[b], reports[agent]
            counts = collisions.for_magbot(b, magbot.mover_indices)
            info = {f"reward_{k}": v for k, v in task.agent_terms(b, evaluation, counts, report.projection).items()}
            success, lost = bool(evaluation.success[b]), bool(evaluation.object_lost[b])
            collided = any(counts.values()) and task.config.terminate_on_collision
            terminated, truncated, termination, truncation = episode_end(success, collided, lost, warnings)
            lost_now = termination == "object_off_layout"
            info["reward_object_off_layout"] = (
                task.object_off_layout_charge(self.max_cycles - self._steps) if lost_now else 0.0
            )
            if not (terminated or truncated) and self._steps >= self.max_cycles:
                truncated, truncation = True, "max_cycles"
            info.update(
                is_success=success,
                termination_reason=termination,
                truncation_reason=truncation,
                collisions=counts,
                projection=report.projection,
                command_refused=report.refused,
                mode_refused=report.mode_refused,
                single_track=magbot.single_track(),
                warnings=warnings,
            )
            rewards[agent] = float(sum(v for k, v in info.items() if k.startswith("reward_")))
            terminations[agent], truncations[agent], infos[agent] = terminated, truncated, info
        task.accept(evaluation)
        for agent in self.agents:
            if terminations[agent] or truncations[agent]:
                self._finished[self._index[agent]] = True
        observations = {a: self._observe(a) for a in self.agents}
        self.agents = [a for a in self.agents if not (terminations[a] or truncations[a])]
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos


def parallel_env(**kwargs) -> MagBotFleetEnv:
    """The fleet env (``task``, ``n_magbots``, ``render_mode``, ``width``, ``height``, ``max_cycles``, task options)."""
    return MagBotFleetEnv(**kwargs)


env = aec_factory(parallel_env)
