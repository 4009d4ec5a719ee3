"""The registered envs under other RL libraries than SB3: TorchRL's GymEnv (skipped where torchrl is missing;
``pip install -e ".[ecosystem]"`` installs it)."""

import pytest

import envs  # noqa: F401  (registers the MagBot envs)

torchrl_envs = pytest.importorskip("torchrl.envs", reason="torchrl is not installed (the 'ecosystem' extra)")


@pytest.mark.parametrize("env_id", ["MagBot/Reach-v0", "MagBot/PickPlace-v0"])
def test_torchrl_gym_env_resets_steps_and_rolls_out(env_id):
    # GymEnv first tries the env with frameskip= and drops it on Python's "unexpected keyword argument" TypeError.
    env = torchrl_envs.GymEnv(env_id, frame_skip=2)
    assert env.wrapper_frame_skip == 2  # our env refused frameskip in words TorchRL recognises; TorchRL skips frames
    env.set_seed(0)
    torchrl_envs.utils.check_env_specs(env)  # reset, a rollout and the specs against what came back
    step = env.rand_step(env.reset())
    assert step["next", "reward"].shape == (1,) and step["next", "reward"].isfinite().all()
    rollout = env.rollout(3)
    assert rollout.batch_size == (3,) and rollout["next", "observation"].isfinite().all()
    if env_id == "MagBot/PickPlace-v0":
        assert {"achieved_goal", "desired_goal"} <= set(rollout.keys())  # the Dict observation's parts
    env.close()
