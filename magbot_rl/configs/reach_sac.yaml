# Reach with SAC (off-policy).
# Budget: 30,000 env steps, 1584 s on the 2-core CPU machine (three other trainings beside it; 679 s with one).
# Committed as docs/results/reach_sac.
# Result: 100 % success in evaluation from 20,000 steps on; eval.py on the run (its best model): 99 % over 100
# deterministic episodes (95 % CI 94.6 to 99.8 %). SAC needs about 3x PPO's wall time here: a gradient step per env step.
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
