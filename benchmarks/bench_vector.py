"""Speed of the vector envs: env steps per second of the native vector env (envs/vector.py) beside Gymnasium's
SyncVectorEnv and AsyncVectorEnv, for N envs of one task.

Every vectoriser steps the same seeded random actions (episode ends and autoresets included). The timings are
interleaved: each repeat times every vectoriser in turn for ``--steps`` vector steps, so that all of them share the
machine's load of the moment; the table gives the medians over the repeats of the rates and of the ratios to Sync
in the same repeat. A second table gives the native env's scaling with its physics threads at one N. The last lines:
the physics alone of N envs run side by side in C threads against one after the other, and the same for MuJoCo's
own threaded rollout, with no Python at all (the machine's own ceilings for any threaded vector env); the cost of
batching one step's infos; and the parts of one env's step (what runs in Python, one env after the other, and the
physics, which runs in the pool), which bound the native env's speed-up on C cores to (python + physics) /
max(python, (python + physics') / C), physics' the physics' core time when C threads run it side by side
(:func:`speed_up_bound`).
Run: ``python benchmarks/bench_vector.py [--task MagBot/Reach-v0] [--sizes 1 2 4 8 16] [--steps 50] [--repeats 3]``;
``--added-work``: only the ratio at ``--threads-at`` with Python (GIL held) or C (GIL released) work added to every
env step of both vectorisers (:func:`extra_work`), what moves the ratio; ``--timeline``: only where the native env's
step time goes at ``--threads-at`` (:func:`timeline`).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import os
import statistics
import time

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the MagBot ids)
from envs.vector import default_threads


def make(task: str, kind: str, n: int, threads: int | None = None):
    if kind == "native":
        return gym.make_vec(task, n, vectorization_mode="vector_entry_point", num_threads=threads)
    return gym.make_vec(task, n, vectorization_mode=kind)


def steps_per_second(vector, actions: np.ndarray) -> float:
    """Env steps per second (vector steps times N) over ``actions`` ``(steps, N, A)``."""
    begin = time.perf_counter()
    for action in actions:
        vector.step(action)
    return actions.shape[0] * vector.num_envs / (time.perf_counter() - begin)


def measure(task: str, makers: dict, steps: int, repeats: int) -> tuple[dict[str, float], dict[str, float]]:
    """Per vectoriser (label -> factory), timed in turn in each repeat: the median env steps per second, and the
    median over the repeats of its ratio to the last vectoriser's rate in the same repeat (paired, so that both
    share the machine's speed of the moment)."""
    vectors = {label: factory() for label, factory in makers.items()}
    rng = np.random.default_rng(0)
    space = next(iter(vectors.values())).action_space
    for vector in vectors.values():
        vector.reset(seed=0)
        vector.step(rng.uniform(-1, 1, space.shape).astype(np.float32))  # warm-up (first-step checks)
    rates = {label: [] for label in vectors}
    for _ in range(repeats):
        actions = rng.uniform(-1, 1, (steps, *space.shape)).astype(np.float32)
        for label, vector in vectors.items():
            rates[label].append(steps_per_second(vector, actions))
    for vector in vectors.values():
        vector.close()
    base = rates[list(vectors)[-1]]
    ratios = {label: statistics.median(np.array(values) / np.array(base)) for label, values in rates.items()}
    return {label: statistics.median(values) for label, values in rates.items()}, ratios


def step_parts(task: str, steps: int) -> dict[str, float]:
    """Milliseconds per step of one env's parts, over ``steps`` seeded random steps (the first 20 not counted)."""
    env = gym.make(task).unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    parts = np.zeros(4)
    for k in range(steps + 20):
        t0 = time.perf_counter()
        report = env._command(rng.uniform(-1, 1, env.action_space.shape))
        t1 = time.perf_counter()
        env.sim.begin_period()
        t2 = time.perf_counter()
        env.sim.run_period()
        t3 = time.perf_counter()
        _, _, terminated, truncated, _ = env._outcome(report, env.sim.finish_period())
        t4 = time.perf_counter()
        if k >= 20:
            parts += np.diff([t0, t1, t2, t3, t4])
        if terminated or truncated:
            env.reset()
    return dict(zip(("command", "plan", "physics", "outcome"), parts / steps * 1e3))


def speed_up_bound(python_ms: float, physics_ms: float, cores: int, physics_speed_up: float) -> float:
    """The most a threaded vector env can beat SyncVectorEnv by, whose env step is ``python_ms + physics_ms``: its
    Python runs in one thread at a time, its physics on ``cores`` threads at ``physics_speed_up`` times the speed
    of one (``cores`` where the threads do not slow each other)."""
    threaded_physics_ms = physics_ms * cores / physics_speed_up  # core-milliseconds of physics per env step
    return (python_ms + physics_ms) / max(python_ms, (python_ms + threaded_physics_ms) / cores)


def physics_ceiling(task: str, n: int, threads: int, repeats: int) -> float:
    """Speed-up of running ``n`` envs' periods (the C physics alone, nothing in Python between them) in ``threads``
    threads over running them one after the other; median over ``repeats`` rounds of 10 periods each."""
    from concurrent.futures import ThreadPoolExecutor

    vector = make(task, "native", n, 0)
    vector.reset(seed=0)
    sims = [env.sim for env in vector.envs]
    for sim in sims:
        sim.begin_period()  # each then reruns this one period from its start state
    ratios = []
    with ThreadPoolExecutor(threads) as pool:
        for _ in range(repeats):
            begin = time.perf_counter()
            for _ in range(10):
                for sim in sims:
                    sim.run_period()
            serial = time.perf_counter() - begin
            begin = time.perf_counter()
            for _ in range(10):
                list(pool.map(lambda sim: sim.run_period(), sims))
            ratios.append(serial / (time.perf_counter() - begin))
    vector.close()
    return statistics.median(ratios)


def rollout_ceiling(task: str, n: int, threads: int, repeats: int) -> list[float]:
    """Speed-ups of MuJoCo's own threaded rollout (``mujoco.rollout`` with ``threads`` C++ threads, no Python
    at all between steps) over the same rollout in one thread: ``n`` copies of the task's start state, 400 steps of
    held controls each; one ratio per repeat, each pair timed back to back. What this machine gives any threaded
    physics: a vector env over the same physics cannot beat SyncVectorEnv by more than this unless it does less work
    per env step."""
    import mujoco
    from mujoco import rollout

    env = gym.make(task).unwrapped
    env.reset(seed=0)
    model, spec = env.sim.model, mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, env.sim.data, start, spec)
    starts, controls = np.tile(start, (n, 1)), np.tile(env.sim.data.ctrl, (n, 400, 1))
    ratios = []
    with rollout.Rollout(nthread=0) as serial, rollout.Rollout(nthread=threads) as pooled:
        datas = [mujoco.MjData(model) for _ in range(threads)]
        for _ in range(repeats):
            begin = time.perf_counter()
            serial.rollout([model] * n, datas[:1], starts, controls)
            one = time.perf_counter() - begin
            begin = time.perf_counter()
            pooled.rollout([model] * n, datas, starts, controls, chunk_size=1)
            ratios.append(one / (time.perf_counter() - begin))
    env.close()
    return ratios


def info_batching(task: str, n: int, repeats: int) -> tuple[float, float]:
    """Microseconds to batch ``n`` step infos of ``task`` (seeded random steps) with Gymnasium's
    ``VectorEnv._add_info``, env after env as SyncVectorEnv does, and with :func:`envs.vector.batched_infos`, as the
    native env does: the medians of ``repeats`` rounds of 200, timed in turn."""
    from envs.vector import batched_infos

    env = gym.make(task)
    env.reset(seed=0)
    env.action_space.seed(0)
    infos = [env.step(env.action_space.sample())[-1] for _ in range(n)]
    sync = gym.vector.SyncVectorEnv([lambda: env])
    sync.num_envs = n  # _add_info reads only num_envs
    gymnasium_s, native_s = [], []
    for _ in range(repeats):
        begin = time.perf_counter()
        for _ in range(200):
            batched: dict = {}
            for i, info in enumerate(infos):
                batched = sync._add_info(batched, info, i)
        gymnasium_s.append(time.perf_counter() - begin)
        begin = time.perf_counter()
        for _ in range(200):
            batched_infos(infos, n)
        native_s.append(time.perf_counter() - begin)
    env.close()
    return statistics.median(gymnasium_s) / 200 * 1e6, statistics.median(native_s) / 200 * 1e6


def timeline(task: str, n: int, steps: int) -> dict[str, float]:
    """Where a native vector step's time goes at N = ``n`` (default threads), from ``run_period`` timed in every
    thread over ``steps`` seeded random steps (the first 5 not counted): medians, in ms, of the step, of when the
    workers' first period starts, of how long they idle after their last, of their first period's wall and CPU time
    (the CPU time of the thread: what is left is waiting, for the GIL or the core) against their later periods',
    and of the calling thread's physics per step."""
    import threading

    from magbot_rl.sim.simulation import Simulation

    run, records = Simulation.run_period, []

    def timed(sim, *args):
        begin, cpu = time.perf_counter(), time.thread_time()
        run(sim, *args)
        records.append((threading.get_ident(), begin, time.perf_counter(), time.thread_time() - cpu))

    vector = make(task, "native", n)
    vector.reset(seed=0)
    rng = np.random.default_rng(0)
    caller, rows = threading.get_ident(), []
    Simulation.run_period = timed
    try:
        for k in range(steps + 5):
            records.clear()
            begin = time.perf_counter()
            vector.step(rng.uniform(-1, 1, vector.action_space.shape).astype(np.float32))
            end = time.perf_counter()
            worker = [r for r in records if r[0] != caller]
            if k < 5 or not worker:
                continue
            later = [r[2] - r[1] for r in worker[1:]] or [np.nan]
            rows.append([end - begin, worker[0][1] - begin, end - max(r[2] for r in worker),
                         worker[0][2] - worker[0][1], worker[0][3], statistics.median(later),
                         sum(r[2] - r[1] for r in records if r[0] == caller)])  # fmt: skip
    finally:
        Simulation.run_period = run
        vector.close()
    names = ("step", "first_start", "idle_at_end", "first_wall", "first_cpu", "later_wall", "caller_physics")
    return dict(zip(names, np.nanmedian(np.array(rows), axis=0) * 1e3))


@contextlib.contextmanager
def extra_work(python_us: float = 0.0, c_us: float = 0.0):
    """Every env step, in every vectoriser of this process, does ``python_us`` more of Python holding the GIL (a
    busy loop before its command) and ``c_us`` more of C with the GIL released (SHA-256 of a buffer after its
    period's physics, sized by a timing of the hash)."""
    from envs.magbot_env import MagBotEnv
    from magbot_rl.sim.simulation import Simulation

    command, run = MagBotEnv._command, Simulation.run_period
    blob = memoryview(b"x" * (16 << 20))
    begin = time.perf_counter()
    hashlib.sha256(blob)
    size = int(len(blob) * c_us * 1e-6 / (time.perf_counter() - begin))

    def slower_command(env, action, checked=False):
        end = time.perf_counter() + python_us * 1e-6
        while time.perf_counter() < end:
            pass
        return command(env, action, checked)

    def slower_run(sim, start=0, stop=None):
        run(sim, start, stop)
        if size and stop in (None, sim.steps_per_period):  # once a period, after its last part
            hashlib.sha256(blob[:size])  # releases the GIL for buffers over 2 kB

    MagBotEnv._command, Simulation.run_period = slower_command, slower_run
    try:
        yield
    finally:
        MagBotEnv._command, Simulation.run_period = command, run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="MagBot/Reach-v0")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    parser.add_argument("--steps", type=int, default=50, help="vector steps per timing")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads-at", type=int, default=8, help="N of the thread-scaling table")
    parser.add_argument("--timeline", action="store_true", help="only this: where a native step's time goes")
    parser.add_argument(
        "--added-work",
        action="store_true",
        help="only this: native/sync at --threads-at with Python or C work added to every env step",
    )
    args = parser.parse_args()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    if args.timeline:
        n, parts = args.threads_at, timeline(args.task, args.threads_at, 20 * args.steps)
        print(f"{args.task}, N = {n}, {cores} cores, {default_threads(n)} worker(s); medians over {20 * args.steps} "
              f"steps, ms: step {parts['step']:.3f}; the workers' first period starts at {parts['first_start']:.3f} "
              f"and takes {parts['first_wall']:.3f} ({parts['first_cpu']:.3f} of CPU), their later ones "
              f"{parts['later_wall']:.3f}; they idle {parts['idle_at_end']:.3f} after their last; the calling "
              f"thread's physics {parts['caller_physics']:.3f}")  # fmt: skip
        return
    if args.added_work:
        n = args.threads_at
        print(f"{args.task}, N = {n}, {cores} cores: native/sync with work added to every env step of both "
              f"(median of {args.repeats} paired ratios of {args.steps} vector steps)")  # fmt: skip
        for label, python_us, c_us in (("none", 0, 0), ("Python +100 us", 100, 0), ("Python +200 us", 200, 0),
                                       ("C +300 us", 0, 300), ("C +600 us", 0, 600)):  # fmt: skip
            with extra_work(python_us, c_us):
                makers = {kind: (lambda kind=kind: make(args.task, kind, n)) for kind in ("native", "sync")}
                _, ratio = measure(args.task, makers, args.steps, args.repeats)
            print(f"  {label:>15} {ratio['native']:>6.2f}", flush=True)
        return
    print(f"{args.task}, {cores} cores; env steps per second (median of {args.repeats} x {args.steps} vector steps)")
    print(f"{'N':>3} {'native':>8} {'sync':>8} {'async':>8} {'native/sync':>12} {'async/sync':>11}  native threads")
    for n in args.sizes:
        makers = {kind: (lambda kind=kind, n=n: make(args.task, kind, n)) for kind in ("native", "async", "sync")}
        rate, ratio = measure(args.task, makers, args.steps, args.repeats)
        print(f"{n:>3} {rate['native']:>8.0f} {rate['sync']:>8.0f} {rate['async']:>8.0f} "
              f"{ratio['native']:>12.2f} {ratio['async']:>11.2f}  {default_threads(n)}", flush=True)  # fmt: skip
    n = args.threads_at
    threads = sorted({0, 1, 2, cores, 2 * cores} - {None})
    makers = {f"{t}": (lambda t=t: make(args.task, "native", n, t)) for t in threads}
    makers["sync"] = lambda: make(args.task, "sync", n)
    rate, ratio = measure(args.task, makers, args.steps, args.repeats)
    print(f"\nnative env at N = {n} by physics threads (0: in the calling thread); env steps per second, ratio to sync")
    for label in makers:
        print(f"  {label:>5} {rate[label]:>8.0f} {ratio[label]:>6.2f}")
    parts = step_parts(args.task, 20 * args.steps)
    python_ms = parts["command"] + parts["plan"] + parts["outcome"]
    ceiling = physics_ceiling(args.task, n, cores, args.repeats)
    # The bound with the physics as fast as one core and with it as fast as it runs in threads (measured just now).
    bounds = [speed_up_bound(python_ms, parts["physics"], cores, speed_up) for speed_up in (cores, ceiling)]
    print(f"\nthe physics alone of {n} envs in {cores} threads: {ceiling:.2f}x one after the other")
    pure = rollout_ceiling(args.task, n, cores, max(args.repeats, 5))
    print(
        f"MuJoCo's own threaded rollout, {n} rollouts in {cores} C++ threads, no Python: "
        f"{statistics.median(pure):.2f}x one thread (median of {len(pure)}; {min(pure):.2f} to {max(pure):.2f})"
    )
    gymnasium_us, native_us = info_batching(args.task, n, max(args.repeats, 5))
    print(f"one step's infos of {n} envs batched: _add_info {gymnasium_us:.0f} us, batched_infos {native_us:.0f} us")
    print(
        f"one env's step, ms: action and command {parts['command']:.3f}, plan {parts['plan']:.3f}, physics "
        f"{parts['physics']:.3f}, outcome {parts['outcome']:.3f}; Python {python_ms:.3f} "
        f"({python_ms / (python_ms + parts['physics']):.0%}): the native env's bound on {cores} cores "
        f"{bounds[0]:.2f}x, {bounds[1]:.2f}x with the physics at its threaded speed ({ceiling:.2f}x on {cores} threads)"
    )


if __name__ == "__main__":
    main()
