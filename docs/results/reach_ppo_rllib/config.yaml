name: reach_ppo_rllib
engine: rllib
env:
  id: MagBot/Reach-v0
  kwargs:
    action_mode: gripper
algorithm:
  name: PPO
  training:
    train_batch_size_per_learner: 1024
    minibatch_size: 256
    num_epochs: 10
    gamma: 0.95
    lambda_: 0.95
    lr: 0.0003
    entropy_coeff: 0.0
  model:
    fcnet_hiddens:
    - 128
    - 128
runners:
  num_env_runners: 2
  num_envs_per_env_runner: 2
  num_cpus_per_env_runner: 1
  rollout_fragment_length: auto
  num_learners: 0
total_timesteps: 100000
checkpoint_every_steps: 20000
eval:
  episodes: 20
seed: 0
device: cpu
torch_threads: 1
ray:
  address: null
  num_cpus: null
  ship_code: false
