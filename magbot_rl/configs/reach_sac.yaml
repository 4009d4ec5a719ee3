# Reach with SAC (off-policy).
# Budget: 30,000 env steps, 1091 s on the 2-core CPU machine (with two or three other jobs beside it).
# Result: 100 % success in evaluation from 25,000 steps (885 s) on; eval.py on the run (best_model.zip): 98 % over 100
# deterministic episodes (95 % CI 93.0 to 99.4 %). SAC needs about 3x PPO's wall time here: a gradient step per env step.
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
