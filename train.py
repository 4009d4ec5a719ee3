"""Train a policy on a MagBot environment: ``python train.py [CONFIG.yaml] [--set key=value ...] [--seed N]
[--run-dir DIR] [--resume PATH]``. With no config it trains the default one (Reach with SAC)."""

import sys

from magbot_rl.training import main

if __name__ == "__main__":
    sys.exit(main())
