# Reach with the three movers as agents (magbot_movers_v0), one SAC policy shared by the three (parameter sharing
# through SuperSuit). Steps count agent steps: three per env step (one env copy: three slots).
# Budget: 90,000 agent steps (30,000 env steps), 928 s on the 2-core CPU machine with a fleet training and the
# test suite beside it; committed as docs/results/movers_reach_sac.
# Result: 40 % team success in training's evaluation at 75,000 agent steps (its best/), 25 % at the end; eval.py
# on the run: 32 % over 50 deterministic episodes (95 % CI 20.8 to 45.8 %). Learning, not learned.
env:
  id: magbot_movers_v0
  kwargs: {task: reach}
  n_envs: 1
algorithm:
  name: SAC
  kwargs:
    learning_starts: 3000
    gamma: 0.95
    buffer_size: 300000
  policy_kwargs:
    net_arch: [256, 256]
policies: {movers: [mover0, mover1, mover2]}
total_timesteps: 90000
eval:
  every_steps: 15000
  episodes: 20
checkpoint_every_steps: 30000
seed: 0
