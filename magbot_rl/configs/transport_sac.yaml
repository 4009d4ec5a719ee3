# Transport (carry the cube across two lanes of traffic) with SAC.
# Budget: 50,000 env steps, 2445 s on the 2-core CPU machine (three other trainings beside it).
# Result: eval.py on the run (its best model): 50 % success over 50 deterministic episodes (95 % CI 36.6 to 63.4 %),
# 4.05 s per success (the scripted expert: 100 %, 7.26 s); the failures are collisions with the traffic (0.50 per
# episode). Was committed as docs/results/transport_sac; removed when the observation gained the traffic's schedule.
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
