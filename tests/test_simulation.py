"""The simulation follows the kinematics (settled, and in motion under the scripted experts), switches modes,
grasps and carries the cube, respects the motion limits, classifies collisions (also between control steps) and
rejects bad commands."""

import dataclasses

import gymnasium
import mujoco
import numpy as np
import pytest

from magbot_rl import GEOMETRY, MOVER, TileLayout, check_workspace, sample_reachable_poses
from magbot_rl.control.planner import MotionLimits
from magbot_rl.experts import expert_for
from magbot_rl.model.kinematics import mover_distances
from magbot_rl.model.layout import squares_overlap
from magbot_rl.model.scene import CubeConfig, MagBotConfig, PedestalConfig, SceneConfig
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import Simulation
from tests.conftest import CUBE_XYZ, POSITION_TOL_M, assert_pose_close, grasp_scene

SETTLE_PERIODS = 50  # 2 s at the default 40 ms period
N = 0.193  # alpha axis to gripper point (m), SPEC §3: how far a gripper holds a cube out beyond the tiles

# Largest distance (m, 3-D) of the measured gripper point from its set-point at the end of any control step of a
# scripted expert's episode; measured maxima over seeds 0..19 in the comments (seeds 0 and 1 are tested).
EXPERT_TRACKING_BOUND_M = {
    "Reach-v0": 1.25e-3,  # 1.005 mm
    "PickPlace-v0": 1.5e-3,  # 1.234 mm, at the second step, as the first motion starts
    "Transport-v0": 1.0e-3,  # 0.777 mm, carrying the cube at 0.5 m/s
    "SingleTrack-v0": 0.9e-3,  # 0.695 mm, mode switches included
}


def _assert_settled(magbot, expected: np.ndarray) -> None:
    """The gripper point within 1 mm of ``expected`` as a 3-D distance (not per axis), the angles and the opening
    within conftest's tolerances."""
    measured = magbot.gripper_pose()
    error_m = np.linalg.norm(measured[:3] - expected[:3])
    assert error_m <= POSITION_TOL_M, f"gripper point {error_m * 1e3:.3f} mm from {expected[:3].round(4).tolist()}"
    assert_pose_close(measured, expected)


@pytest.mark.parametrize("single_track", [False, True])
def test_measured_pose_follows_the_kinematics_for_random_static_poses(single_track):
    # An 8 x 6 floor and poses around its middle: there the straight way from one pose to the next stays clean.
    start = (0.96, 0.72, 0.38, 0.0, 0.0, 0.0, 0.008)
    sim = Simulation(SceneConfig(layout=TileLayout.grid(8, 6), magbots=(MagBotConfig(start, single_track),)))
    rng = np.random.default_rng(11 + single_track)
    poses = sample_reachable_poses(rng, 400, sim.scene.layout, single_track, gamma_range_rad=(-np.pi, np.pi))
    poses = poses[(np.abs(poses[:, 0] - 0.96) < 0.4) & (np.abs(poses[:, 1] - 0.72) < 0.3)][:24]
    magbot, reached = sim.magbots[0], 0
    for pose in poses:
        # The straight way there may cross poses that would leave the tiles: then it stops short, on the way.
        reached += magbot.command_gripper(pose).projection < 1e-9
        sim.step(SETTLE_PERIODS)
        _assert_settled(magbot, magbot.gripper_target())  # measured at most 0.64 mm default, 0.41 single-track
        assert magbot.single_track() == single_track
    assert reached >= 20
    assert sim.warnings() == {}


def test_mode_switch_default_single_track_default_without_collision():
    sim = Simulation()
    default_pose = np.array([0.46, 0.38, 0.37, -0.3, 0.2, 0.1, 0.006])
    single_pose = np.array([0.50, 0.34, 0.38, -0.1, -0.4, -0.15, 0.012])
    sim.magbots[0].command_gripper(default_pose)
    sim.step(SETTLE_PERIODS)
    for pose, single_track in ((single_pose, True), (default_pose, False)):
        sim.magbots[0].command_gripper(pose, single_track)
        seen = sim.step(1)
        assert sim.magbots[0].switching_mode()
        closest = np.inf  # the mover 1-2 distance is smallest at the top height, where the modes meet
        while sim.magbots[0].switching_mode():
            seen = seen.union(sim.step(1))
            plan = sim.last_mover_setpoints()
            closest = min(closest, np.linalg.norm(plan[:, 1, :2] - plan[:, 0, :2], axis=-1).min())
            assert sim.time_s < 30, "mode switch did not finish"
        assert closest == pytest.approx(mover_distances(GEOMETRY.z_p_max)[0], abs=1e-6)  # it went over the top
        seen = seen.union(sim.step(SETTLE_PERIODS))
        assert not seen, seen
        assert sim.magbots[0].single_track() == single_track
        movers = sim.magbots[0].mover_poses()
        mover3_side = (movers[2, :2] - movers[:2, :2].mean(0)) @ [
            np.sin(pose[5]),
            -np.cos(pose[5]),
        ]
        assert (mover3_side < GEOMETRY.y_b3 + GEOMETRY.y_t3) == single_track  # mover 3 really crossed over
        _assert_settled(sim.magbots[0], pose)
    assert sim.warnings() == {}


@pytest.mark.parametrize("env_name", list(EXPERT_TRACKING_BOUND_M))
def test_the_gripper_keeps_to_its_set_point_while_the_scripted_experts_move(env_name):
    """Tracking in motion, not only after settling: at every control step of two whole expert episodes the
    measured gripper point is within ``EXPERT_TRACKING_BOUND_M`` of its planned set-point."""
    env = gymnasium.make(f"envs:MagBot/{env_name}")
    act = expert_for(env)
    worst_m = travelled_m = 0.0
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        act.reset()
        magbot = env.unwrapped.sim.magbots[0]
        previous = magbot.gripper_setpoint()[:3]
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(act(obs))
            setpoint = magbot.gripper_setpoint()[:3]
            worst_m = max(worst_m, float(np.linalg.norm(magbot.gripper_pose()[:3] - setpoint)))
            travelled_m += float(np.linalg.norm(setpoint - previous))
            previous, done = setpoint, terminated or truncated
    env.close()
    assert travelled_m > 0.1, f"the set-point moved only {travelled_m:.3f} m"
    assert worst_m <= EXPERT_TRACKING_BOUND_M[env_name], f"gripper {worst_m * 1e3:.3f} mm from its set-point"


def test_grasp_lift_5cm_and_carry_03m_at_half_a_metre_per_second():
    sim = Simulation(grasp_scene())
    x, y, z = CUBE_XYZ
    cube_adr = sim.model.joint("cube0/cube").qposadr[0]

    def cube_position():
        return sim.data.qpos[cube_adr : cube_adr + 3].copy()

    def go(pose_xyz_f, periods):
        sim.magbots[0].command_gripper(np.array([*pose_xyz_f[:3], -np.pi / 2, 0.0, 0.0, pose_xyz_f[3]]))
        return sim.step(periods)

    assert not go((x, y, z + 0.001, 0.017), 25)  # slide the open fingers around the cube
    assert not go((x, y, z + 0.001, 0.010), 40)  # close: the pads squeeze the 16 mm cube
    assert 0.0155 < sim.magbots[0].finger_opening() < 0.0161  # stopped by the cube, not at the commanded 10 mm
    assert not go((x, y, z + 0.051, 0.010), 25)
    lifted = cube_position()
    assert lifted[2] - z == pytest.approx(0.05, abs=0.002)
    speed, period = 0.5, sim.control_period_s
    for k in range(1, int(round(0.3 / (speed * period))) + 1):  # stream a 0.5 m/s trajectory, 20 mm per period
        assert not go((x + speed * period * k, y, z + 0.051, 0.010), 1)
    sim.step(25)
    carried = cube_position()
    np.testing.assert_allclose(carried - lifted, [0.3, 0.0, 0.0], atol=0.002)
    gripper = sim.magbots[0].gripper_pose()
    assert np.linalg.norm(carried - gripper[:3]) < 0.003  # still between the pads
    assert sim.warnings() == {}


def test_sixty_seconds_of_random_valid_targets_stay_finite():
    sim = Simulation(seed=5)
    rng = np.random.default_rng(5)
    switches = 0
    for second in range(60):
        single_track = bool(rng.integers(2))
        target = sample_reachable_poses(rng, 1, sim.scene.layout, single_track)[0]
        magbot = sim.magbots[0]
        before = magbot.single_track()
        magbot.command_gripper(target, single_track)  # projected where the way there would leave the tiles
        sim.step(25)
        switches += before != magbot.single_track()
        measured = np.concatenate(
            [magbot.gripper_pose(), magbot.mover_poses().ravel(), magbot.mover_wrenches().ravel()]
        )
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
        sim.magbots[0].command_gripper(target)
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

    def head_for_each_other():  # each other's start, i.e. through each other: the boxes must touch on the way
        sim.movers[0].command(np.array([0.76, 0.36, 0.0]))
        sim.movers[1].command(np.array([0.2, 0.36, 0.0]))

    for period in range(40):
        head_for_each_other()
        if sim.step() and first_hit is None:
            first_hit = period
    assert first_hit is not None
    sim.reset()
    head_for_each_other()
    assert (0, 1) in sim.step(first_hit + 1).mover_mover


def test_a_mover_command_stops_at_a_hole_and_a_raw_one_goes_off_the_tiles():
    scene = SceneConfig(layout=TileLayout.grid(4, 3, holes=((2, 1),)), magbots=(), free_movers=((0.12, 0.36, 0.0),))
    sim = Simulation(scene)
    mover = sim.movers[0]
    report = mover.command(np.array([0.60, 0.36, 0.0]))  # into the hole: shortened to its edge (and the margin)
    assert not sim.step(25)
    edge = 0.48 - 0.0775 - sim.workspace_margin_m
    assert mover.pose()[0] == pytest.approx(edge, abs=1e-4)
    assert report.projection == pytest.approx(0.60 - edge, abs=1e-3)
    mover.command_unsafe(np.array([0.60, 0.36, 0.0]))  # the explicit raw command goes where it is sent
    seen = sim.step(25)
    assert seen.mover_off_tiles == (0,)
    assert seen.counts() == {kind: int(kind == "mover_off_tiles") for kind in Collisions.kinds()}


def test_turning_at_the_layout_edge_sweeps_the_corners_off_the_tiles():
    sim = Simulation(SceneConfig(magbots=(), free_movers=((0.0775, 0.36, 0.0),)))  # flush with the edge
    assert not sim.step(2)
    report = sim.movers[0].command(np.array([0.0775, 0.36, np.pi / 4]))  # would sweep a corner off: refused
    assert report.refused and not sim.step(10)
    sim.movers[0].command_unsafe(np.array([0.0775, 0.36, np.pi / 4]))
    assert sim.step(10).mover_off_tiles == (0,)


def test_a_contact_that_starts_and_ends_between_control_steps_is_seen():
    """Mover 1 grazes the corner of mover 0 (turned 45 deg) in passing; with a 100 ms control period the
    footprints overlap at neither end of the period in which they touch."""
    lane_y = 0.30 + 0.0775 * np.sqrt(2) + 0.0775 - 0.002  # the corner reaches 2 mm into mover 1's lane
    scene = SceneConfig(magbots=(), free_movers=((0.48, 0.30, np.pi / 4), (0.16, lane_y, 0.0)))
    sim = Simulation(scene, control_period_s=0.1)
    sim.movers[1].command(np.array([0.81, lane_y, 0.0]))

    def overlapping():
        a, b = sim.movers[0].pose(), sim.movers[1].pose()
        return bool(squares_overlap(a[:2], a[5], b[:2], b[5]))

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
    sim.magbots[0].command_gripper(np.array([x, y, z + 0.001, -np.pi / 2, 0.0, 0.0, 0.005]))  # into the pedestal's side
    assert (0, "pedestal0") in sim.step(25).magbot_objects

    low = np.array([0.48, 0.60, 0.012, -np.pi, 0.0, 0.0, 0.005])  # pointing down, just above the safe height
    sim = Simulation(SceneConfig(magbots=(MagBotConfig(tuple(low)),)))
    assert not sim.step(5)
    sim.data.qpos[sim.model.joint("magbot0/platform").qposadr[0] + 2] -= 0.006  # knock it 6 mm down
    assert 0 in sim.step(1).magbot_tiles


def test_reset_is_seeded_and_restores_the_start():
    sim = Simulation(seed=3)
    sim.reset(seed=3, randomize=True)
    first = sim.magbots[0].gripper_pose()
    sim.magbots[0].command_gripper(sample_reachable_poses(np.random.default_rng(0), 1, sim.scene.layout)[0])
    sim.step(10)
    moved = sim.data.qpos.copy()
    sim.reset(seed=3, randomize=True)
    np.testing.assert_allclose(sim.magbots[0].gripper_pose(), first, atol=1e-12)
    sim.magbots[0].command_gripper(sample_reachable_poses(np.random.default_rng(0), 1, sim.scene.layout)[0])
    sim.step(10)
    np.testing.assert_array_equal(sim.data.qpos, moved)  # deterministic physics
    sim.reset()
    np.testing.assert_allclose(sim.magbots[0].gripper_pose(), sim.scene.magbots[0].pose, atol=1e-9)
    assert sim.time_s == 0.0


def test_unreachable_commands_are_projected_and_bad_ones_give_clear_errors():
    sim = Simulation()
    magbot = sim.magbots[0]
    before = magbot.gripper_setpoint()
    with pytest.raises(ValueError, match=r"pose\[\]\.beta"):
        magbot.command_gripper(np.array([0.48, 0.36, 0.38, 0.0, np.nan, 0.0, 0.01]))
    with pytest.raises(ValueError, match=r"targets\[0\]\.x"):
        magbot.command_movers(np.array([[np.inf, 0.3, 0.0], [0, 0, 0], [0, 0, 0]]))
    with pytest.raises(ValueError, match=r"shape \(3, 3\)"):
        magbot.command_movers(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="carries MagBot 0"):
        sim.movers[1].command(np.zeros(3))
    # Too high: the platform height is clipped at its top; off the tiles: shortened to the tiles' edge.
    report = magbot.command_gripper(np.array([0.48, 0.36, 0.50, 0.0, 0.0, 0.0, 0.01]))
    top = GEOMETRY.z_p_max + GEOMETRY.n + 0.001
    assert magbot.gripper_target()[2] == pytest.approx(top, abs=1e-9)
    assert report.projection == pytest.approx(0.50 - top, abs=1e-6) and not report.refused
    report = magbot.command_gripper(np.array([0.05, 0.36, top, 0.0, 0.0, 0.0, 0.01]))
    target, size = magbot.gripper_target(), MOVER.mover_size_m + 2 * sim.workspace_margin_m
    assert check_workspace(target, False, sim.scene.layout, mover_size_m=size) == 0 and 0.05 < target[0] < 0.48
    beyond = target - [0.001, 0, 0, 0, 0, 0, 0]  # stopped at the edge, margin kept
    assert check_workspace(beyond, False, sim.scene.layout, mover_size_m=size) != 0
    magbot.command_gripper(before)
    with pytest.raises(ValueError, match="n_periods must be a non-negative integer"):
        sim.step(2.5)
    sim.step(5)
    np.testing.assert_allclose(sim.magbots[0].gripper_setpoint(), before)
    with pytest.raises(ValueError, match="multiple of the 0.001 s physics step"):
        Simulation(control_period_s=0.0405)
    with pytest.raises(ValueError, match="MotionLimits.speed_m_s must be a positive"):
        MotionLimits(speed_m_s=-1.0)
    with pytest.raises(ValueError, match="breaks"):
        SceneConfig(magbots=(MagBotConfig((0.48, 0.36, 0.6, 0, 0, 0, 0)),))


def _moving_scene_with_everything() -> Simulation:
    """The grasp scene plus a free mover, a few periods into a gripper and a mover command."""
    scene = dataclasses.replace(grasp_scene(), free_movers=((1.05, 0.80, 0.0),))
    sim = Simulation(scene, seed=5)
    sim.magbots[0].command_gripper(np.array([0.42, 0.48, 0.20, -np.pi / 2, 0.0, 0.1, 0.017]))
    sim.movers[3].command(np.array([0.95, 0.75, 0.2]))
    sim.step(3)
    return sim


def _snapshot(sim: Simulation) -> dict:
    magbot = sim.magbots[0]
    return {
        "qpos": sim.data.qpos.copy(), "qvel": sim.data.qvel.copy(), "time": np.array(sim.time_s),
        "ctrl": sim.data.ctrl.copy(), "setpoints": sim.last_mover_setpoints(), "controls": sim.last_controls(),
        "gripper_target": magbot.gripper_target(), "mover_targets": magbot.mover_targets(),
        "pedestals": sim.model.body_pos.copy(), "rng": np.array(sim.rng.bit_generator.state["state"]["state"]),
    }  # fmt: skip


def test_a_refused_reset_or_scene_edit_changes_nothing():
    sim = _moving_scene_with_everything()
    before = _snapshot(sim)
    magbot_movers = sim.magbots[0].mover_setpoints()
    refusals = [
        (lambda: sim.reset(seed=1, free_movers=np.zeros((2, 3))), r"free_movers must have shape \(1, 3\)"),
        (lambda: sim.reset(seed=1, free_movers=[[np.nan, 0.5, 0.0]]), r"free_movers\[0\]\.x"),
        (lambda: sim.reset(free_movers=[[1.30, 0.5, 0.0]]), r"movers \[3\] start off the tile layout"),
        (lambda: sim.reset(free_movers=[magbot_movers[0]]), r"movers 0 and 3 overlap"),  # on MagBot's mover 1
        (lambda: sim.reset(seed=1, magbot_poses=np.zeros((1, 7))), "breaks"),
        (lambda: sim.reset(seed=1, magbot_poses=np.zeros((2, 7))), r"shape \(1, 7\)"),
        (lambda: sim.place_cube((1e300, 0.6, 0.1)), "off the"),
        (lambda: sim.place_cube((0.4, 0.5, 0.1), quat=(0.0, 0.0, 0.0, 0.0)), "non-zero"),
        (lambda: sim.place_cube((0.4, 0.5, 0.1), cube=1), r"cube must be an index in \[0, 1\)"),
        (lambda: sim.grip_cube(cube=1), r"cube must be an index in \[0, 1\)"),  # the pads were moved first
        (lambda: sim.grip_cube(magbot=-1), r"magbot must be an index"),
        (lambda: sim.move_pedestal((np.nan, 0.5)), r"centre_xy_m\[\]\.x"),
        (lambda: sim.move_pedestal((0.4, 1.5)), "off the"),
        (lambda: sim.move_pedestal((0.4, 0.5), pedestal=-1), r"pedestal must be an index"),
    ]
    for call, match in refusals:
        with pytest.raises(ValueError, match=match):
            call()
        after = _snapshot(sim)
        for key, value in before.items():
            np.testing.assert_array_equal(after[key], value, err_msg=f"{key} changed by a refusal ({match})")
    assert not sim.step(5)  # and it carries on as it was going
    # Accepted, the same calls do what they say.
    sim.reset(free_movers=[[0.95, 0.75, 0.2]])
    np.testing.assert_allclose(sim.movers[3].pose()[[0, 1, 5]], [0.95, 0.75, 0.2])
    sim.move_pedestal((0.5, 0.5))
    np.testing.assert_allclose(sim.model.body("pedestal0/pedestal").pos[:2], [0.5, 0.5])


def test_objects_with_non_finite_or_far_away_poses_are_refused():
    with pytest.raises(ValueError, match=r"CubeConfig\.position_m\[\]\.x"):
        CubeConfig((np.nan, 0.1, 0.008))
    with pytest.raises(ValueError, match="CubeConfig.quat must be a finite non-zero"):
        CubeConfig((0.4, 0.1, 0.008), quat=(np.inf, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="CubeConfig.mass_kg must be a finite number > 0"):
        CubeConfig((0.4, 0.1, 0.008), mass_kg=0.0)
    with pytest.raises(ValueError, match="PedestalConfig.size_xy_m must be two finite sizes > 0"):
        PedestalConfig((0.4, 0.1), (0.0, 0.02))
    # The 4 x 3 layout is 0.96 x 0.72 m; a 16 mm cube's centre may lie up to the gripper's reach N (0.193 m) plus
    # half its edge beyond the tiles, fall up to one edge below the tile surface, and float up to 1 m.
    allowed = r"allowed: x in \[-0\.201, 1\.161\], y in \[-0\.201, 0\.921\], z in \[-0\.016, 1\] m"
    for position in ((1.162, 0.3, 0.1), (0.4, -0.202, 0.1), (0.4, 0.3, -0.017), (0.4, 0.3, 1.01)):
        with pytest.raises(
            ValueError, match=r"cubes\[0\]\.position_m .* is off the 0\.96 x 0\.72 m tile layout; " + allowed
        ):
            SceneConfig(cubes=(CubeConfig(position),))
    with pytest.raises(ValueError, match=r"pedestals\[0\]"):
        SceneConfig(pedestals=(PedestalConfig((1.19, 0.3), (0.06, 0.06)),))  # 0.03 m beyond the bound
    sim = Simulation(SceneConfig(cubes=(CubeConfig((0.4, 0.6, 0.1)),)))
    sim.step(2)
    time_s = sim.time_s
    for position in ((1e300, 0.6, 0.1), (0.4, np.inf, 0.1), (0.4, 0.6, -1.0)):
        with pytest.raises(ValueError, match="off the|non-finite"):
            sim.place_cube(position)
    assert sim.time_s == time_s and sim.warnings() == {}  # nothing reached MuJoCo, whose reset would rewind time
    sim.place_cube((0.96 + N + 0.008, 0.6, 0.1))  # at the bound
    np.testing.assert_array_equal(sim.cube_pose()[0], [0.96 + N + 0.008, 0.6, 0.1])


def test_physics_warnings_count_until_reset_and_never_reset_the_scene():
    sim = Simulation(SceneConfig(cubes=(CubeConfig((0.4, 0.6, 0.1)),)))
    sim.step(3)
    time_s, movers = sim.time_s, sim.magbots[0].mover_poses()
    sim.data.qvel[sim.model.jnt_dofadr[sim.model.joint("cube0/cube").id]] = 1e11  # beyond MuJoCo's 1e10 limit
    sim.step(1)
    assert sim.warnings().get("mjWARN_BADQVEL", 0) >= 1
    # No reset to the model's origin (time 0, every mover at x = y = 0): the MagBot stands where it stood.
    assert sim.time_s > time_s
    np.testing.assert_allclose(sim.magbots[0].mover_poses(), movers, atol=1e-4)
    first = sim.warnings()
    sim.data.qvel[:] = 0.0
    sim.step(3)  # healthy again: the earlier warning is still reported, and nothing new
    assert sim.warnings() == first
    sim.reset()
    assert sim.warnings() == {}
    assert sim.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET  # what kept the scene
    # A state gone NaN inside a period (here through a NaN solver warm start): counted, and halted at the last
    # finite state, the period's start, so that every measurement stays finite.
    sim.step(2)
    start = sim.data.qpos.copy(), sim.time_s
    sim.data.qacc_warmstart[:] = np.nan
    sim.step(1)
    assert {"mjWARN_BADQACC", "non_finite_state"} <= set(sim.warnings())
    np.testing.assert_array_equal(sim.data.qpos, start[0])
    assert sim.time_s == start[1] and np.isfinite(sim.magbots[0].gripper_pose()).all()
    sim.step(2)
    assert sim.time_s == pytest.approx(start[1] + 2 * sim.control_period_s)  # it goes on from there


@pytest.mark.parametrize("env_id", ["envs:MagBot/Reach-v0", "envs:MagBot/PickPlace-v0"])
def test_a_period_run_in_parts_gives_what_one_call_gives(env_id):
    """The native vector env runs some periods in parts (``run_period(start, stop)``): every split gives, to the
    bit, the state, warm start, recorded states, sensors and warnings of one call; also where the physics halts at a
    warning (a NaN warm start here), inside a part of 10 steps followed by three more and at the end of a one-step
    part, after which the rest holds the halted state."""
    import copy

    env = gymnasium.make(env_id).unwrapped
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    splits = [(10, 20, 30), (1,), (1, 39), (7, 13, 33)]
    for t in range(12):
        report = env._command(rng.uniform(-1, 1, env.action_space.shape))
        env.sim.begin_period()
        if t in (4, 9):  # splits (10, 20, 30) and (1,)
            env.sim.data.qacc_warmstart[:] = np.nan
        parts = copy.deepcopy(env.sim)
        env.sim.run_period()
        edges = [0, *splits[t % len(splits)], parts.steps_per_period]
        for start, stop in zip(edges, edges[1:]):
            parts.run_period(start, stop)
        for name in ("qpos", "qvel", "qacc", "qacc_warmstart", "time", "sensordata"):
            np.testing.assert_array_equal(getattr(parts.data, name), getattr(env.sim.data, name), err_msg=name)
        np.testing.assert_array_equal(parts._states, env.sim._states)
        np.testing.assert_array_equal(parts._sensors, env.sim._sensors)
        env._outcome(report, env.sim.finish_period())
        parts.finish_period()
        assert parts.warnings() == env.sim.warnings()
    assert {"mjWARN_BADQACC", "non_finite_state"} <= set(env.sim.warnings())  # the halting path ran
    env.close()
