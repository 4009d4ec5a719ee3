# The three movers of one MagBot as PettingZoo agents (magbot_movers_v0, reach), one PPO policy shared by all three
# on Ray RLlib (engine: rllib, magbot_rl/rllib.py) through RLlib's ParallelPettingZooEnv; as movers_reach_ppo.yaml
# but without observation normalisation. total_timesteps counts env steps here (the SB3 engine counts agent steps:
# three per env step). Needs the rllib extra: pip install -e ".[rllib]".
engine: rllib
env:
  id: magbot_movers_v0
  kwargs: {task: reach}
algorithm:
  name: PPO
  training:
    train_batch_size_per_learner: 1024
    minibatch_size: 256
    num_epochs: 10
    gamma: 0.95
    lambda_: 0.95
    lr: 0.0003
  model:
    fcnet_hiddens: [128, 128]
runners:
  num_env_runners: 2
total_timesteps: 200000
checkpoint_every_steps: 20000
eval:
  episodes: 20
seed: 0
