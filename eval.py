"""Evaluate a checkpoint or the scripted expert: ``python eval.py RUN_DIR_or_CHECKPOINT [--episodes 100]
[--stochastic] [--seed N] [--video PATH.mp4] [--json PATH] [--plot PATH.png]``, or
``python eval.py --policy scripted --env ID``."""

import sys

from magbot_rl.evaluation import main  # importing magbot_rl chooses MUJOCO_GL for --video without a display

if __name__ == "__main__":
    sys.exit(main())
