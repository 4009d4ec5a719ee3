name: transport_sac
env:
  id: MagBot/Transport-v0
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
    learning_starts: 2000
    gamma: 0.98
    buffer_size: 200000
  policy_kwargs:
    net_arch:
    - 256
    - 256
  her: null
  action_noise_std: null
total_timesteps: 50000
eval:
  every_steps: 10000
  episodes: 10
  deterministic: true
checkpoint_every_steps: 20000
seed: 0
device: cpu
torch_threads: 1
