name: movers_reach_sac
env:
  id: magbot_movers_v0
  kwargs:
    task: reach
  n_envs: 1
  vec_env: dummy
  normalize_observation: false
  normalize_reward: false
algorithm:
  name: SAC
  policy: null
  kwargs:
    learning_starts: 3000
    gamma: 0.95
    buffer_size: 300000
  policy_kwargs:
    net_arch:
    - 256
    - 256
  her: null
  action_noise_std: null
total_timesteps: 90000
eval:
  every_steps: 15000
  episodes: 20
  deterministic: true
checkpoint_every_steps: 30000
seed: 0
device: cpu
torch_threads: 1
policies:
  movers:
  - mover0
  - mover1
  - mover2
