"""Fault benchmark: kill a short SAC training (SIGKILL, no warning) at random moments, resume it each time, and
count what survived. ``python benchmarks/bench_faults.py [--kills 10] [--total-timesteps 1500] [--seed 0]``.

The first ``--inside-saves`` kills wait for a checkpoint save to begin; the others land anywhere. Prints how many
resumes succeeded, how many kills landed inside a checkpoint save, and the transitions lost (the
final replay buffer against the run's step count; goal: every resume, 0 lost).
"""

from __future__ import annotations

import argparse
import pickle
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def start(arguments: list[str], log: Path) -> subprocess.Popen:
    """train.py with its stdout piped here and its stderr appended to ``log`` (never a full pipe)."""
    command = [sys.executable, str(ROOT / "train.py"), *arguments, "--no-progress", "--no-eval"]
    with open(log, "a") as errors:
        return subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=errors, text=True)


def monitor_steps(run_dir: Path) -> int:
    """Env steps of the finished training episodes in the run's monitor files."""
    total = 0
    for path in (run_dir / "monitor").glob("*.monitor.csv"):
        total += sum(int(line.split(",")[1]) for line in path.read_text().splitlines()[2:])
    return total


def wait_for_line(process: subprocess.Popen, prefix: str, timeout_s: float = 300) -> str | None:
    """The first stdout line starting with ``prefix`` (None if the process ends first)."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        line = process.stdout.readline()
        if not line:
            return None
        if line.startswith(prefix):
            return line.strip()
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=10)
    parser.add_argument("--total-timesteps", type=int, default=1500)
    parser.add_argument("--checkpoint-every", type=int, default=100)
    parser.add_argument("--buffer-size", type=int, default=100_000, help="larger: longer saves, more kills inside")
    parser.add_argument("--max-delay-s", type=float, default=6.0, help="kill within this long after the start")
    parser.add_argument(
        "--inside-saves",
        type=int,
        default=3,
        help="of the kills, this many wait for a checkpoint save to begin (the others are at random)",
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    root = Path(tempfile.mkdtemp(prefix="bench_faults-"))
    first = ["configs/reach_sac.yaml", "--set", f"total_timesteps={args.total_timesteps}", "--set",
             "eval.every_steps=0", "--set", "algorithm.kwargs.learning_starts=50", "--set",
             f"checkpoint_every_steps={args.checkpoint_every}", "--set",
             f"algorithm.kwargs.buffer_size={args.buffer_size}", "--run-dir", str(root)]  # fmt: skip
    run_dir, resumes, resumed, restarts, inside_save, finished_early = None, 0, 0, 0, 0, 0
    for kill in range(args.kills + 1):
        process = start(first if run_dir is None else ["--resume", str(run_dir)], root / "stderr.log")
        folder = wait_for_line(process, "run folder: ")
        if folder is None:
            print(f"attempt {kill}: train.py ended without a run folder:\n{(root / 'stderr.log').read_text()[-2000:]}")
            return 1
        run_dir = Path(folder.removeprefix("run folder: "))
        if kill > 0:
            resumes += 1
            line = wait_for_line(process, "resuming from ")
            resumed += line is not None
            restarts += line is not None and line.startswith("resuming from step 0")
        if kill == args.kills:  # the last one runs to the end
            process.communicate(timeout=1200)
            break
        time.sleep(rng.uniform(0.0, args.max_delay_s))
        if kill < args.inside_saves:  # wait for the next save to start writing
            while process.poll() is None and not any((run_dir / "checkpoints").glob(".tmp-*")):
                time.sleep(0.001)
        if process.poll() is not None:
            finished_early += 1
            break
        during_save = any((run_dir / "checkpoints").glob(".tmp-*"))
        process.send_signal(signal.SIGKILL)
        process.wait(60)
        inside_save += during_save
    final = max((run_dir / "checkpoints").glob("*_steps"), key=lambda p: int(p.name.split("_")[0]))
    steps = int(final.name.split("_")[0])
    with open(final / "replay_buffer.pkl", "rb") as file:  # the benchmark's own run
        buffer = pickle.load(file)
    transitions = int(buffer.size() * buffer.n_envs)
    print(f"run folder: {run_dir}")
    print(f"kills: {args.kills - finished_early} ({inside_save} while a checkpoint was being written); resumes: "
          f"{resumed} of {resumes} succeeded ({restarts} from step 0, killed before a first checkpoint); final exit "
          f"code {process.returncode}")  # fmt: skip
    print(f"transitions: {transitions} in the final replay buffer at step {steps} of {args.total_timesteps}: "
          f"{steps - transitions} lost")  # fmt: skip
    logged = monitor_steps(run_dir)
    print(f"monitor: {logged} steps in finished episodes (at most {steps}: episodes after a checkpoint are cut "
          f"on resume, never logged twice; an episode a kill cut short is not logged)")  # fmt: skip
    whole = resumed == resumes and transitions == steps == args.total_timesteps and logged <= steps
    return 0 if whole and process.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
