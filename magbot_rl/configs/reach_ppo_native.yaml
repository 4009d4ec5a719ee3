# Reach with PPO (on-policy) as configs/reach_ppo.yaml, its 4 environments stepped by the native vector env
# (envs/vector.py: each env's physics in a thread pool while the next plans; vec_env: native).
# Budget: 100,000 env steps, 291 s on the 2-core CPU machine (with other jobs running beside it); committed as
# docs/results/reach_ppo.
# Result: 95 % success in evaluation from 40,000 steps on, 100 % from 50,000; eval.py on the run (its best model):
# 100 % over 100 deterministic episodes (95 % CI 96.3 to 100 %).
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
