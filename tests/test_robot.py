"""The robot handles on a shared floor: collisions by kind and agent, commands that are safe along their whole
path, mover commands projected onto the linkage, and mode switches within the motion limits."""

import mujoco
import numpy as np
import pytest

from magbot_rl import GEOMETRY, MOVER, TileLayout, check_workspace
from magbot_rl.control.planner import MotionLimits
from magbot_rl.model.kinematics import inverse_kinematics, mover_distances
from magbot_rl.model.scene import MagBotConfig, PedestalConfig, SceneConfig
from magbot_rl.sim.simulation import Simulation

HORIZONTAL, DOWN = -np.pi / 2, -np.pi


def _drive(sim, command, periods):
    seen = sim.step(0)
    for _ in range(periods):
        command()
        seen = seen.union(sim.step())
    return seen


def test_a_magbot_driven_into_another_magbot_collides_with_it():
    """Grippers pointing at each other (horizontal, along x); MagBot 0 drives its gripper past the other's."""
    scene = SceneConfig(
        layout=TileLayout.grid(8, 3),
        magbots=(
            MagBotConfig((0.70, 0.36, 0.20, HORIZONTAL, 0.0, -np.pi / 2, 0.01)),
            MagBotConfig((1.20, 0.36, 0.20, HORIZONTAL, 0.0, np.pi / 2, 0.01)),
        ),
    )
    sim = Simulation(scene)
    assert not sim.step(2)
    target = np.array([1.30, 0.36, 0.20, HORIZONTAL, 0.0, -np.pi / 2, 0.01])
    seen = _drive(sim, lambda: sim.magbots[0].command_gripper(target), 40)
    assert seen.magbot_magbot == ((0, 1),)
    assert seen.mover_mover == () and seen.magbot_movers == ()  # the parts met, not the movers
    assert seen.for_magbot(1, sim.magbots[1].mover_indices)["magbot_magbot"] == 1


def test_a_free_mover_driven_under_a_magbot_hits_its_pads():
    """The gripper points down between movers 1 and 2, pads 6 mm above the tiles; a free mover drives in."""
    pose = (0.48, 0.36, 0.015, DOWN, 0.0, 0.0, 0.01)
    scene = SceneConfig(layout=TileLayout.grid(4, 4), magbots=(MagBotConfig(pose),), free_movers=((0.48, 0.80, 0.0),))
    sim = Simulation(scene)
    assert not sim.step(2)
    mover = sim.free_movers[0]
    seen = _drive(sim, lambda: mover.command(np.array([0.48, 0.36, 0.0])), 30)
    assert seen.magbot_movers == ((0, 3),)
    assert seen.for_magbot(0, sim.magbots[0].mover_indices)["magbot_movers"] == 1
    assert seen.mover_mover == ()  # it went between movers 1 and 2, not into them


def test_a_mover_command_stops_before_a_pedestal_and_a_raw_one_hits_it():
    pedestal = PedestalConfig((0.60, 0.36), (0.04, 0.04), 0.1)
    scene = SceneConfig(magbots=(), free_movers=((0.20, 0.36, 0.0),), pedestals=(pedestal,))
    sim = Simulation(scene)
    mover = sim.movers[0]
    report = mover.command(np.array([0.80, 0.36, 0.0]))  # through the pedestal: stopped before it
    assert not sim.step(40)
    stop_x = 0.60 - 0.02 - MOVER.mover_size_m / 2 - sim.workspace_margin_m
    assert stop_x - 6e-4 < mover.pose()[0] < stop_x + 1e-4 and report.projection > 0.2  # checked every 0.5 mm
    mover.command_unsafe(np.array([0.80, 0.36, 0.0]))
    assert sim.step(40).mover_objects == ((0, "pedestal0"),)


def test_a_finger_move_that_would_sweep_mover_3_off_the_tiles_is_shortened():
    """Mover 3 stands square 0.5 mm inside the margin at the layout's edge. A quarter turn of it (0.49 mm of finger
    travel) ends square again, so its end pose is fine, but half way its corners stick out 32 mm."""
    f = 2 * np.pi / abs(GEOMETRY.s3_rad_per_m)  # mover 3 yaw -2 pi: square to the tiles
    z = GEOMETRY.z_p_max - 0.01 + GEOMETRY.n + 0.001
    start = np.array([0.48, 0.0, z, 0.0, 0.0, 0.0, f])
    mover3_y = inverse_kinematics(start)[2, 1]
    start[1] += 0.0775 + 0.002 + 0.0005 - mover3_y  # mover 3's lower edge 2.5 mm above y = 0
    sim = Simulation(SceneConfig(magbots=(MagBotConfig(tuple(start)),)))
    magbot = sim.magbots[0]
    end = start.copy()
    end[6] += (np.pi / 2) / abs(GEOMETRY.s3_rad_per_m)
    assert check_workspace(end, False, sim.scene.layout) == 0  # the end alone looks fine
    report = magbot.command_gripper(end)
    assert magbot.gripper_target()[6] - f < 0.05e-3 and report.projection > 0.4e-3
    assert not sim.step(25)
    # The same movers sent raw (as the old end-point check let them go) really do leave the tiles.
    magbot.command_movers_unsafe(inverse_kinematics(end))
    assert 2 in sim.step(25).mover_off_tiles


def test_mover_commands_that_would_tear_the_linkage_are_projected_onto_it():
    sim = Simulation()
    magbot = sim.magbots[0]
    targets = magbot.mover_targets()
    targets[1, 0] += 0.05  # mover 2 5 cm further out: beyond the largest 1-2 distance of the linkage
    report = magbot.command_movers(targets)
    accepted = magbot.mover_targets()
    # Movers 1 and 2 as far apart as the linkage reaches (the lowest platform, SPEC section 4), not 5 cm further.
    reach = mover_distances(GEOMETRY.z_p_min)[0]
    assert np.linalg.norm(accepted[1, :2] - accepted[0, :2]) == pytest.approx(reach, abs=1e-6)
    assert report.strain_m > 0.02 and not report.refused
    seen = sim.step(50)
    assert not seen and sim.warnings() == {}
    assert magbot.strain_m() < 1e-3  # the chain is still closed
    movers = magbot.mover_poses()[:, [0, 1, 5]]
    np.testing.assert_allclose(movers, accepted, atol=1e-3)
    magbot.command_gripper(np.array(sim.scene.magbots[0].pose))  # pose control goes on as before
    assert not sim.step(25)


def test_raw_mover_commands_say_they_are_unsafe_and_do_tear_it():
    sim = Simulation()
    magbot = sim.magbots[0]
    targets = magbot.mover_targets()
    targets[1, 0] += 0.05
    magbot.command_movers_unsafe(targets)
    sim.step(50)
    assert magbot.strain_m() > 0.002  # the closing welds give way (3 mm) while the x actuator pushes at its limit


def _force_saturation(sim) -> float:
    """Largest share of its force range that a planar or yaw actuator of a mover asked for in the last period."""
    model, states, ctrl = sim.model, sim._states[0], sim._ctrl[0]
    act = sim._index.mover_actuator[:, [0, 1, 5]].ravel()
    qpos_adr, dof_adr = model.actuator_trnid[act, 0], model.jnt_dofadr[model.actuator_trnid[act, 0]]
    qpos = states[:, 1 + model.jnt_qposadr[qpos_adr]]
    qvel = states[:, 1 + model.nq + dof_adr]
    force = model.actuator_gainprm[act, 0] * ctrl[:, act] + model.actuator_biasprm[act, 1] * qpos
    force += model.actuator_biasprm[act, 2] * qvel
    return float((np.abs(force) / model.actuator_forcerange[act, 1]).max())


@pytest.mark.parametrize("height", ["lowest", "highest"])
def test_a_mode_switch_keeps_every_mover_within_the_motion_limits_at_1ms(height):
    limits = MotionLimits()
    z_p = GEOMETRY.z_p_min + 1e-4 if height == "lowest" else GEOMETRY.z_p_max
    pose = np.array([0.48, 0.40, z_p + GEOMETRY.n + 0.001, 0.0, 0.0, 0.0, 0.008])
    sim = Simulation(SceneConfig(magbots=(MagBotConfig(tuple(pose)),)))
    magbot = sim.magbots[0]
    plans, saturation = [sim.last_mover_setpoints()[-1:]], 0.0
    for single_track in (True, False):
        magbot.command_gripper(pose, single_track)
        for _ in range(60):
            assert not sim.step()
            plans.append(sim.last_mover_setpoints()[1:])
            saturation = max(saturation, _force_saturation(sim))
        assert magbot.single_track() == single_track and not magbot.switching_mode()
    path = np.concatenate(plans)[:, :3, :2]  # every 1 ms set-point, (steps, 3 movers, x y)
    velocity = np.diff(path, axis=0) / 0.001
    acceleration = np.diff(velocity, axis=0) / 0.001
    assert np.linalg.norm(velocity, axis=-1).max() <= limits.speed_m_s * 1.001
    assert np.linalg.norm(acceleration, axis=-1).max() <= limits.accel_m_s2 * 1.02
    assert saturation < 1.0, f"an actuator saturated ({saturation:.2f} of its force range)"
    assert sim.warnings() == {}


def test_contact_reading_needs_a_sensor_per_agent_not_per_pair():
    scene = SceneConfig(
        layout=TileLayout.grid(8, 6),
        magbots=tuple(MagBotConfig((0.4 + 0.8 * (b % 2), 0.4 + 0.6 * (b // 2), 0.38, 0, 0, 0, 0.01)) for b in range(4)),
        free_movers=tuple((0.2 + 0.5 * k, 1.3, 0.0) for k in range(4)),
    )
    sim = Simulation(scene)
    contact = [i for i in range(sim.model.nsensor) if int(sim.model.sensor_type[i]) == mujoco.mjtSensor.mjSENS_CONTACT]
    assert len(contact) == 16 + 4  # one per mover and one per MagBot (no cubes: no grasp sensors)
    assert not sim.step(5)
    # Free movers 12 and 13 driven into each other: found and named.
    a, b = sim.movers[12], sim.movers[13]
    seen = _drive(sim, lambda: (a.command(b.pose()[[0, 1, 5]]), b.command(a.pose()[[0, 1, 5]])), 20)
    assert seen.mover_mover == ((12, 13),) and not seen.magbot_movers


def test_a_free_mover_recommanded_every_period_towards_the_edge_stays_on_the_tiles():
    """At 2 m/s towards the layout's edge, each period sent a little further along it: every straight command is on
    the tiles, but only braking checked ahead stops the mover in time."""
    sim = Simulation(SceneConfig(magbots=(), free_movers=((0.2, 0.2, 0.0),)))
    mover, edge_x = sim.movers[0], 0.96 - MOVER.mover_size_m / 2
    seen = sim.step(0)
    for _ in range(40):
        mover.command(np.array([min(mover.setpoint()[0] + 0.3, edge_x - sim.workspace_margin_m), 0.6, 0.0]))
        seen = seen.union(sim.step())
        assert sim.scene.layout.footprints_on_tiles(sim.last_mover_setpoints()[:, 0]).all()
    assert not seen.mover_off_tiles
    assert mover.pose()[0] > edge_x - 0.01  # it got there, not stuck far away


def test_a_magbot_started_inside_the_margin_of_an_edge_can_still_move_away():
    start = np.array([0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.01])
    start[0] += MOVER.mover_size_m / 2 + 0.0005 - inverse_kinematics(start)[0, 0]  # mover 1 0.5 mm from x = 0
    sim = Simulation(SceneConfig(magbots=(MagBotConfig(tuple(start)),)))
    magbot = sim.magbots[0]
    report = magbot.command_gripper(start + [0.05, 0, 0, 0, 0, 0, 0])
    assert report.projection < 1e-9
    sim.step(25)
    assert magbot.gripper_pose()[0] - start[0] == pytest.approx(0.05, abs=1e-3)


def test_a_command_without_a_mode_does_not_cancel_a_switch_under_way():
    sim = Simulation()
    magbot = sim.magbots[0]
    pose = magbot.gripper_target()
    magbot.command_gripper(pose, single_track=True)
    sim.step()
    assert magbot.switching_mode()
    for _ in range(60):
        report = magbot.command_gripper(magbot.gripper_target())  # no mode asked for: the switch goes on
        assert not report.mode_refused
        sim.step()
    assert magbot.single_track() and not magbot.switching_mode()


@pytest.mark.parametrize("mode", ["no", 1, 0.0])
def test_a_mode_that_is_not_a_bool_is_refused_and_changes_nothing(mode):
    sim = Simulation(SceneConfig(layout=TileLayout.grid(4, 3), magbots=(MagBotConfig(),)), seed=0)
    magbot = sim.magbots[0]
    setpoint = magbot.gripper_setpoint().copy()
    with pytest.raises(ValueError, match="single_track must be True, False or None"):
        magbot.command_gripper(setpoint, single_track=mode)
    assert not magbot.single_track()  # 'no' once counted as true and switched the mode
    np.testing.assert_array_equal(magbot.gripper_setpoint(), setpoint)
    magbot.command_gripper(setpoint, single_track=np.bool_(False))  # NumPy's bools are bools
