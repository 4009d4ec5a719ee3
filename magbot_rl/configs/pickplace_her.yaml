# PickPlace (the cube from one pedestal to the other) with TQC and HER, dense reward.
# Budget: 40,000 env steps (160 episodes), 2920 s on the 2-core CPU machine (three other trainings beside it).
# Result: not learned in this budget: 0 % success in every evaluation and 0 % over 50 deterministic episodes of
# eval.py (committed as docs/results/pickplace_her; the scripted expert: 100 %). Pick-and-place with HER usually needs 10^5 to 10^6 steps; untested here.
env:
  id: MagBot/PickPlace-v0
  kwargs: {action_mode: gripper}
algorithm:
  name: TQC
  kwargs:
    learning_starts: 2000
    gamma: 0.98
    batch_size: 256
    buffer_size: 200000
    learning_rate: 0.001
    tau: 0.05
  policy_kwargs:
    net_arch: [256, 256]
  her:
    n_sampled_goal: 4
    goal_selection_strategy: future
total_timesteps: 40000
eval:
  every_steps: 10000
  episodes: 10
checkpoint_every_steps: 20000
seed: 0
