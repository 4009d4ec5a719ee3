"""The set-point generator: its map is the IK, it stops on its target without
overshoot, keeps its coordinates within bounds, and honours every mover's limits."""

import numpy as np
import pytest

from magbot_rl import GEOMETRY, inverse_kinematics, sample_reachable_poses
from magbot_rl.control.planner import ChannelKind, Channels, MotionLimits, map_points, plan_period
from magbot_rl.model.kinematics import ik_constants, to_platform_coordinates


@pytest.mark.parametrize("single_track", [False, True])
def test_magbot_channel_map_is_the_ik_and_extends_it_smoothly(single_track):
    poses = sample_reachable_poses(np.random.default_rng(4), 2000, single_track=single_track)
    coords = to_platform_coordinates(poses)
    np.testing.assert_allclose(
        map_points(ChannelKind.MAGBOT, coords, single_track),
        inverse_kinematics(poses, single_track=single_track),
        atol=1e-12,
    )
    # Past alpha = 0 the reach -n sin(alpha) turns negative (the gripper crosses under the platform) instead of
    # folding back, and above z_p_max the height is held at the top.
    edge = coords[:1].copy()
    edge[0, 3], edge[0, 2] = 0.0, GEOMETRY.z_p_max
    beyond = edge.copy()
    beyond[0, 3], beyond[0, 2] = 1e-3, GEOMETRY.z_p_max + 0.01
    step = map_points(ChannelKind.MAGBOT, beyond, single_track) - map_points(ChannelKind.MAGBOT, edge, single_track)
    gamma = edge[0, 5]
    away = np.array([np.sin(gamma), -np.cos(gamma)])  # from the gripper towards mover 3
    np.testing.assert_allclose(step[0, :, :2] @ away, -GEOMETRY.n * np.sin(1e-3), atol=1e-12)


def _mover_channel(start, target):
    return Channels(
        ChannelKind.MOVER, np.array([start], float), np.zeros((1, 3)), np.array([target], float), np.array([False]),
        np.full(3, -np.inf), np.full(3, np.inf), ik_constants(),
    )  # fmt: skip


def test_mover_channel_reaches_its_target_without_overshoot_within_limits():
    limits = MotionLimits()
    channel = _mover_channel([0.2, 0.3, 0.0], [0.7, 0.5, 3.0])
    positions = [channel.q[0].copy()]
    for _ in range(40):
        q_sub, _ = plan_period(channel, limits, 0.04, 40)
        positions.extend(q_sub[:, 0])
    path = np.array(positions)
    np.testing.assert_allclose(path[-1], [0.7, 0.5, 3.0], atol=1e-9)
    progress = (path[:, :2] - path[0, :2]) @ np.array([0.5, 0.2]) / np.hypot(0.5, 0.2) ** 2
    assert progress.max() <= 1.0 + 1e-9  # never past the target
    velocity = np.diff(path, axis=0) / 0.001
    assert np.linalg.norm(velocity[:, :2], axis=1).max() <= limits.speed_m_s * (1 + 1e-9)
    assert np.abs(velocity[:, 2]).max() <= limits.yaw_rate_rad_s * (1 + 1e-9)


def test_platform_coordinates_stay_within_their_bounds():
    start = to_platform_coordinates(np.array([0.48, 0.36, 0.40, 0.0, 0.0, 0.0, 0.0]))
    target = start.copy()
    target[2] = GEOMETRY.z_p_max  # the top: linkage k3 vertical, the IK's singular edge
    channel = Channels(
        ChannelKind.MAGBOT, start[None], np.zeros((1, 7)), target[None], np.array([False]),
        np.array([-np.inf, -np.inf, GEOMETRY.z_p_min, -np.pi, -np.inf, -np.inf, 0.0]),
        np.array([np.inf, np.inf, GEOMETRY.z_p_max, 0.0, np.inf, np.inf, 0.017]), ik_constants(),
    )  # fmt: skip
    heights, mover3_speed = [], 0.0
    for _ in range(60):
        q_sub, movers = plan_period(channel, MotionLimits(), 0.04, 40)
        heights.extend(q_sub[:, 0, 2])
        step = np.linalg.norm(np.diff(movers[:, 0, 2, :2], axis=0), axis=1).max()
        mover3_speed = max(mover3_speed, step / 0.001)
    assert max(heights) <= GEOMETRY.z_p_max
    assert heights[-1] == pytest.approx(GEOMETRY.z_p_max, abs=1e-9)
    assert 0.1 < mover3_speed <= 2.0 * 1.02  # near the singular top mover 3 moves fast; still within the limit
