# SingleTrack through the two-tile corridor (the oncoming mover passes beside the MagBot, so it need not wait)
# learned from the scripted expert as configs/singletrack_demos.yaml does: behaviour cloning on its demonstrations
# and DAgger rounds, no RL steps, cubic actions. Record the demonstrations first (seeds 0 to 99, about a minute):
#   python -m magbot_rl.demos record --env MagBot/SingleTrack-v0 \
#       --env-kwargs '{action_curve: cubic, corridor_tiles: 2}' --episodes 100 --noise-std 0.05 \
#       --out demos/singletrack2-cubic-v0
env:
  id: MagBot/SingleTrack-v0
  kwargs: {action_mode: gripper, action_curve: cubic, corridor_tiles: 2}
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
  path: demos/singletrack2-cubic-v0
  prefill: false  # no RL steps follow
  bc_epochs: 50
  dagger_rounds: 12
  dagger_episodes: 10
  dagger_epochs: 15
total_timesteps: 0
eval:
  every_steps: 2500
  episodes: 50
checkpoint_every_steps: 5000
seed: 0
