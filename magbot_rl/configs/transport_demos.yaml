# Transport (carry the held cube across two lanes of traffic) learned from the scripted expert: behaviour cloning
# on its demonstrations and DAgger rounds (25 of 20 episodes), no RL steps (SAC gives the policy its form), cubic actions, as
# configs/pickplace_demos.yaml. Record the demonstrations first (seeds 0 to 149, about 3 minutes):
#   python -m magbot_rl.demos record --env MagBot/Transport-v0 --env-kwargs '{action_curve: cubic}' \
#       --episodes 150 --noise-std 0.05 --out demos/transport-cubic-v0
env:
  id: MagBot/Transport-v0
  kwargs: {action_mode: gripper, action_curve: cubic}
  normalize_observation: true
algorithm:
  name: SAC
  kwargs:
    learning_starts: 1000
    gamma: 0.98
    buffer_size: 20000
  policy_kwargs:
    net_arch: [256, 256]
demos:
  path: demos/transport-cubic-v0
  prefill: false  # no RL steps follow
  bc_epochs: 50
  dagger_rounds: 25
  dagger_episodes: 20
  dagger_epochs: 15
total_timesteps: 0
eval:
  every_steps: 2500
  episodes: 50
checkpoint_every_steps: 5000
seed: 0
