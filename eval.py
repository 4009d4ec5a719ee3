"""Evaluate a checkpoint or the scripted expert: ``python eval.py RUN_DIR_or_CHECKPOINT [--episodes 100]
[--stochastic] [--seed N] [--video PATH.mp4] [--json PATH] [--plot PATH.png]``, or
``python eval.py --policy scripted --env ID``."""

import sys

if __name__ == "__main__":
    try:
        # importing magbot_rl chooses MUJOCO_GL for --video without a display; here, so that a Ctrl-C while it
        # loads is one line too
        from magbot_rl.evaluation import main

        sys.exit(main())
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        sys.exit(130)
