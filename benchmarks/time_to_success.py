"""Wall time a training run took to reach a success rate in its evaluations, read from its TensorBoard log.

For each run folder: the env steps and the wall seconds since the training env was made (the earliest
``t_start`` of its monitor files) at which ``eval/success_rate`` (SB3's EvalCallback, deterministic,
``eval.episodes`` episodes) first reached ``--target``, and the time to the log's last event.
Run: ``python benchmarks/time_to_success.py RUN_DIR [RUN_DIR ...] [--target 0.95]``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def first_success(run_dir: Path, target: float) -> tuple[int | None, float | None, float]:
    """``(env steps, wall s)`` of the first evaluation at or above ``target`` (None where none), and the wall
    seconds to the last event of the log, both from the monitors' start."""
    logs = sorted({p.parent for p in (run_dir / "tb").rglob("events.out.tfevents.*")})
    if not logs:
        raise SystemExit(f"{run_dir}: no TensorBoard log under {run_dir / 'tb'}")
    events = []
    for log in logs:
        accumulator = EventAccumulator(str(log))
        accumulator.Reload()
        for tag in accumulator.Tags()["scalars"]:
            events += [(e.wall_time, e.step, tag, e.value) for e in accumulator.Scalars(tag)]
    events.sort()
    monitors = sorted((run_dir / "monitor").glob("*.monitor.csv"))
    if not monitors:
        raise SystemExit(f"{run_dir}: no monitor file under {run_dir / 'monitor'}")
    start = min(json.loads(m.open().readline()[1:])["t_start"] for m in monitors)  # header: #{"t_start": ...}
    end = events[-1][0]
    for wall, step, tag, value in events:
        if tag == "eval/success_rate" and value >= target - 1e-6:  # logged as float32: 0.95 reads 0.9499999
            return step, wall - start, end - start
    return None, None, end - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--target", type=float, default=0.95)
    args = parser.parse_args()
    print(f"{'run':<60} {'steps':>8} {'wall s':>8} {'run s':>8}  (first evaluation with success >= {args.target})")
    for run in args.runs:
        steps, wall, total = first_success(run, args.target)
        reached = f"{steps:>8} {wall:>8.0f}" if steps is not None else f"{'never':>8} {'':>8}"
        print(f"{str(run):<60} {reached} {total:>8.0f}")


if __name__ == "__main__":
    main()
