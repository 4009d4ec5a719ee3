"""Train a policy on a MagBot environment: ``python train.py [CONFIG.yaml] [--set key=value ...] [--seed N]
[--run-dir DIR] [--resume PATH] [--no-eval]``. With no config it trains the default one, ``configs/reach_ppo.yaml``
(Reach with PPO), then evaluates the finished run and prints where its metrics, learning curves and video are."""

import sys

if __name__ == "__main__":
    try:
        from magbot_rl.training import main  # imported here: a Ctrl-C while it loads (a second or two) is one line too

        sys.exit(main())
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        sys.exit(130)
