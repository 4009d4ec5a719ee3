"""The native vector env (envs/vector.py) against Gymnasium's SyncVectorEnv and SB3's DummyVecEnv, the
independent references, step by step on the same seeds; and envs that pickle and deep-copy."""

import copy
import functools
import pickle

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env

import envs
from envs.vector import MagBotVectorEnv, batched_infos
from magbot_rl.multiagent import make_parallel_env
from magbot_rl.native_vec import NativeVecEnv
from magbot_rl.sim.simulation import Simulation
from magbot_rl.training import make_env

TIME_LIMIT = 12  # steps: short, so that the runs below cross episode ends


def assert_same(a, b, path="") -> None:
    """Equal to the bit, through dicts and object arrays (final_obs, final_info)."""
    if isinstance(a, dict):
        assert set(a) == set(b), f"{path}: keys differ by {set(a) ^ set(b)}"
        for key in a:
            assert_same(a[key], b[key], f"{path}/{key}")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert a.shape == b.shape, path
        for x, y in zip(a, b):
            assert_same(x, y, path)
    elif isinstance(a, (tuple, list)) and a and not np.isscalar(a[0]):
        assert len(a) == len(b), path
        for x, y in zip(a, b):
            assert_same(x, y, path)
    else:
        assert type(a) is type(b), f"{path}: {type(a)} != {type(b)}"
        x, y = np.asarray(a), np.asarray(b)
        equal = np.array_equal(x, y, equal_nan=x.dtype.kind in "fc")  # None in a float array is NaN
        assert x.dtype == y.dtype and equal, f"{path}: {a!r} != {b!r}"


def actions(space: gym.Space, steps: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (steps, *space.shape)).astype(np.float32)


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_native_steps_as_sync_does(env_id, mode):
    sync = gym.make_vec(env_id, 3, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode},
                        max_episode_steps=TIME_LIMIT)  # fmt: skip
    native = gym.make_vec(env_id, 3, autoreset_mode=mode, max_episode_steps=TIME_LIMIT)
    assert isinstance(native, MagBotVectorEnv) and native.metadata["autoreset_mode"].value == mode
    assert native.single_observation_space == sync.single_observation_space
    assert native.single_action_space == sync.single_action_space
    assert_same(sync.reset(seed=[4, 11, 7]), native.reset(seed=[4, 11, 7]))
    ended = 0
    for action in actions(sync.action_space, 2 * TIME_LIMIT + 3):
        expected, got = sync.step(action), native.step(action)
        assert_same(expected, got)
        ended += int(np.sum(expected[2] | expected[3]))
    assert ended >= 3  # every env crossed an episode end (time limit or task)
    sync.close()
    native.close()


@pytest.mark.parametrize("env_id", ["MagBot/Reach-v0", "MagBot/SingleTrack-v0"])
def test_actions_outside_the_space_are_clipped_as_each_env_clips_them(env_id):
    """The native env checks and clips the whole batch at once, and the envs skip their own check: actions far
    outside [-1, 1] (float64, float32 and int) step as Sync's envs, each clipping its own."""
    sync = gym.make_vec(env_id, 3, vectorization_mode="sync")
    native = gym.make_vec(env_id, 3)
    assert_same(sync.reset(seed=8), native.reset(seed=8))
    for k, action in enumerate(5.0 * actions(sync.action_space, 9, seed=3)):
        batch = [action.astype(np.float64), action, np.rint(action).astype(int)][k % 3]
        assert_same(sync.step(batch), native.step(batch))
    sync.close()
    native.close()


@pytest.mark.parametrize("threads", [0, 1, 3])
def test_any_thread_count_gives_the_same_steps(threads):
    reference = gym.make_vec("MagBot/Transport-v0", 4, num_threads=2)
    other = gym.make_vec("MagBot/Transport-v0", 4, num_threads=threads)
    assert_same(reference.reset(seed=3), other.reset(seed=3))
    for action in actions(reference.action_space, 15):
        assert_same(reference.step(action), other.step(action))


@pytest.mark.parametrize("free", [True, False])
def test_periods_run_in_parts_and_handed_between_threads_step_as_sync_does(monkeypatch, free):
    """The calling thread runs the periods it takes back from the pool in parts (7 physics steps here) and hands
    the rest of one to a free worker: with every rest handed on (free) or none, the steps are Sync's to the bit,
    episode ends included."""
    monkeypatch.setattr(envs.vector, "PART_STEPS", 7)
    monkeypatch.setattr(MagBotVectorEnv, "_worker_free", lambda self, running, own: free)
    starts, submit = [], MagBotVectorEnv._submit
    monkeypatch.setattr(MagBotVectorEnv, "_submit", lambda self, running, i, start, idle: starts.append(start)
                        or submit(self, running, i, start, idle))  # fmt: skip
    parts, run = [], Simulation.run_period
    monkeypatch.setattr(Simulation, "run_period", lambda sim, *args: parts.append(args) or run(sim, *args))
    sync = gym.make_vec("MagBot/PickPlace-v0", 4, vectorization_mode="sync", max_episode_steps=TIME_LIMIT)
    native = gym.make_vec("MagBot/PickPlace-v0", 4, num_threads=1, max_episode_steps=TIME_LIMIT)
    assert_same(sync.reset(seed=5), native.reset(seed=5))
    parts.clear()
    for action in actions(sync.action_space, 2 * TIME_LIMIT + 3):
        assert_same(sync.step(action), native.step(action))
    assert (0, 7) in parts  # periods ran in parts here
    assert any(start > 0 for start in starts) == free  # and rests were handed on (at 7, 14, ... steps), or none
    sync.close()
    native.close()


def test_a_step_that_raises_while_this_thread_runs_a_period_in_parts_waits_for_the_workers(monkeypatch):
    """An outcome that raises while the calling thread is half way through a period: the step raises, with no
    period left running in a worker (one not started is cancelled), and the envs not read must be reset."""
    import threading
    import time

    monkeypatch.setattr(envs.vector, "PART_STEPS", 5)
    native = MagBotVectorEnv(3, "MagBot/Reach-v0", num_threads=1)
    native.reset(seed=0)
    sims = [env.sim for env in native.envs]
    runs, parts, events = [sim.run_period for sim in sims], [], []
    sims[0].run_period = lambda *args: time.sleep(0.1) or runs[0](*args)  # the worker's first period, 0.1 s
    sims[2].run_period = lambda *args: parts.append(args) or time.sleep(0.02) or runs[2](*args)  # taken back here
    sims[1].run_period = lambda *args: (
        events.append("begin") or time.sleep(0.03) or runs[1](*args) or events.append("end")
    )  # queued behind env 0 in the worker
    native.envs[0]._outcome = _a_bug
    raised = []
    stepping = threading.Thread(target=lambda: _raised(native, raised), daemon=True)
    stepping.start()
    stepping.join(timeout=30)
    assert not stepping.is_alive(), "the step hangs"
    assert isinstance(raised[0], KeyError)
    assert parts[:2] == [(0, 5), (5, 10)] and len(parts) < 8  # env 2's period was running here, in parts
    assert events in ([], ["begin", "end"])  # env 1's period cancelled, or run to its end before the step raised
    assert not native._started.any()
    native.close()


def test_a_command_that_raises_leaves_the_envs_it_reached_to_be_reset(monkeypatch):
    """A task's command that raises for env 1: env 0 (its period handed to the pool) and env 1 (commanded) must be
    reset before they step again; env 2, not reached, is whole."""
    native = MagBotVectorEnv(3, "MagBot/Reach-v0", num_threads=1)
    native.reset(seed=0)
    monkeypatch.setattr(native.envs[1], "_command", _a_bug)
    with pytest.raises(KeyError, match="bug"):
        native.step(np.zeros(native.action_space.shape, np.float32))
    assert native._started.tolist() == [False, False, True]
    native.close()


def test_a_forked_copy_whose_step_raises_does_not_hang():
    """In a forked process the pool has no threads: a step that raises there cancels the periods queued for them
    instead of waiting for them for ever."""

    vector = MagBotVectorEnv(3, "MagBot/Reach-v0", num_threads=1)
    vector.reset(seed=0)
    vector.step(np.zeros(vector.action_space.shape, np.float32))  # the pool's thread exists now
    vector.envs[0]._outcome = _a_bug
    raised, _ = _in_forked_child(_raise_in_child, vector)
    assert raised == ("KeyError", [False, False, False])
    vector.close()


def _a_bug(*args, **kwargs):
    """A task's command or outcome with a bug in it."""
    raise KeyError("a bug in a task")


def _in_forked_child(target, *args):
    """What ``target(*args, results)`` puts into ``results`` in a forked process, and the process's exit code;
    ``queue.Empty`` (a failure) if the child hangs."""
    import multiprocessing

    context = multiprocessing.get_context("fork")
    results = context.Queue()
    child = context.Process(target=target, args=(*args, results))
    child.start()
    try:
        result = results.get(timeout=60)
        child.join(timeout=60)
    finally:
        child.kill()
    return result, child.exitcode


def _raise_in_child(vector, results) -> None:
    try:
        vector.step(np.zeros(vector.action_space.shape, np.float32))
        results.put(("no error", vector._started.tolist()))
    except KeyError:
        results.put(("KeyError", vector._started.tolist()))


def _raised(vector, raised: list) -> None:
    try:
        vector.step(np.zeros(vector.action_space.shape, np.float32))
    except Exception as error:  # noqa: BLE001  (the test inspects it)
        raised.append(error)


def test_reset_mask_and_disabled_autoreset():
    sync = gym.make_vec("MagBot/Reach-v0", 3, vectorization_mode="sync", vector_kwargs={"autoreset_mode": "Disabled"},
                        max_episode_steps=4)  # fmt: skip
    native = gym.make_vec("MagBot/Reach-v0", 3, autoreset_mode="Disabled", max_episode_steps=4)
    assert_same(sync.reset(seed=0), native.reset(seed=0))
    for action in actions(sync.action_space, 4):
        assert_same(sync.step(action), native.step(action))
    with pytest.raises(RuntimeError, match=r"envs \[0, 1, 2\] have ended.*reset_mask"):
        native.step(actions(native.action_space, 1)[0])
    mask = np.array([True, False, True])
    assert_same(sync.reset(options={"reset_mask": mask.copy()}), native.reset(options={"reset_mask": mask.copy()}))
    with pytest.raises(RuntimeError, match=r"envs \[1\] have ended"):
        native.step(actions(native.action_space, 1)[0])
    mask = np.array([False, True, False])
    assert_same(sync.reset(options={"reset_mask": mask.copy()}), native.reset(options={"reset_mask": mask.copy()}))
    for action in actions(sync.action_space, 3, seed=2):  # on from the masked resets, as Sync goes on
        assert_same(sync.step(action), native.step(action))
    with pytest.raises(ValueError, match="reset_mask"):
        native.reset(options={"reset_mask": np.zeros(3, dtype=bool)})
    with pytest.raises(TypeError, match="reset_mask"):
        native.reset(options={"reset_mask": [True, True, True]})


def test_the_action_of_an_env_that_resets_is_ignored_as_sync_ignores_it():
    sync = gym.make_vec("MagBot/Reach-v0", 2, vectorization_mode="sync", max_episode_steps=2)
    native = gym.make_vec("MagBot/Reach-v0", 2, max_episode_steps=2)
    assert_same(sync.reset(seed=0), native.reset(seed=0))
    for action in actions(sync.action_space, 2):
        assert_same(sync.step(action), native.step(action))
    ignored = np.full(native.action_space.shape, np.nan, np.float32)  # both envs reset in this step (NextStep)
    assert_same(sync.step(ignored), native.step(ignored))
    with pytest.raises(ValueError, match="env 0: action contains NaN"):
        native.step(ignored)  # now they act again


def test_actions_of_any_shape_are_ignored_where_every_env_resets():
    """A step where every env resets (NextStep, after a common time limit) ignores the actions, as Sync does, even of
    a wrong shape; the next step, where they act, refuses that shape in the env's words."""
    sync = gym.make_vec("MagBot/Reach-v0", 2, vectorization_mode="sync", max_episode_steps=1)
    native = gym.make_vec("MagBot/Reach-v0", 2, max_episode_steps=1)
    assert_same(sync.reset(seed=1), native.reset(seed=1))
    assert_same(sync.step(np.zeros(sync.action_space.shape)), native.step(np.zeros(native.action_space.shape)))
    wrong = np.zeros((2, native.single_action_space.shape[0] - 1))
    assert_same(sync.step(wrong), native.step(wrong))
    with pytest.raises(ValueError, match=r"env 0: action must have shape \(3,\), got \(2,\)"):
        native.step(wrong)
    sync.close()
    native.close()


def test_a_step_that_raises_leaves_no_half_stepped_env(monkeypatch):
    native = gym.make_vec("MagBot/Reach-v0", 3)
    native.reset(seed=0)
    outcome = native.envs[1]._outcome
    monkeypatch.setattr(native.envs[1], "_outcome", _a_bug)
    with pytest.raises(KeyError, match="a bug in a task"):
        native.step(np.zeros(native.action_space.shape, np.float32))
    monkeypatch.setattr(native.envs[1], "_outcome", outcome)
    # env 1's period ran but was never read; envs 0 and 2 are read before or after env 1, as their periods end
    with pytest.raises(RuntimeError, match=r"envs \[(0, )?1(, 2)?\] have not been reset since .* a step raised"):
        native.step(np.zeros(native.action_space.shape, np.float32))
    native.reset(seed=0)
    native.step(np.zeros(native.action_space.shape, np.float32))
    native.close()
    with pytest.raises(RuntimeError, match="closed"):
        native.step(np.zeros(native.action_space.shape, np.float32))


def test_attributes_of_the_envs_as_sync_gives_them():
    sync = gym.make_vec("MagBot/Reach-v0", 2, vectorization_mode="sync")
    native = gym.make_vec("MagBot/Reach-v0", 2)
    for vector in (sync, native):
        vector.reset(seed=0)
        vector.set_attr("probe", [1, 2])
    assert native.get_attr("probe") == sync.get_attr("probe") == (1, 2)
    assert native.get_attr("control_period_s") == sync.get_attr("control_period_s")
    assert native.call("control_period_s") == (0.04, 0.04)
    frames = gym.make_vec("MagBot/Reach-v0", 2, render_mode="rgb_array", width=64, height=48)
    frames.reset(seed=0)
    assert [f.shape for f in frames.render()] == [(48, 64, 3)] * 2


def test_a_bad_action_is_refused_before_any_env_moves():
    native = gym.make_vec("MagBot/Reach-v0", 3)
    with pytest.raises(RuntimeError, match="reset"):
        native.step(np.zeros(native.action_space.shape, np.float32))
    native.reset(seed=0)
    before = [env.sim.data.qpos.copy() for env in native.envs]
    bad = np.zeros(native.action_space.shape, np.float32)
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"env 2: action contains NaN or inf at \[1\]"):
        native.step(bad)
    with pytest.raises(ValueError, match="one action per env"):
        native.step(np.zeros((2, native.single_action_space.shape[0]), np.float32))
    for env, qpos in zip(native.envs, before):
        assert env.sim.time_s == 0.0 and np.array_equal(env.sim.data.qpos, qpos)


@pytest.mark.parametrize(
    "kwargs, match",
    [({"num_threads": -1}, "num_threads"), ({"max_episode_steps": 0}, "max_episode_steps"),
     ({"autoreset_mode": "sometimes"}, "autoreset_mode must be one of"),
     ({"copy": "yes"}, r"copy must be True or False, got 'yes'")],
)  # fmt: skip
def test_bad_vector_options_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MagBotVectorEnv(2, "MagBot/Reach-v0", **kwargs)


@pytest.mark.parametrize("env_id", ["MagBot/Reach-v0", "MagBot/PickPlace-v0"])
def test_the_sb3_adapter_steps_as_dummy_vec_env_does(env_id):
    kwargs = {"max_episode_steps": TIME_LIMIT}
    dummy = make_vec_env(functools.partial(make_env, env_id, kwargs), n_envs=3, seed=7)
    native = NativeVecEnv(env_id, 3, kwargs)
    native.seed(7)
    assert_same(dummy.reset(), native.reset())
    assert_same(dummy.reset_infos, native.reset_infos)
    dones = 0
    for action in actions(gym.vector.utils.batch_space(dummy.action_space, 3), 2 * TIME_LIMIT + 2, seed=1):
        (*expected, expected_infos), (*got, got_infos) = dummy.step(action), native.step(action)
        assert_same(expected, got)
        for info in expected_infos:
            info.pop("episode", None)  # the Monitor's (the native env is monitored by a VecMonitor instead)
        assert_same(expected_infos, got_infos)
        assert_same(dummy.reset_infos, native.reset_infos)
        dones += int(expected[2].sum())
    assert dones >= 3


def test_pickle_and_deepcopy_continue_bit_identically():
    for env_id in envs.ENV_IDS:
        env = gym.make(env_id)
        env.reset(seed=2)
        moves = actions(env.action_space, 16)
        for action in moves[:6]:
            env.step(action)
        copies = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
        assert all(c.unwrapped.sim.data is not env.unwrapped.sim.data for c in copies)
        for action in moves[6:]:
            expected = env.step(action)
            for other in copies:
                assert_same(expected, other.step(action))


@pytest.mark.parametrize("env_id, kwargs", [("magbot_movers_v0", {}), ("magbot_fleet_v0", {"task": "passage"})])
def test_pettingzoo_envs_pickle_and_deepcopy(env_id, kwargs):
    env = make_parallel_env(env_id, kwargs)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    moves = [{a: rng.uniform(-1, 1, env.action_space(a).shape).astype(np.float32) for a in env.possible_agents}
             for _ in range(8)]  # fmt: skip
    env.step(moves[0])
    copies = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    for move in moves[1:]:
        if not env.agents:
            break
        move = {a: move[a] for a in env.agents}
        expected = env.step(move)
        for other in copies:
            assert_same(expected, other.step(move))


def test_a_vector_env_deep_copies_with_its_own_pool():
    native = gym.make_vec("MagBot/Reach-v0", 2)
    native.reset(seed=0)
    twin = copy.deepcopy(native)
    assert twin._pool is not native._pool
    for action in actions(native.action_space, 5):
        assert_same(native.step(action), twin.step(action))


def test_infos_are_batched_as_gymnasiums_add_info_batches_them():
    """Against Gymnasium's own ``VectorEnv._add_info`` called env after env: scalars of every kind (the first
    holder's type decides the array's), arrays, None and strings, nested and empty dicts, a final_obs, keys only
    some envs hold and envs with no info."""
    infos = [
        {"r": 1.5, "n": 2, "ok": True, "f32": np.float32(0.25), "b": np.bool_(True), "why": None, "v": np.arange(3.0),
         "nested": {"k": 1, "deep": {"x": 0.5}}, "empty": {}, "final_obs": np.ones(2)},
        None,
        {"r": 2, "n": 3.7, "why": "success", "nested": {"k": 2, "only_here": "x"}, "late": (1, 2), "empty": {}},
        {},
        {"ok": False, "v": np.arange(3.0) + 1, "final_obs": {"observation": np.zeros(2)}, "nested": {"deep": {}}},
    ]  # fmt: skip
    vector = gym.vector.SyncVectorEnv([lambda: gym.make("MagBot/Reach-v0")])
    vector.num_envs = len(infos)  # _add_info reads only num_envs
    expected: dict = {}
    for i, info in enumerate(infos):
        if info is not None:
            expected = vector._add_info(expected, info, i)
    assert_same(expected, batched_infos(infos, len(infos)))
    assert list(expected) == list(batched_infos(infos, len(infos)))  # the keys in the same order
    vector.close()
    with pytest.raises(ValueError, match="'a' holds a dict in some envs and not in others"):
        batched_infos([{"a": {"b": 1}}, {"a": 3}], 2)  # Gymnasium would store the 3 inside the nested dict


def test_infos_batched_env_by_env_as_they_come_are_what_batched_infos_gives(monkeypatch):
    """InfoBatcher fills arrays env by env on the last step's layout, in any order of the envs: a step of infos on
    the layout takes that path (batched_infos is not called), and every way off it (types of another env or of env
    0, a key more, less or moved, a nested change, an array's shape, a final_obs, an env with no info) gives what
    batched_infos gives for the step."""
    from envs.vector import InfoBatcher

    def info(**changes):
        base = {"r": 1.5, "n": 2, "ok": True, "f32": np.float32(0.5), "why": None, "v": np.arange(3.0),
                "nested": {"k": 1, "deep": {"x": 0.5}}, "empty": {}}  # fmt: skip
        return {**base, **changes}

    steps = [
        [info(), info(r=2.5), info(why="success")],  # the layout (fallback: there is none yet), then on it
        [info(why="success"), info(n=3), info(v=np.ones(3))],
        [info(), info(n=3.5), info()],  # a float where env 0 has an int: the int array casts it
        [info(why=1.0), info(), info()],  # env 0's value decides: a float array, the others' None NaN in it
        [info(), info(ok=np.bool_(False)), info()],
        [info(), {k: v for k, v in info().items() if k != "r"}, info()],  # a key less
        [info(), {"v": None, **info()}, info()],  # a key moved to the front
        [info(), info(extra=7), info()],
        [info(), info(nested={"k": 2, "deep": {}}), info()],
        [info(), info(nested=3), info()],  # a dict in some envs and not in others: ValueError
        [info(), info(v=np.arange(4.0)), info()],
        [info(final_obs=np.ones(2)), info(), info(final_obs={"a": np.zeros(1)})],
        [info(), None, info()],
        [info(), info(), info()],
    ]
    batcher, fallbacks = InfoBatcher(3), []
    monkeypatch.setattr(envs.vector, "batched_infos", lambda *args: fallbacks.append(1) or batched_infos(*args))
    for k, infos in enumerate(steps):
        batcher.begin()
        for i in (2, 0, 1) if k % 2 else (0, 1, 2):
            batcher.add(i, infos[i])
        try:
            expected = batched_infos(infos, 3)
        except (TypeError, ValueError) as error:
            with pytest.raises(type(error)):
                batcher.result()
            batcher._layout = None  # as a new vector env would start
            continue
        calls = len(fallbacks)
        got = batcher.result()
        assert_same(expected, got)
        assert list(expected) == list(got)
        on_layout = k in (1, 13)  # the steps whose infos are all of the last step's layout
        assert (len(fallbacks) == calls) == on_layout, f"step {k}"


def test_an_idle_worker_has_taken_the_first_period_before_the_next_env_plans():
    """The calling thread hands a step's first period to the idle worker and waits until the worker has it: without
    that, the worker would wait for the GIL until the calling thread blocks, after planning every env."""
    vector = MagBotVectorEnv(3, "MagBot/Reach-v0", num_threads=1)
    vector.reset(seed=0)
    futures, taken = [], []
    submit, command = vector._submit, vector.envs[1]._command
    vector._submit = lambda running, i, *args, **kwargs: (
        submit(running, i, *args, **kwargs) or futures.append(running[i])
    )

    def command_of_env_1(action, checked=False):
        taken.append(futures[0].running() or futures[0].done())  # env 0's period, in a worker by now
        return command(action, checked)

    vector.envs[1]._command = command_of_env_1
    for _ in range(20):
        futures.clear()
        vector.step(np.zeros(vector.action_space.shape))
    vector.close()
    assert taken == [True] * 20


def _step_in_child(vector, action, results) -> None:
    results.put(vector.step(action)[:4])


def test_a_forked_copy_steps_without_its_pool_threads():
    """A process forked from one holding a vector env (fork-based multiprocessing) has the pool but none of its
    threads: the calling thread runs the period no worker takes, and the child steps as the parent does."""

    vector = MagBotVectorEnv(2, "MagBot/Reach-v0", num_threads=1)
    vector.reset(seed=0)
    action = np.full(vector.action_space.shape, 0.5)
    vector.step(action)  # the pool's thread exists now
    child_step, exitcode = _in_forked_child(_step_in_child, vector, action)
    assert exitcode == 0
    assert_same(vector.step(action)[:4], child_step)
    vector.close()
