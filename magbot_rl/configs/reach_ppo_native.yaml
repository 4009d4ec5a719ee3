# Reach with PPO (on-policy) as configs/reach_ppo.yaml, its 4 environments stepped by the native vector env
# (envs/vector.py: each env's physics in a thread pool while the next plans; vec_env: native).
# Measured (README, "Scaling out"): with --set total_timesteps=60000, the same evaluation curve as reach_ppo in
# about 0.75 of its wall time, one after the other on the idle 2-core machine. Not committed in docs/results (it would
# be reach_ppo's policy again).
env:
  id: MagBot/Reach-v0
  kwargs: {action_mode: gripper}
  n_envs: 4
  vec_env: native
  normalize_observation: true
algorithm:
  name: PPO
  kwargs:
    n_steps: 256
    batch_size: 256
    n_epochs: 10
    gamma: 0.95
    gae_lambda: 0.95
    learning_rate: 0.0003
    ent_coef: 0.0
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -0.5
total_timesteps: 100000
eval:
  every_steps: 10000
  episodes: 20
checkpoint_every_steps: 20000
seed: 0
