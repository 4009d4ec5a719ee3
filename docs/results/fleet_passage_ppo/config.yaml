name: fleet_passage_ppo
env:
  id: magbot_fleet_v0
  kwargs:
    task: passage
    n_magbots: 2
    corridor_tiles: 2
    w_collision: 100.0
  n_envs: 4
  vec_env: dummy
  normalize_observation: true
  normalize_reward: false
algorithm:
  name: PPO
  policy: null
  kwargs:
    n_steps: 512
    batch_size: 1024
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    learning_rate: 0.0003
    ent_coef: 0.0
  policy_kwargs:
    net_arch:
    - 128
    - 128
    log_std_init: -0.5
  her: null
  action_noise_std: null
total_timesteps: 400000
eval:
  every_steps: 80000
  episodes: 5
  deterministic: true
checkpoint_every_steps: 80000
seed: 0
device: cpu
torch_threads: 1
policies:
  magbots:
  - magbot0
  - magbot1
