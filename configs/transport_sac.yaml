# Transport (carry the cube across two lanes of traffic) with SAC.
# Budget and result on the 2-core CPU machine: see README "Training results".
env:
  id: MagBot/Transport-v0
  kwargs: {action_mode: gripper}
algorithm:
  name: SAC
  kwargs:
    learning_starts: 2000
    gamma: 0.98
    buffer_size: 200000
  policy_kwargs:
    net_arch: [256, 256]
total_timesteps: 50000
eval:
  every_steps: 10000
  episodes: 10
checkpoint_every_steps: 20000
seed: 0
