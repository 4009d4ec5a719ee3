# Reach with PPO, the policy first cloned from the scripted expert's demonstrations (PPO has no replay buffer to
# pre-fill). Record them first (seeds 0 to 199, about 15 s):
#   python -m magbot_rl.demos record --env MagBot/Reach-v0 --episodes 200 --out demos/reach-expert-v0
env:
  id: MagBot/Reach-v0
  kwargs: {action_mode: gripper}
  n_envs: 4
  vec_env: dummy
  normalize_observation: true
algorithm:
  name: PPO
  kwargs:
    n_steps: 256
    batch_size: 256
    n_epochs: 10
    gamma: 0.95
    gae_lambda: 0.95
    learning_rate: 0.0003
    ent_coef: 0.0
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -0.5
demos:
  path: demos/reach-expert-v0
  prefill: false
  bc_epochs: 50
total_timesteps: 10000
eval:
  every_steps: 5000
  episodes: 20
checkpoint_every_steps: 20000
seed: 0
