"""The simulation follows the kinematics, switches modes, grasps and carries the cube, respects the motion limits,
classifies collisions (also between control steps) and rejects bad commands."""

import numpy as np
import pytest

from magbot_rl import GEOMETRY, TileLayout, sample_reachable_poses
from magbot_rl.control.planner import MotionLimits
from magbot_rl.model.layout import squares_overlap
from magbot_rl.model.scene import MagBotConfig, PedestalConfig, SceneConfig
from magbot_rl.sim.simulation import Simulation
from tests.conftest import CUBE_XYZ, assert_pose_close, grasp_scene

SETTLE_PERIODS = 50  # 2 s at the default 40 ms period


@pytest.mark.parametrize("single_track", [False, True])
def test_measured_pose_follows_the_kinematics_for_random_static_poses(single_track):
    start = (0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.008)
    sim = Simulation(SceneConfig(magbots=(MagBotConfig(start, single_track),)))
    rng = np.random.default_rng(11 + single_track)
    poses = sample_reachable_poses(rng, 24, sim.scene.layout, single_track, gamma_range_rad=(-np.pi, np.pi))
    for pose in poses:
        sim.command_gripper(pose)
        sim.step(SETTLE_PERIODS)
        assert_pose_close(sim.gripper_pose(), pose)
        assert sim.single_track() == single_track
    assert sim.warnings() == {}


def test_mode_switch_default_single_track_default_without_collision():
    sim = Simulation()
    default_pose = np.array([0.46, 0.38, 0.37, -0.3, 0.2, 0.1, 0.006])
    single_pose = np.array([0.50, 0.34, 0.38, -0.1, -0.4, -0.15, 0.012])
    sim.command_gripper(default_pose)
    sim.step(SETTLE_PERIODS)
    for pose, single_track in ((single_pose, True), (default_pose, False)):
        sim.command_gripper(pose, single_track)
        seen = sim.step(1)
        assert sim.switching_mode()
        top = 0.0
        while sim.switching_mode():
            seen = seen.union(sim.step(1))
            top = max(top, sim.gripper_setpoint()[2] - GEOMETRY.n * np.cos(sim.gripper_setpoint()[3]) - 0.001)
            assert sim.time_s < 30, "mode switch did not finish"
        assert top == pytest.approx(GEOMETRY.z_p_max, abs=1e-6)  # it went through the top height
        seen = seen.union(sim.step(SETTLE_PERIODS))
        assert not seen, seen
        assert sim.single_track() == single_track
        mover3_side = (sim.mover_poses()[2, :2] - sim.mover_poses()[:2, :2].mean(0)) @ [
            np.sin(pose[5]),
            -np.cos(pose[5]),
        ]
        assert (mover3_side < GEOMETRY.y_b3 + GEOMETRY.y_t3) == single_track  # mover 3 really crossed over
        assert_pose_close(sim.gripper_pose(), pose)
    assert sim.warnings() == {}


def test_grasp_lift_5cm_and_carry_03m_at_half_a_metre_per_second():
    sim = Simulation(grasp_scene())
    x, y, z = CUBE_XYZ
    cube_adr = sim.model.joint("cube0/cube").qposadr[0]

    def cube_position():
        return sim.data.qpos[cube_adr : cube_adr + 3].copy()

    def go(pose_xyz_f, periods):
        sim.command_gripper(np.array([*pose_xyz_f[:3], -np.pi / 2, 0.0, 0.0, pose_xyz_f[3]]))
        return sim.step(periods)

    assert not go((x, y, z + 0.001, 0.017), 25)  # slide the open fingers around the cube
    assert not go((x, y, z + 0.001, 0.010), 40)  # close: the pads squeeze the 16 mm cube
    assert 0.0155 < sim.finger_opening() < 0.0161  # stopped by the cube, not at the commanded 10 mm
    assert not go((x, y, z + 0.051, 0.010), 25)
    lifted = cube_position()
    assert lifted[2] - z == pytest.approx(0.05, abs=0.002)
    speed, period = 0.5, sim.control_period_s
    for k in range(1, int(round(0.3 / (speed * period))) + 1):  # stream a 0.5 m/s trajectory, 20 mm per period
        assert not go((x + speed * period * k, y, z + 0.051, 0.010), 1)
    sim.step(25)
    carried = cube_position()
    np.testing.assert_allclose(carried - lifted, [0.3, 0.0, 0.0], atol=0.002)
    gripper = sim.gripper_pose()
    assert np.linalg.norm(carried - gripper[:3]) < 0.003  # still between the pads
    assert sim.warnings() == {}


def test_sixty_seconds_of_random_valid_targets_stay_finite():
    sim = Simulation(seed=5)
    rng = np.random.default_rng(5)
    switches = 0
    for second in range(60):
        single_track = bool(rng.integers(2))
        target = sample_reachable_poses(rng, 1, sim.scene.layout, single_track)[0]
        try:
            sim.command_gripper(target, single_track)
            switches += single_track != sim.single_track()
        except ValueError as error:  # raising the platform here would put a mover off the tiles
            assert "cannot switch mode here" in str(error)
            sim.command_gripper(sample_reachable_poses(rng, 1, sim.scene.layout, sim.single_track())[0])
        sim.step(25)
        measured = np.concatenate([sim.gripper_pose(), sim.mover_poses().ravel(), sim.mover_wrenches().ravel()])
        assert np.isfinite(measured).all(), f"non-finite state after {second + 1} s"
    assert np.isfinite(sim.data.qpos).all() and np.isfinite(sim.data.qvel).all()
    assert switches >= 10
    assert sim.warnings() == {}


def test_setpoints_respect_the_motion_limits():
    limits = MotionLimits()
    sim = Simulation(limits=limits)
    rng = np.random.default_rng(2)
    dt = sim.model.opt.timestep
    worst_speed = worst_accel = worst_yaw_rate = 0.0
    for target in sample_reachable_poses(rng, 12, sim.scene.layout):
        sim.command_gripper(target)
        previous_velocity = None
        for _ in range(30):
            sim.step()
            plan = sim.last_mover_setpoints()
            velocity = np.diff(plan, axis=0) / dt  # (steps, movers, 3)
            worst_speed = max(worst_speed, np.linalg.norm(velocity[..., :2], axis=-1).max())
            worst_yaw_rate = max(worst_yaw_rate, np.abs(velocity[..., 2]).max())
            mean_velocity = (plan[-1] - plan[0]) / sim.control_period_s
            if previous_velocity is not None:
                accel = (mean_velocity - previous_velocity) / sim.control_period_s
                worst_accel = max(worst_accel, np.linalg.norm(accel[..., :2], axis=-1).max())
            previous_velocity = mean_velocity
    assert 1.0 < worst_speed <= limits.speed_m_s * 1.02
    assert worst_accel <= limits.accel_m_s2 * 1.05
    assert 10.0 < worst_yaw_rate <= limits.yaw_rate_rad_s * 1.02


def test_movers_driven_into_each_other_collide_and_the_contact_is_not_missed():
    scene = SceneConfig(magbots=(), free_movers=((0.2, 0.36, 0.0), (0.76, 0.36, 0.0)))
    sim = Simulation(scene)
    first_hit = None
    for period in range(40):
        # Head for each other's start, i.e. through each other: the boxes must touch on the way.
        sim.command_movers(np.array([[0.76, 0.36, 0.0], [0.2, 0.36, 0.0]]))
        if sim.step() and first_hit is None:
            first_hit = period
    assert first_hit is not None
    sim.reset()
    sim.command_movers(np.array([[0.76, 0.36, 0.0], [0.2, 0.36, 0.0]]))
    assert (0, 1) in sim.step(first_hit + 1).mover_mover


def test_mover_driven_over_a_hole_is_off_the_tiles():
    scene = SceneConfig(layout=TileLayout.grid(4, 3, holes=((2, 1),)), magbots=(), free_movers=((0.12, 0.36, 0.0),))
    sim = Simulation(scene)
    sim.command_movers(np.array([[0.36, 0.36, 0.0]]))  # flush against the hole's edge: still on the tiles
    assert not sim.step(25)
    sim.command_movers(np.array([[0.60, 0.36, 0.0]]))  # into the hole
    seen = sim.step(25)
    assert seen.mover_off_tiles == (0,)
    assert seen.counts() == {"mover_mover": 0, "mover_off_tiles": 1, "magbot_tiles": 0, "magbot_objects": 0}


def test_turning_at_the_layout_edge_sweeps_the_corners_off_the_tiles():
    sim = Simulation(SceneConfig(magbots=(), free_movers=((0.0775, 0.36, 0.0),)))  # flush with the edge
    assert not sim.step(2)
    sim.command_movers(np.array([[0.0775, 0.36, np.pi / 4]]))
    assert sim.step(10).mover_off_tiles == (0,)


def test_a_contact_that_starts_and_ends_between_control_steps_is_seen():
    """Mover 1 grazes the corner of mover 0 (turned 45 deg) in passing; with a 100 ms control period the
    footprints overlap at neither end of the period in which they touch."""
    lane_y = 0.30 + 0.0775 * np.sqrt(2) + 0.0775 - 0.002  # the corner reaches 2 mm into mover 1's lane
    scene = SceneConfig(magbots=(), free_movers=((0.48, 0.30, np.pi / 4), (0.16, lane_y, 0.0)))
    sim = Simulation(scene, control_period_s=0.1)
    sim.command_movers(np.array([[0.81, lane_y, 0.0]]), [1])

    def overlapping():
        p = sim.mover_poses()
        return bool(squares_overlap(p[0, :2], p[0, 5], p[1, :2], p[1, 5]))

    unseen_at_period_ends = []
    for _ in range(8):
        before = overlapping()
        touched = (0, 1) in sim.step().mover_mover
        unseen_at_period_ends.append(touched and not before and not overlapping())
    assert any(unseen_at_period_ends)


def test_gripper_against_an_object_and_against_the_tiles_is_a_collision():
    x, y, z = CUBE_XYZ
    scene = SceneConfig(
        layout=TileLayout.grid(5, 4),
        magbots=(MagBotConfig((x, y - 0.06, z + 0.001, -np.pi / 2, 0.0, 0.0, 0.005)),),
        pedestals=(PedestalConfig((x, y), (0.03, 0.03), z + 0.01),),
    )
    sim = Simulation(scene)
    sim.command_gripper(np.array([x, y, z + 0.001, -np.pi / 2, 0.0, 0.0, 0.005]))  # into the pedestal's side
    assert (0, "pedestal0") in sim.step(25).magbot_objects

    low = np.array([0.48, 0.60, 0.012, -np.pi, 0.0, 0.0, 0.005])  # pointing down, just above the safe height
    sim = Simulation(SceneConfig(magbots=(MagBotConfig(tuple(low)),)))
    assert not sim.step(5)
    sim.data.qpos[sim.model.joint("magbot0/platform").qposadr[0] + 2] -= 0.006  # knock it 6 mm down
    assert 0 in sim.step(1).magbot_tiles


def test_reset_is_seeded_and_restores_the_start():
    sim = Simulation(seed=3)
    sim.reset(seed=3, randomize=True)
    first = sim.gripper_pose()
    sim.command_gripper(sample_reachable_poses(np.random.default_rng(0), 1, sim.scene.layout)[0])
    sim.step(10)
    moved = sim.data.qpos.copy()
    sim.reset(seed=3, randomize=True)
    np.testing.assert_allclose(sim.gripper_pose(), first, atol=1e-12)
    sim.command_gripper(sample_reachable_poses(np.random.default_rng(0), 1, sim.scene.layout)[0])
    sim.step(10)
    np.testing.assert_array_equal(sim.data.qpos, moved)  # deterministic physics
    sim.reset()
    np.testing.assert_allclose(sim.gripper_pose(), sim.scene.magbots[0].pose, atol=1e-9)
    assert sim.time_s == 0.0


def test_bad_commands_give_clear_errors_and_change_nothing():
    sim = Simulation()
    before = sim.gripper_setpoint()
    with pytest.raises(ValueError, match=r"pose\[\]\.beta"):
        sim.command_gripper(np.array([0.48, 0.36, 0.38, 0.0, np.nan, 0.0, 0.01]))
    with pytest.raises(ValueError, match="unreachable.*PLATFORM_HEIGHT"):
        sim.command_gripper(np.array([0.48, 0.36, 0.50, 0.0, 0.0, 0.0, 0.01]))
    with pytest.raises(ValueError, match="unreachable.*OFF_TILES"):
        sim.command_gripper(np.array([0.05, 0.36, 0.38, 0.0, 0.0, 0.0, 0.01]))
    with pytest.raises(ValueError, match=r"targets\[0\]\.x"):
        sim.command_movers(np.array([[np.inf, 0.3, 0.0]]), [0])
    with pytest.raises(ValueError, match="one target per mover index"):
        sim.command_movers(np.zeros((1, 3)), [7])
    with pytest.raises(ValueError, match="n_periods must be a non-negative integer"):
        sim.step(2.5)
    sim.step(5)
    np.testing.assert_allclose(sim.gripper_setpoint(), before)
    with pytest.raises(ValueError, match="multiple of the 0.001 s physics step"):
        Simulation(control_period_s=0.0405)
    with pytest.raises(ValueError, match="MotionLimits.speed_m_s must be a positive"):
        MotionLimits(speed_m_s=-1.0)
    with pytest.raises(ValueError, match="breaks"):
        SceneConfig(magbots=(MagBotConfig((0.48, 0.36, 0.6, 0, 0, 0, 0)),))
