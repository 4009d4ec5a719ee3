"""Evaluate a checkpoint or the scripted expert (not yet available: see the project's open issues)."""

import sys

if __name__ == "__main__":
    sys.exit(
        "eval.py is not yet available: the RL environments and the training tooling are still being built. "
        "Try the simulation demo meanwhile: python -m magbot_rl.demo"
    )
