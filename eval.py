"""Evaluate a checkpoint or the scripted expert: ``python eval.py RUN_DIR_or_CHECKPOINT [--episodes 100]
[--deterministic] [--seed N] [--video PATH.mp4] [--json PATH] [--plot PATH.png]``, or
``python eval.py --policy scripted --env ID``."""

import os
import sys

if "--video" in sys.argv and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display (set before mujoco loads)

from magbot_rl.evaluation import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
