"""The set-point generator: its map is the SPEC's IK, it stops on its target without overshoot, and honours every
mover's limits, through a mode switch too."""

import numpy as np
import pytest

from magbot_rl import GEOMETRY, sample_reachable_poses
from magbot_rl.control.planner import ChannelKind, Channels, MotionLimits, map_points, plan_period
from magbot_rl.model.kinematics import from_linkage_coordinates, ik_constants, to_linkage_coordinates


def _spec_ik(pose: np.ndarray, single_track: bool, z_m: float = 0.001) -> np.ndarray:
    """SPEC section 4 written out once more in plain NumPy, independently of the compiled kernels."""
    g = GEOMETRY
    x, y, z, alpha, beta, gamma, f = pose.T
    x_p = x + g.n * np.abs(np.sin(alpha)) * np.sin(gamma)
    y_p = y - g.n * np.abs(np.sin(alpha)) * np.cos(gamma)
    z_p = z - g.n * np.cos(alpha) - z_m
    d12 = 2 * (np.sqrt(g.k12**2 - (z_p - g.z_b12 - g.z_t12) ** 2) + g.x_b12 + g.x_t12)
    d3 = g.y_b3 + g.y_t3 + (-1 if single_track else 1) * np.sqrt(np.maximum(g.k3**2 - (z_p - g.z_b3 - g.z_t3) ** 2, 0))
    return np.stack(
        [
            np.stack(
                [x_p - d12 / 2 * np.cos(gamma), y_p - d12 / 2 * np.sin(gamma), -g.s1 * (alpha + beta) + gamma], -1
            ),
            np.stack([x_p + d12 / 2 * np.cos(gamma), y_p + d12 / 2 * np.sin(gamma), g.s2 * (alpha - beta) + gamma], -1),
            np.stack([x_p + d3 * np.sin(gamma), y_p - d3 * np.cos(gamma), g.s3_rad_per_m * f + alpha + gamma], -1),
        ],
        axis=-2,
    )


@pytest.mark.parametrize("single_track", [False, True])
def test_magbot_channel_map_is_the_spec_ik_and_extends_it_smoothly(single_track):
    poses = sample_reachable_poses(np.random.default_rng(4), 2000, single_track=single_track)
    coords = to_linkage_coordinates(poses, single_track)
    np.testing.assert_allclose(map_points(ChannelKind.MAGBOT, coords), _spec_ik(poses, single_track), atol=1e-9)
    # Past alpha = 0 the reach -n sin(alpha) turns negative (the gripper crosses under the platform) instead of
    # folding back.
    edge = coords[:1].copy()
    edge[0, 3] = 0.0
    beyond = edge.copy()
    beyond[0, 3] = 1e-3
    step = map_points(ChannelKind.MAGBOT, beyond) - map_points(ChannelKind.MAGBOT, edge)
    gamma = edge[0, 5]
    away = np.array([np.sin(gamma), -np.cos(gamma)])  # from the gripper towards mover 3
    np.testing.assert_allclose(step[0, :, :2] @ away, -GEOMETRY.n * np.sin(1e-3), atol=1e-12)


def test_linkage_coordinates_meet_at_the_top_and_round_trip():
    pose = np.array([0.48, 0.36, GEOMETRY.z_p_max + 0.001, 0.0, 0.0, 0.0, 0.0])  # alpha = 0: z = z_p + n + z_m
    pose[2] += GEOMETRY.n
    default, single = to_linkage_coordinates(pose, False), to_linkage_coordinates(pose, True)
    np.testing.assert_allclose(default, single, atol=1e-7)  # theta = 0 in both modes: the modes meet there
    np.testing.assert_allclose(map_points(ChannelKind.MAGBOT, default[None]), _spec_ik(pose[None], False), atol=1e-9)
    low = sample_reachable_poses(np.random.default_rng(2), 200, single_track=True)
    back, single_track = from_linkage_coordinates(to_linkage_coordinates(low, True))
    np.testing.assert_allclose(back, low, atol=1e-9)
    assert single_track.all()


def _mover_channel(start, target):
    return Channels(
        ChannelKind.MOVER, np.array([start], float), np.zeros((1, 3)), np.array([target], float),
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


def test_a_mode_switch_through_the_top_keeps_every_mover_within_the_limits():
    """From the lowest default pose to the lowest single-track one: linkage k3 swings through the vertical."""
    limits = MotionLimits()
    low = np.array([0.48, 0.36, GEOMETRY.z_p_min + 0.001 + GEOMETRY.n, 0.0, 0.0, 0.0, 0.0])
    start, target = to_linkage_coordinates(low, False), to_linkage_coordinates(low, True)
    channel = Channels(
        ChannelKind.MAGBOT, start[None], np.zeros((1, 7)), target[None],
        np.array([-np.inf, -np.inf, -GEOMETRY.theta_max_rad, -np.pi, -np.inf, -np.inf, 0.0]),
        np.array([np.inf, np.inf, GEOMETRY.theta_max_rad, 0.0, np.inf, np.inf, 0.017]), ik_constants(),
    )  # fmt: skip
    path = [map_points(ChannelKind.MAGBOT, start[None])[0]]
    for _ in range(100):
        _, movers = plan_period(channel, limits, 0.04, 40)
        path.extend(movers[1:, 0])
    path = np.array(path)  # (steps, 3 movers, 3)
    np.testing.assert_allclose(path[-1], _spec_ik(low[None], True)[0], atol=1e-9)
    velocity = np.diff(path[..., :2], axis=0) / 0.001
    acceleration = np.diff(velocity, axis=0) / 0.001
    assert np.linalg.norm(velocity, axis=-1).max() <= limits.speed_m_s * 1.01
    assert np.linalg.norm(acceleration, axis=-1).max() <= limits.accel_m_s2 * 1.05
    assert np.abs(path[:, 2, 1] - path[0, 2, 1]).max() > 0.19  # mover 3 really went across, 2 (y_b3 + y_t3)
