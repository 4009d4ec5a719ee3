"""Gymnasium environments over the magbot_rl simulation, registered under the ``MagBot`` namespace.

``import envs`` registers them; then ``gymnasium.make("MagBot/Reach-v0", action_mode="movers")`` and so on.
``gymnasium.make_vec("MagBot/Reach-v0", num_envs=8)`` builds the native vector env (:mod:`envs.vector`), which steps
the envs' physics side by side; ``vectorization_mode="sync"`` or ``"async"`` gives Gymnasium's own.
"""

import gymnasium as gym

from magbot_rl.tasks import TASKS

ENV_IDS = tuple(task.name for task in TASKS)

for _task in TASKS:
    if _task.name not in gym.registry:
        gym.register(
            id=_task.name,
            entry_point="envs.magbot_env:" + ("MagBotGoalEnv" if _task.goal_conditioned else "MagBotEnv"),
            kwargs={"task": _task.name},
            max_episode_steps=_task.max_episode_steps,
            vector_entry_point="envs.vector:MagBotVectorEnv",
        )
