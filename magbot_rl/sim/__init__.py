"""The simulation layer: the compiled scene stepped one control period per ``mujoco.rollout``, and its contacts
classified by kind and by agent."""
