name: singletrack2_demos
env:
  id: MagBot/SingleTrack-v0
  kwargs:
    action_mode: gripper
    action_curve: cubic
    corridor_tiles: 2
  n_envs: 1
  vec_env: dummy
  normalize_observation: true
  normalize_reward: false
algorithm:
  name: SAC
  policy: null
  kwargs:
    learning_starts: 1000
    gamma: 0.98
    buffer_size: 20000
  policy_kwargs:
    net_arch:
    - 256
    - 256
  her: null
  action_noise_std: null
total_timesteps: 0
eval:
  every_steps: 2500
  episodes: 50
  deterministic: true
checkpoint_every_steps: 5000
seed: 0
device: cpu
torch_threads: 1
policies: null
demos:
  path: demos/singletrack2-cubic-v0
  episodes: null
  prefill: false
  bc_epochs: 50
  bc_batch_size: 256
  bc_learning_rate: 0.001
  dagger_rounds: 12
  dagger_episodes: 10
  dagger_epochs: 15
