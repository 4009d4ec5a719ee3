"""The native vector env: N MagBot envs of one task stepped together, the physics of each running beside the
Python of the others.

``gymnasium.make_vec("MagBot/Reach-v0", num_envs=8)`` builds it (``vectorization_mode="vector_entry_point"``, the
default for these ids). One step: every env's action is checked and clipped first, the batch at once (one
``ValueError`` names the env and changes nothing), then each env in turn plans its period in Python and hands its
physics (``mujoco.rollout``, which releases the GIL) to a thread pool, so that the 40 physics steps of the first
envs run while the later ones plan; the calling thread hands the first period to each idle worker (it waits until
the worker has it: otherwise the worker waits for the GIL). Then it reads each env's outcome as soon as its period
has run (and puts its info into the step's batch at once) and, where none is ready, takes back a period no worker
has started and runs it in parts of :data:`PART_STEPS`, looking at the others between parts; a worker gone idle
while an outcome waits gets the rest of that period. Each env keeps its own ``MjData``, and a period in parts gives
what one call gives (``Simulation.run_period``), so the results are bit-identical to
:class:`gymnasium.vector.SyncVectorEnv` over ``gymnasium.make`` of the same id on the same seeds: autoreset
(all three :class:`~gymnasium.vector.AutoresetMode`), the time limit, ``final_obs`` / ``final_info`` and the
batched infos included (tests/test_vector.py checks this step by step).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

from envs.magbot_env import MagBotEnv, MagBotGoalEnv
from magbot_rl.control.action_maps import validated_action
from magbot_rl.tasks import TASKS

Step = tuple  # (observation, reward, terminated, truncated, info) of one env
PART_STEPS = 20  # physics steps the calling thread runs between looks at the other envs (half a 40 ms period)


def default_threads(num_envs: int) -> int:
    """Physics threads by default: one per core the process may use but one (the calling thread runs physics
    too), at most one per env but one."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(0, min(num_envs - 1, cores - 1))


def _count(name: str, value, low: int, none_allowed: bool = False) -> int | None:
    """``value`` as an int of at least ``low`` (or None where allowed); ValueError naming ``name`` otherwise."""
    if value is None and none_allowed:
        return None
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer) or value < low:
        allowed = f"{'None or ' if none_allowed else ''}an integer >= {low}"
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return int(value)


def _array_kind(value) -> bool:
    """Whether Gymnasium batches an info value of this kind in a typed array (else in an object array)."""
    return type(value) in (int, float, bool) or isinstance(value, np.number | np.ndarray)


def batched_infos(infos: Sequence[dict | None], num_envs: int) -> dict:
    """The envs' infos (None: an env with none) batched as Gymnasium's ``VectorEnv._add_info`` batches them one
    env after another: per key (nested dicts recursively) an array of ``num_envs`` whose type the first env holding
    the key decides (``final_obs`` always an object array), and a bool mask ``_<key>`` of the envs holding it.
    ``ValueError`` where a key holds a dict in some envs and not in others (which Gymnasium batches inconsistently)."""
    present = [(i, info) for i, info in enumerate(infos) if info]
    batched: dict = {}
    for key in dict.fromkeys(k for _, info in present for k in info):
        holders = [(i, info[key]) for i, info in present if key in info]
        first = holders[0][1]
        kinds = {isinstance(value, dict) for _, value in holders}
        if len(kinds) > 1 and key != "final_obs":
            raise ValueError(f"info key {key!r} holds a dict in some envs and not in others: one kind per key")
        if isinstance(first, dict) and key != "final_obs":
            nested = [None] * num_envs
            for i, value in holders:
                nested[i] = value
            array = batched_infos(nested, num_envs)
        else:
            if key == "final_obs" or not _array_kind(first):
                array = np.full(num_envs, None, dtype=object)
            elif isinstance(first, np.ndarray):
                array = np.zeros((num_envs, *first.shape), dtype=first.dtype)
            else:
                array = np.zeros(num_envs, dtype=type(first))
            for i, value in holders:
                array[i] = value
        mask = np.zeros(num_envs, dtype=np.bool_)
        mask[[i for i, _ in holders]] = True
        batched[key], batched[f"_{key}"] = array, mask
    return batched


def _layout(info: dict) -> tuple:
    """The keys of ``info`` in order with how :func:`batched_infos` batches each, when every env's info is like
    this one: ``(key, "nested", layout)``, ``(key, "object", None)`` or ``(key, "array", (type, shape, dtype))``."""
    layout = []
    for key, value in info.items():
        if isinstance(value, dict) and key != "final_obs":
            layout.append((key, "nested", _layout(value)))
        elif key == "final_obs" or not _array_kind(value):
            layout.append((key, "object", None))
        elif isinstance(value, np.ndarray):
            layout.append((key, "array", (np.ndarray, value.shape, value.dtype)))
        else:
            layout.append((key, "array", (type(value), (), type(value))))
    return tuple(layout)


def _allocate(layout: tuple, num_envs: int) -> list:
    """Empty arrays for ``num_envs`` infos of ``layout`` (lists of them for nested dicts)."""
    arrays = []
    for _, kind, extra in layout:
        if kind == "nested":
            arrays.append(_allocate(extra, num_envs))
        elif kind == "object":
            arrays.append(np.full(num_envs, None, dtype=object))
        else:
            arrays.append(np.zeros((num_envs, *extra[1]), dtype=extra[2]))
    return arrays


def _copied(arrays: list) -> list:
    return [_copied(a) if isinstance(a, list) else a.copy() for a in arrays]


def _fill(layout: tuple, info: dict, i: int, arrays: list) -> bool:
    """Put env ``i``'s ``info`` into ``arrays``; False (arrays partly filled) where it is not of ``layout``: other
    keys, order or value types, or for env 0 (whose values decide the kinds) another kind."""
    if len(info) != len(layout):
        return False
    for (key, kind, extra), (name, value), array in zip(layout, info.items(), arrays):
        if name != key:
            return False
        if kind == "nested":
            if type(value) is not dict or not _fill(extra, value, i, array):
                return False
        elif kind == "object":
            if isinstance(value, dict) and key != "final_obs":
                return False
            if i == 0 and key != "final_obs" and _array_kind(value):
                return False
            array[i] = value
        else:
            kind_type, shape, dtype = extra
            if type(value) is not kind_type:
                return False
            if kind_type is np.ndarray and (value.shape, value.dtype) != (shape, dtype):
                return False
            array[i] = value
    return True


def _assemble(layout: tuple, arrays: list, present: np.ndarray) -> dict:
    """The batched infos of ``arrays``, every env holding every key (``present``: all True)."""
    batched: dict = {}
    for (key, kind, extra), array in zip(layout, arrays):
        batched[key] = _assemble(extra, array, present) if kind == "nested" else array
        batched[f"_{key}"] = present.copy()
    return batched


class InfoBatcher:
    """One step's infos batched env by env as they come, to what :func:`batched_infos` gives for them all: on a
    layout (keys, kinds, types: env 0's info of the last step that fell back), each env's info fills preallocated
    arrays as soon as it is read, so that little is left to do once the last env's is. Where an info is off the
    layout (other keys or types, as in a step where an env resets), the step falls back to :func:`batched_infos`
    and takes its env 0's info as the next layout."""

    def __init__(self, num_envs: int) -> None:
        self.num_envs = num_envs
        self._layout: tuple | None = None
        self._blank: list = []  # empty arrays of the layout, copied for each step
        self._present = np.ones(num_envs, dtype=np.bool_)
        self.begin()

    def begin(self) -> None:
        """Start a step."""
        self._infos: list[dict | None] = [None] * self.num_envs
        self._arrays = None if self._layout is None else _copied(self._blank)
        self._added = 0

    def add(self, i: int, info: dict | None) -> None:
        """Env ``i``'s info of this step."""
        self._infos[i] = info
        self._added += 1
        if self._arrays is not None and not (info and _fill(self._layout, info, i, self._arrays)):
            self._arrays = None

    def result(self) -> dict:
        """The step's infos batched (every env added)."""
        if self._arrays is not None and self._added == self.num_envs:
            return _assemble(self._layout, self._arrays, self._present)
        first = self._infos[0]
        self._layout = _layout(first) if first else None  # the next steps' fast path, where the envs' infos match
        self._blank = _allocate(self._layout, self.num_envs) if first else []
        return batched_infos(self._infos, self.num_envs)


def _run_taken(sim, start: int, taken: threading.Event | None) -> None:
    """``sim``'s period from physics step ``start`` in a worker, which first sets ``taken``."""
    if taken is not None:
        taken.set()
    sim.run_period(start)


class _Here(Future):
    """The future of a period the calling thread runs itself (in parts): done once it has run to its end."""


class MagBotVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` copies of ``MagBotEnv(task, **env_kwargs)`` stepped together (see the module docstring).

    ``max_episode_steps``: the time limit (``gymnasium.make_vec`` passes the id's); ``num_threads``: physics
    threads beside the calling thread, which runs physics too (default :func:`default_threads`; 0: the calling
    thread alone);
    ``autoreset_mode`` as :class:`~gymnasium.vector.SyncVectorEnv`'s; ``copy`` accepted as its, though every step's
    observations come in a new batch either way (no later step writes to it).
    """

    def __init__(
        self,
        num_envs: int,
        task: str,
        max_episode_steps: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        copy: bool = True,
        **env_kwargs,
    ) -> None:
        num_envs = _count("num_envs", num_envs, 1)
        max_episode_steps = _count("max_episode_steps", max_episode_steps, 1, none_allowed=True)
        threads = _count("num_threads", num_threads, 0, none_allowed=True)
        modes = [m.value for m in AutoresetMode]
        if str(getattr(autoreset_mode, "value", autoreset_mode)) not in modes:
            raise ValueError(f"autoreset_mode must be one of {modes}, got {autoreset_mode!r}")
        if not isinstance(copy, bool | np.bool_):
            raise ValueError(f"copy must be True or False, got {copy!r}")
        goal = {t.name: t.goal_conditioned for t in TASKS}.get(task, False)
        env_class = MagBotGoalEnv if goal else MagBotEnv
        self.envs: list[MagBotEnv] = [env_class(task, **env_kwargs) for _ in range(num_envs)]
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.autoreset_mode = AutoresetMode(getattr(autoreset_mode, "value", autoreset_mode))
        self.num_threads = default_threads(num_envs) if threads is None else threads
        self.copy = bool(copy)
        first = self.envs[0]
        self.metadata = {**first.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = first.render_mode
        self.single_observation_space, self.single_action_space = first.observation_space, first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._pool = self._new_pool()
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)  # steps since each env's reset (the time limit)
        self._ended = np.zeros(self.num_envs, dtype=bool)  # ended in the last step and not reset since
        self._started = np.zeros(self.num_envs, dtype=bool)  # reset at least once
        blank = create_empty_array(self.single_observation_space, self.num_envs, fn=np.zeros)
        self._observations = list(gym.vector.utils.iterate(self.observation_space, blank))  # each env's last
        self._info_batcher = InfoBatcher(self.num_envs)

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Reset the envs (``options["reset_mask"]``: only those), seeds as SyncVectorEnv's: an int ``s`` gives env
        ``i`` the seed ``s + i``."""
        seeds = self._seeds(seed)
        options = dict(options) if options is not None else None
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = options.pop("reset_mask")
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_):
                raise TypeError(f"options['reset_mask'] must be a numpy array of dtype bool, got {mask!r}")
            if mask.shape != (self.num_envs,):
                raise ValueError(f"options['reset_mask'] must have shape ({self.num_envs},), got {mask.shape}")
            if not mask.any():
                raise ValueError("options['reset_mask'] must be True for at least one env")
        infos: list[dict | None] = [None] * self.num_envs
        observations = list(self._observations)  # the envs not reset keep theirs
        for i in np.flatnonzero(mask):
            observations[i], infos[i] = self._reset_env(i, seeds[i], options)
        return self._batch(observations), batched_infos(infos, self.num_envs)

    def _seeds(self, seed) -> list:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must be None, an int or {self.num_envs} seeds (one per env), got {len(seeds)}")
        return seeds

    def _reset_env(self, i: int, seed: int | None = None, options: dict | None = None):
        self._elapsed[i] = 0
        self._started[i] = True
        self._ended[i] = False
        return self.envs[i].reset(seed=seed, options=options)

    # ------------------------------------------------------------------ step
    def step(self, actions):
        """One control period of every env; autoreset as ``autoreset_mode`` says. Returns batched
        ``observations, rewards (N,) float64, terminations (N,), truncations (N,), infos``."""
        self._info_batcher.begin()
        steps = self.step_each(actions, self._info_batcher)
        observations = self._batch([s[0] for s in steps])
        rewards = np.array([s[1] for s in steps], dtype=np.float64)
        terminations = np.array([s[2] for s in steps], dtype=np.bool_)
        truncations = np.array([s[3] for s in steps], dtype=np.bool_)
        return observations, rewards, terminations, truncations, self._info_batcher.result()

    def step_each(self, actions, batcher: InfoBatcher | None = None) -> list[Step]:
        """What :meth:`step` returns, per env: ``(observation, reward, terminated, truncated, info)``. Where an
        env ends, SAME_STEP mode resets it and puts ``final_obs`` and ``final_info`` in its info. ``batcher``: where
        each env's info goes as soon as it is read.

        The calling thread does all the Python (commands and plans, then outcomes) and physics only where it has
        no Python to do: it reads any env whose period has run before it runs a period no worker has started
        (the last queued first), in parts, so that it reads the others' outcomes soon after they are ready and,
        where a worker has gone idle meanwhile, hands it the rest: the pool's workers are idle as little as
        possible."""
        if self.closed:
            raise RuntimeError("the vector env is closed")
        if not self._started.all():
            raise RuntimeError(
                f"reset() the vector env before step(): envs {np.flatnonzero(~self._started).tolist()} have not been "
                "reset since it was made, or since a step raised while they were in it"
            )
        resetting = self._ended.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros_like(self._ended)
        actions = self._checked_actions(actions, ~resetting)
        if self.autoreset_mode == AutoresetMode.DISABLED and self._ended.any():
            raise RuntimeError(
                f"envs {np.flatnonzero(self._ended).tolist()} have ended: with autoreset_mode DISABLED, reset them "
                "(reset(options={'reset_mask': ...})) before the next step"
            )
        reports, running, results, entered = {}, {}, {}, []
        part = None  # [env, next physics step] of the period this thread runs in parts
        try:
            for k, i in enumerate(np.flatnonzero(~resetting)):  # each env's commands, then its physics in the pool
                env = self.envs[i]
                entered.append(i)  # from here on, where the step raises, only a reset makes this env whole
                reports[i] = env._command(actions[i], checked=True)
                env.sim.begin_period()
                self._submit(running, i, 0, idle=k < self.num_threads)  # a worker idle since the last step
            queued = list(running)  # periods a worker may not have started yet
            unread = list(range(self.num_envs))  # envs whose outcome is not read yet
            while unread:
                ready = [i for i in unread if i not in running or running[i].done()]
                if ready:
                    unread = [i for i in unread if i not in ready]
                    if part is not None and self._worker_free(running, part[0]):  # the rest to the free worker
                        (j, start), part = part, None
                        self._submit(running, j, start, idle=True)
                    for i in ready:
                        results[i] = self._finish(i, reports.get(i), running.get(i))
                        if batcher is not None:
                            batcher.add(i, results[i][4])
                    continue
                if part is None:
                    part = self._take_queued(queued, running)
                    if part is None:
                        wait([f for i, f in running.items() if i not in results], return_when=FIRST_COMPLETED)
                        continue
                j, start = part
                sim = self.envs[j].sim
                part[1] = min(start + PART_STEPS, sim.steps_per_period)
                sim.run_period(start, part[1])
                if part[1] == sim.steps_per_period:
                    running[j].set_result(None)
                    part = None
            return [results[i] for i in range(self.num_envs)]
        except BaseException:
            # Cancel the periods no worker has started (in a forked process none ever would), wait for the others.
            wait([f for f in running.values() if not isinstance(f, _Here) and not f.cancel()])
            for i in entered:  # envs commanded but not read: only a reset makes them whole again
                if i not in results:
                    self._started[i] = False
            raise

    def _take_queued(self, queued: list, running: dict) -> list | None:
        """``[env, 0]`` of the last queued period no worker has started, taken back from the pool to run here (in
        parts), None where there is none."""
        while queued:
            j = queued.pop()
            if running[j].cancel():
                running[j] = _Here()
                return [j, 0]
        return None

    def _worker_free(self, running: dict, own: int) -> bool:
        """Whether a pool worker has nothing to do (or is about to): fewer periods in the pool, queued or
        running, than workers (``own``: the env whose period this thread runs)."""
        busy = sum(1 for i, f in running.items() if i != own and not f.done())
        return self._pool is not None and busy < self.num_threads

    def _finish(self, i: int, report, running: Future | None) -> Step:
        """Env ``i``'s step once its period has run (``running`` None: it resets instead, NEXT_STEP)."""
        env = self.envs[i]
        if running is None:
            observation, info = self._reset_env(i)
            return observation, 0.0, False, False, info
        running.result()
        observation, reward, terminated, truncated, info = env._outcome(report, env.sim.finish_period())
        self._elapsed[i] += 1
        truncated = truncated or (self.max_episode_steps is not None and self._elapsed[i] >= self.max_episode_steps)
        if (terminated or truncated) and self.autoreset_mode == AutoresetMode.SAME_STEP:
            final = {"final_obs": observation, "final_info": info}
            observation, info = self._reset_env(i)
            info = {**final, **info}
        else:
            self._ended[i] = terminated or truncated
        return observation, reward, terminated, truncated, info

    def _submit(self, running: dict, i: int, start: int, idle: bool) -> None:
        """Env ``i``'s period from physics step ``start`` in the pool (without one, here and now), its future in
        ``running[i]`` at once. With ``idle`` (a worker has nothing to do), wait until a worker has taken it: in
        Python this thread releases the GIL only for moments and takes it straight back, so the worker would get
        the GIL only when this thread blocks, after planning every env (about a millisecond at N = 8). Where no
        worker takes it (a pool without live threads, as in a forked process), run it here."""
        sim = self.envs[i].sim
        if self._pool is not None:
            taken = threading.Event() if idle else None
            running[i] = future = self._pool.submit(_run_taken, sim, start, taken)
            if taken is None:
                return
            while not taken.wait(0.005) and not future.done():
                if future.cancel():
                    break
            else:
                return
        running[i] = _Here()
        sim.run_period(start)
        running[i].set_result(None)

    def _checked_actions(self, actions, acting: np.ndarray) -> np.ndarray:
        """One action per env ``(N, A)`` float64 clipped into the action space, those of the ``acting`` envs (the
        others reset and ignore theirs, as in SyncVectorEnv) each checked as the env checks it, before any env
        moves: what the env's own check would return for each."""
        batch = np.asarray(actions, dtype=float)
        if batch.ndim == 0 or len(batch) != self.num_envs:
            raise ValueError(f"actions must hold one action per env ({self.num_envs}), got {np.shape(actions)}")
        space = self.single_action_space
        if batch.shape[1:] == space.shape and np.isfinite(batch[acting]).all():
            return np.clip(batch, space.low, space.high)
        for i in np.flatnonzero(acting):  # the first bad one, in the env's own words
            try:
                validated_action(batch[i], space)
            except ValueError as error:
                raise ValueError(f"env {i}: {error}") from None
        return batch  # no env acts: every one resets and ignores its action, as in SyncVectorEnv

    def _batch(self, observations: list):
        """The envs' observations in a new batch (a copy whatever ``copy`` says: it is never written again)."""
        self._observations = observations  # each env's own, which no later step writes to
        space = self.single_observation_space
        return concatenate(space, observations, create_empty_array(space, self.num_envs, fn=np.zeros))

    # ------------------------------------------------------------------ the sub-envs
    def render(self):
        """Each env's frame (``"rgb_array"``) as a tuple, as SyncVectorEnv's."""
        return tuple(env.render() for env in self.envs)

    def get_attr(self, name: str) -> tuple:
        """An attribute of every env (called where it is a method, as SyncVectorEnv's)."""
        return self.call(name)

    def call(self, name: str, *args, **kwargs) -> tuple:
        """Call a method of every env (or read an attribute that is not callable)."""
        values = (getattr(env, name) for env in self.envs)
        return tuple(v(*args, **kwargs) if callable(v) else v for v in values)

    def set_attr(self, name: str, values) -> None:
        """Set an attribute of every env: one value for all, or a list or tuple of one per env."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr needs one value or {self.num_envs} (one per env), got {len(values)}")
        for env, value in zip(self.envs, values):
            setattr(env, name, value)

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        """The envs' random generators."""
        return self.get_attr("np_random")

    @property
    def np_random_seed(self) -> tuple[int, ...]:
        return self.get_attr("np_random_seed")

    def close_extras(self, **kwargs) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for env in self.envs:
            env.close()

    def __getstate__(self) -> dict:
        """A copy gets its own thread pool."""
        return {**self.__dict__, "_pool": None}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._pool = self._new_pool()

    def _new_pool(self) -> ThreadPoolExecutor | None:
        return ThreadPoolExecutor(self.num_threads, "magbot-physics") if self.num_threads else None
