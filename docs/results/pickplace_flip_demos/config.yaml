name: pickplace_flip_demos
env:
  id: MagBot/PickPlace-v0
  kwargs:
    action_mode: gripper
    action_curve: cubic
    flip: true
  n_envs: 1
  vec_env: dummy
  normalize_observation: true
  normalize_reward: false
algorithm:
  name: TQC
  policy: null
  kwargs:
    learning_starts: 250
    gamma: 0.98
    batch_size: 256
    buffer_size: 20000
    learning_rate: 0.001
    tau: 0.05
  policy_kwargs:
    net_arch:
    - 256
    - 256
  her:
    n_sampled_goal: 4
    goal_selection_strategy: future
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
  path: demos/pickplace-flip-cubic-v0
  episodes: null
  prefill: false
  bc_epochs: 100
  bc_batch_size: 256
  bc_learning_rate: 0.001
  dagger_rounds: 20
  dagger_episodes: 20
  dagger_epochs: 20
