"""Train a policy on a MagBot environment: ``python train.py [CONFIG.yaml] [--set key=value ...] [--seed N]
[--run-dir DIR] [--resume PATH] [--no-eval]``. With no config it trains the default one, ``configs/reach_ppo.yaml``
(Reach with PPO), then evaluates the finished run and prints where its metrics, learning curves and video are."""

import sys

from magbot_rl.training import main

if __name__ == "__main__":
    sys.exit(main())
