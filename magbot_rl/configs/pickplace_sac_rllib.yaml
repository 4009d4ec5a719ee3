# PickPlace with SAC on Ray RLlib (engine: rllib, magbot_rl/rllib.py): its Dict observation (observation,
# achieved_goal, desired_goal) is flattened into one vector by Gymnasium's FlattenObservation in the env creator, and
# by eval.py the same way. RLlib has no HER: this is plain SAC on the dense reward, which the SB3 TQC + HER config
# (pickplace_her.yaml) did not learn in 40,000 steps either. Needs the rllib extra: pip install -e ".[rllib]".
engine: rllib
env:
  id: MagBot/PickPlace-v0
  kwargs: {action_mode: gripper}
algorithm:
  name: SAC
  training:
    gamma: 0.98
    actor_lr: 0.001
    critic_lr: 0.001
    alpha_lr: 0.001
    tau: 0.05
    train_batch_size_per_learner: 256
    num_steps_sampled_before_learning_starts: 2000
    replay_buffer_config: {type: EpisodeReplayBuffer, capacity: 200000}
  model:
    fcnet_hiddens: [256, 256]
runners:
  num_env_runners: 0
total_timesteps: 40000
checkpoint_every_steps: 20000
eval:
  episodes: 10
seed: 0
