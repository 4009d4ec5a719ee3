name: reach_ppo_demos
env:
  id: MagBot/Reach-v0
  kwargs:
    action_mode: gripper
  n_envs: 4
  vec_env: dummy
  normalize_observation: true
  normalize_reward: false
algorithm:
  name: PPO
  policy: null
  kwargs:
    n_steps: 256
    batch_size: 256
    n_epochs: 10
    gamma: 0.95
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
total_timesteps: 10000
eval:
  every_steps: 5000
  episodes: 20
  deterministic: true
checkpoint_every_steps: 20000
seed: 0
device: cpu
torch_threads: 1
policies: null
demos:
  path: demos/reach-expert-v0
  episodes: null
  prefill: false
  bc_epochs: 50
  bc_batch_size: 256
  bc_learning_rate: 0.001
  dagger_rounds: 0
  dagger_episodes: 20
  dagger_epochs: 20
