name: reach_sac
env:
  id: MagBot/Reach-v0
  kwargs:
    action_mode: gripper
  n_envs: 1
  vec_env: dummy
  normalize_observation: false
  normalize_reward: false
algorithm:
  name: SAC
  policy: null
  kwargs:
    learning_starts: 1000
    gamma: 0.95
    buffer_size: 100000
  policy_kwargs:
    net_arch:
    - 256
    - 256
  her: null
  action_noise_std: null
total_timesteps: 30000
eval:
  every_steps: 5000
  episodes: 20
  deterministic: true
checkpoint_every_steps: 10000
seed: 0
device: cpu
torch_threads: 1
