# Reach with SAC on Ray RLlib (engine: rllib, magbot_rl/rllib.py): the same task, budget and network as
# reach_sac.yaml; the driver samples itself (runners.num_env_runners: 0) since SAC takes a gradient step per env
# step. Not trained to the end here: RLlib's SAC made 8.7 steps/s once learning (a gradient step per env step) on the
# 2-core CPU machine, so its 30,000 steps take about an hour (SB3's reach_sac: about 44 steps/s). Needs the rllib
# extra: pip install -e ".[rllib]".
engine: rllib
env:
  id: MagBot/Reach-v0
  kwargs: {action_mode: gripper}
algorithm:
  name: SAC
  training:
    gamma: 0.95
    actor_lr: 0.0003
    critic_lr: 0.0003
    alpha_lr: 0.0003
    tau: 0.005
    train_batch_size_per_learner: 256
    num_steps_sampled_before_learning_starts: 1000
    replay_buffer_config: {type: EpisodeReplayBuffer, capacity: 100000}
  model:
    fcnet_hiddens: [256, 256]
runners:
  num_env_runners: 0
total_timesteps: 30000
checkpoint_every_steps: 10000
eval:
  episodes: 20
seed: 0
