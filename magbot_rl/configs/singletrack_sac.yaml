# SingleTrack (through the one-tile corridor past an oncoming mover) with SAC.
# Budget: 40,000 env steps, 2107 s on the 2-core CPU machine (three other trainings beside it; 909 s with one).
# Was committed as docs/results/singletrack_sac; removed when the observation gained the departure time.
# Result: not learned in this budget: 0 % in every evaluation and 0 % over 50 deterministic episodes of eval.py,
# which end in the oncoming mover (1.00 mover-mover collisions per episode); the scripted expert: 100 %.
env:
  id: MagBot/SingleTrack-v0
  kwargs: {action_mode: gripper, corridor_tiles: 1}
algorithm:
  name: SAC
  kwargs:
    learning_starts: 2000
    gamma: 0.98
    buffer_size: 200000
  policy_kwargs:
    net_arch: [256, 256]
total_timesteps: 40000
eval:
  every_steps: 10000
  episodes: 10
checkpoint_every_steps: 20000
seed: 0
