# Reach with SAC: the default config (python train.py).
# Budget and result on the 2-core CPU machine: see README "Training results" (command: python train.py).
env:
  id: MagBot/Reach-v0
  kwargs: {action_mode: gripper}
algorithm:
  name: SAC
  kwargs:
    learning_starts: 1000
    gamma: 0.95
    buffer_size: 100000
  policy_kwargs:
    net_arch: [256, 256]
total_timesteps: 30000
eval:
  every_steps: 5000
  episodes: 20
checkpoint_every_steps: 10000
seed: 0
