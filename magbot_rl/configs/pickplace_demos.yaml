# PickPlace learned from the scripted expert: behaviour cloning on its demonstrations, then DAgger rounds (the
# policy acts, the expert labels what it sees, the policy is cloned again); no RL steps: TQC only gives the
# policy its form, and TQC fine-tuning from the cloned policy was tried and lost it (see total_timesteps).
# Cubic actions (action_curve: cubic) give the grasp's last millimetres the resolution that a cloned policy
# needs: the pads clear the cube by 0.5 mm a side, 1/40 of a linear full step.
# Record the demonstrations first (seeds 0 to 299, about 2 minutes; action noise 0.05 visits states off the
# expert's path, the labels stay the expert's):
#   python -m magbot_rl.demos record --env MagBot/PickPlace-v0 --env-kwargs '{action_curve: cubic}' --episodes 300 \
#       --noise-std 0.05 --out demos/pickplace-cubic-v0
env:
  id: MagBot/PickPlace-v0
  kwargs: {action_mode: gripper, action_curve: cubic}
  normalize_observation: true
algorithm:
  name: TQC
  kwargs:
    learning_starts: 250
    gamma: 0.98
    batch_size: 256
    buffer_size: 20000
    learning_rate: 0.001
    tau: 0.05
  policy_kwargs:
    net_arch: [256, 256]
  her:
    n_sampled_goal: 4
    goal_selection_strategy: future
demos:
  path: demos/pickplace-cubic-v0
  prefill: false  # no RL steps follow (total_timesteps: 0)
  bc_epochs: 100
  dagger_rounds: 20
  dagger_episodes: 20
  dagger_epochs: 20
total_timesteps: 0  # TQC fine-tuning from the cloned policy lost it: 95 % -> 0 % within 2,500 steps
eval:
  every_steps: 2500
  episodes: 50
checkpoint_every_steps: 5000
seed: 0
