# Reach with PPO on Ray RLlib (engine: rllib, magbot_rl/rllib.py): the same task and network as reach_ppo.yaml, with
# two remote env runners of two envs each; on a Ray cluster, set ray.address (or RAY_ADDRESS) and raise
# runners.num_env_runners. No observation normalisation (the SB3 config has it): RLlib's filter is not wired in.
# Budget: 100,000 env steps, 230 s of training (436 steps/s) on the 2-core CPU machine; committed as
# docs/results/reach_ppo_rllib (its newest checkpoint). Result: 95 % success in the training episodes from 79,000 steps
# on; eval.py on the run: 84 % over 100 deterministic episodes (95 % CI 75.6 to 89.9 %), 99 % stochastic.
# Needs the rllib extra: pip install -e ".[rllib]".
engine: rllib
env:
  id: MagBot/Reach-v0
  kwargs: {action_mode: gripper}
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
    fcnet_hiddens: [128, 128]
runners:
  num_env_runners: 2
  num_envs_per_env_runner: 2
total_timesteps: 100000
checkpoint_every_steps: 20000
eval:
  episodes: 20
seed: 0
