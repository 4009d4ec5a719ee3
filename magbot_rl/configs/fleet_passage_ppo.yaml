# Two MagBots going opposite ways through a two-tile corridor (magbot_fleet_v0, task passage), one PPO policy
# shared by both (parameter sharing through SuperSuit). Steps count agent steps: two per env step.
# Budget: 400,000 agent steps, 2076 s on the 2-core CPU machine (another training and the test suite beside it
# for part of it); committed as docs/results/fleet_passage_ppo.
# Result: not learned. eval.py on the run (its best model): 0 % of 20 team episodes, no collision in any; the
# MagBots keep apart, magbot0 travels most of its route (return 94 per episode) and magbot1 little (12), and
# neither parks in its bay within the 600 steps. The expert: 100 % of 50.
env:
  id: magbot_fleet_v0
  # A collision costs more than the whole route's progress (about 80): with the task's default of 1 the
  # MagBots learned to race head-on and collide, which paid about 39 (160,000 agent steps, no success).
  kwargs: {task: passage, n_magbots: 2, corridor_tiles: 2, w_collision: 100.0}
  n_envs: 4
  vec_env: dummy
  normalize_observation: true
algorithm:
  name: PPO
  kwargs:
    n_steps: 512
    batch_size: 1024
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    learning_rate: 0.0003
    ent_coef: 0.0
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -0.5
policies: {magbots: [magbot0, magbot1]}
total_timesteps: 400000
eval:
  every_steps: 80000
  episodes: 5
checkpoint_every_steps: 80000
seed: 0
