"""Kinematics against the SPEC's check values, the IK/FK round trip, the workspace check and bad input."""

import numpy as np
import pytest

from magbot_rl import GEOMETRY, Limit, TileLayout, check_workspace, forward_kinematics, inverse_kinematics
from magbot_rl.model.kinematics import (
    describe_limits,
    lowest_pad_height,
    mover_distances,
    sample_reachable_poses,
)

G = GEOMETRY


@pytest.mark.parametrize("single_track", [False, True])
def test_round_trip_on_10000_random_valid_poses(single_track):
    rng = np.random.default_rng(7)
    poses = sample_reachable_poses(rng, 10_000, single_track=single_track)
    movers = inverse_kinematics(poses, single_track=single_track)
    assert movers.shape == (10_000, 3, 3)
    back, mode = forward_kinematics(movers)
    np.testing.assert_allclose(back, poses, atol=1e-9, rtol=0)
    assert (mode == single_track).all()


def test_round_trip_keeps_multi_turn_yaws():
    pose = np.array([0.5, 0.4, 0.38, -0.3, 7.0, 13.0, 0.012])  # beta and gamma beyond one turn
    movers = inverse_kinematics(pose)
    assert movers[2, 2] < -2 * np.pi  # mover 3 turned several times, not wrapped
    back, _ = forward_kinematics(movers, gamma_ref=13.0)
    np.testing.assert_allclose(back, pose, atol=1e-9)


def test_batch_with_mixed_modes_broadcasts():
    rng = np.random.default_rng(1)
    poses = sample_reachable_poses(rng, 6).reshape(2, 3, 7)
    modes = np.array([[False, True, False], [True, True, False]])
    movers = inverse_kinematics(poses, single_track=modes)
    back, mode = forward_kinematics(movers)
    np.testing.assert_allclose(back, poses, atol=1e-9)
    np.testing.assert_array_equal(mode, modes)


def test_spec_check_values():
    # z_p range from the linkage: z at alpha = 0, z_m = 1 mm is 0.36173 .. 0.41437 m (the accuracy table's range).
    assert G.z_p_min + 0.001 + G.n == pytest.approx(0.36173, abs=5e-6)
    assert G.z_p_max + 0.001 + G.n == pytest.approx(0.41437, abs=5e-6)
    # At the lowest platform, single-track mode puts mover 3 right below the platform (d3 = 0).
    low = np.array([0.48, 0.36, 0.36173, 0.0, 0.0, 0.0, 0.0])
    movers = inverse_kinematics(low, single_track=True)
    np.testing.assert_allclose(movers[2, :2], [0.48, 0.36], atol=1e-4)
    # Corrected d12 = 2 (sqrt(k12^2 - (z_p - z_b12 - z_t12)^2) + x_b12 + x_t12), by hand at the top height.
    top = np.array([0.48, 0.36, 0.41437, 0.0, 0.0, 0.0, 0.0])
    d12 = 2 * (np.sqrt(0.182**2 - (0.22037 - 0.05811 - 0.0484) ** 2) + 0.030 + 0.066)
    movers = inverse_kinematics(top)
    np.testing.assert_allclose(movers[1, 0] - movers[0, 0], d12, atol=1e-6)
    np.testing.assert_allclose(movers[2, :2], [0.48, 0.36 - 0.096], atol=1e-6)  # linkage k3 vertical: d3 = 0.096
    # s3 in SI: -182.4376 deg per mm of finger opening.
    assert G.s3_rad_per_m == pytest.approx(np.radians(-182.4376) * 1000, rel=1e-12)
    assert G.s3_rad_per_m == pytest.approx(-3184.19, rel=1e-4)  # SPEC §3 quotes it rounded
    opened = top.copy()
    opened[6] = 0.010
    assert inverse_kinematics(opened)[2, 2] == pytest.approx(np.radians(-1824.376), rel=1e-6)


def test_gamma_turns_the_platform_and_alpha_beta_turn_movers_one_and_two():
    pose = np.array([0.48, 0.36, 0.38, -0.4, 0.25, np.pi / 2, 0.0])
    movers = inverse_kinematics(pose)
    z_p = 0.38 - G.n * np.cos(-0.4) - 0.001
    d12, d3 = mover_distances(z_p)
    x_p, y_p = 0.48 + G.n * np.sin(0.4), 0.36  # gamma = 90 deg: the gripper leans towards -x
    np.testing.assert_allclose(movers[0], [x_p, y_p - d12 / 2, -G.s1 * (-0.4 + 0.25) + np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(movers[1], [x_p, y_p + d12 / 2, G.s2 * (-0.4 - 0.25) + np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(movers[2], [x_p + d3, y_p, -0.4 + np.pi / 2], atol=1e-12)


def test_nan_and_inf_input_name_the_entries():
    poses = np.zeros((3, 7)) + [0.48, 0.36, 0.38, 0, 0, 0, 0]
    poses[1, 3] = np.nan
    poses[2, 6] = np.inf
    with pytest.raises(ValueError, match=r"pose\[1\]\.alpha.*pose\[2\]\.finger_opening"):
        inverse_kinematics(poses)
    movers = inverse_kinematics(poses[:1])
    movers[0, 2, 2] = -np.inf
    with pytest.raises(ValueError, match=r"movers\[0, 2\]\.gamma"):
        forward_kinematics(movers)
    with pytest.raises(ValueError, match="non-finite"):
        check_workspace(poses)


def test_unreachable_and_malformed_input_errors():
    with pytest.raises(ValueError, match=r"unreachable pose.*platform height.*allowed \[0\.16773, 0\.22037\]"):
        inverse_kinematics([0.48, 0.36, 0.50, 0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 7\)"):
        inverse_kinematics(np.zeros(6))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3, 3\)"):
        forward_kinematics(np.zeros((3, 2)))
    movers = inverse_kinematics([0.48, 0.36, 0.38, 0, 0, 0, 0])
    movers[1, 0] += 0.2  # movers 1 and 2 pulled further apart than the linkage reaches
    with pytest.raises(ValueError, match="mover 1-2 distance"):
        forward_kinematics(movers)


@pytest.mark.parametrize(
    ("pose", "single_track", "expected"),
    [
        ((0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.01), False, Limit.NONE),
        ((0.48, 0.36, 0.45, 0.0, 0.0, 0.0, 0.01), False, Limit.PLATFORM_HEIGHT),
        ((0.48, 0.36, 0.38, 0.1, 0.0, 0.0, 0.01), False, Limit.ALPHA),
        ((0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.02), False, Limit.FINGER_OPENING),
        ((0.48, 0.60, 0.005, -np.pi, 0.0, 0.0, 0.01), False, Limit.GRIPPER_TOO_LOW),
        ((0.10, 0.36, 0.38, 0.0, 0.0, 0.0, 0.01), False, Limit.OFF_TILES),
        ((0.48, 0.20, 0.38, 0.0, 0.0, 0.0, 0.01), False, Limit.OFF_TILES),  # mover 3 below y = 0
        ((0.48, 0.20, 0.38, 0.0, 0.0, 0.0, 0.01), True, Limit.NONE),  # single-track keeps mover 3 close
    ],
)
def test_workspace_check_names_the_broken_limit(pose, single_track, expected):
    flags = check_workspace(np.array(pose), single_track, TileLayout.grid(4, 3))
    assert int(flags) == expected
    assert describe_limits(flags) == [limit.name for limit in Limit if limit and expected & limit]


def test_workspace_detects_movers_over_a_hole_and_overlapping_movers():
    pose = np.array([0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.01])  # mover 1 over tile (0, 1), x in [0, 0.24)
    assert check_workspace(pose, False, TileLayout.grid(4, 3, holes=((0, 1),))) == Limit.OFF_TILES
    assert check_workspace(pose, False, TileLayout.grid(4, 3, holes=((3, 0),))) == Limit.NONE
    small = np.array(pose)
    flags = check_workspace(small, False, None, mover_size_m=0.5)  # footprints larger than the mover spacing
    assert flags & Limit.MOVER_OVERLAP


def test_lowest_pad_height_matches_the_pad_boxes_of_the_model():
    """The workspace's pad model against the MJCF: the lowest corner of the two pad geoms, as MuJoCo places them."""
    from magbot_rl.sim.simulation import Simulation

    sim = Simulation()
    for pose in ([0.48, 0.36, 0.03, -2.6, 0.9, 0.3, 0.010], [0.48, 0.60, 0.25, -1.2, -2.0, 0.0, 0.004]):
        sim.reset(magbot_poses=np.array([pose]))
        model, data = sim.model, sim.data
        lowest = np.inf
        for side in ("left", "right"):
            geom = model.geom(f"magbot0/pad_{side}").id
            corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * model.geom_size[geom]
            world = data.geom_xpos[geom] + corners @ data.geom_xmat[geom].reshape(3, 3).T
            lowest = min(lowest, world[:, 2].min())
        np.testing.assert_allclose(lowest_pad_height(np.array(pose)), lowest, atol=2e-5)
