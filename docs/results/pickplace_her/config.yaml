name: pickplace_her
env:
  id: MagBot/PickPlace-v0
  kwargs:
    action_mode: gripper
  n_envs: 1
  vec_env: dummy
  normalize_observation: false
  normalize_reward: false
algorithm:
  name: TQC
  policy: null
  kwargs:
    learning_starts: 2000
    gamma: 0.98
    batch_size: 256
    buffer_size: 200000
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
total_timesteps: 40000
eval:
  every_steps: 10000
  episodes: 10
  deterministic: true
checkpoint_every_steps: 20000
seed: 0
device: cpu
torch_threads: 1
