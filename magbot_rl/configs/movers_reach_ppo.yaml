# Reach with the three movers as agents (magbot_movers_v0), one PPO policy shared by the three (parameter
# sharing through SuperSuit). Steps count agent steps: three per env step.
# Not learned: the evaluation return per agent stayed at -95 to -115 per episode (standing still pays about -90)
# over 300,000 agent steps with log_std_init -0.5 (655 s) and 360,000 with -2.0 (stopped there), so
# movers_reach_sac is the committed result. (Those runs' logged successes predate a fix and read False whatever
# happened; their returns are right.) The Gymnasium Reach with mover actions (reach_ppo with
# env.kwargs.action_mode=movers) returned -102 after 40,000 steps too, where gripper actions reach 95 %: a mover's
# yaw moves 1 rad per full action and turns the gripper through the gears.
env:
  id: magbot_movers_v0
  kwargs: {task: reach}
  n_envs: 4
  vec_env: dummy
  normalize_observation: true
algorithm:
  name: PPO
  kwargs:
    n_steps: 256
    batch_size: 768
    n_epochs: 10
    gamma: 0.95
    gae_lambda: 0.95
    learning_rate: 0.0003
    ent_coef: 0.0
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -2.0  # mover yaw moves 1 rad per full action: exploration noise must be small
policies: {movers: [mover0, mover1, mover2]}
total_timesteps: 600000
eval:
  every_steps: 60000
  episodes: 20
checkpoint_every_steps: 60000
seed: 0
