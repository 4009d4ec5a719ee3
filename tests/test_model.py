"""The MuJoCo model: every scene compiles and runs cleanly, masses and geometry match the SPEC, the closed chain
closes, and the gear train couples the movers' yaws to alpha, beta and the fingers."""

import mujoco
import numpy as np
import pytest

from magbot_rl import GEOMETRY, forward_kinematics, sample_reachable_poses
from magbot_rl.model.scene import MagBotConfig, SceneConfig, build_model
from magbot_rl.sim.simulation import Simulation

G = GEOMETRY


def test_scene_runs_one_second_of_noisy_targets_without_warnings(scene):
    sim = Simulation(scene, seed=0)
    rng = np.random.default_rng(0)
    starts = np.array([m.pose for m in scene.magbots])
    free = np.array(scene.free_movers, dtype=float).reshape(-1, 3)
    noise = np.array([0.002, 0.002, 0.002, 0.01, 0.02, 0.01, 0.0005])
    for _ in range(25):  # 25 periods of 40 ms
        for b, start in enumerate(starts):
            target = start + rng.normal(0.0, noise)
            target[3] = min(target[3], 0.0)
            target[6] = np.clip(target[6], 0.0, G.finger_opening_max_m)
            z_p = np.clip(target[2] - G.n * np.cos(target[3]) - scene.z_m, G.z_p_min + 1e-4, G.z_p_max - 1e-4)
            target[2] = z_p + G.n * np.cos(target[3]) + scene.z_m
            sim.magbots[b].command_gripper(target)
        if len(free):
            for mover, target in zip(sim.free_movers, free + rng.normal(0.0, [0.002, 0.002, 0.02], free.shape)):
                mover.command(target)
        sim.step()
    assert sim.warnings() == {}
    assert np.isfinite(sim.data.qpos).all() and np.isfinite(sim.data.qvel).all()
    assert sim.time_s == pytest.approx(1.0)


def test_masses_follow_the_spec():
    model = build_model(SceneConfig())
    magbot = [b for b in range(model.nbody) if model.body(b).name.startswith("magbot0/")]
    assert model.body_mass[magbot].sum() == pytest.approx(1.775, abs=1e-9)
    for k in range(3):
        assert model.body(f"mover{k}/mover").mass[0] == pytest.approx(1.26)


def test_model_geometry_and_gear_ratios_match_the_constants():
    model = build_model(SceneConfig())

    def pos(name):
        return model.body(f"magbot0/{name}").pos

    np.testing.assert_allclose(pos("link1"), [-G.x_t12, 0, -G.z_t12])
    np.testing.assert_allclose(pos("link2"), [G.x_t12, 0, -G.z_t12])
    np.testing.assert_allclose(pos("link3"), [0, -G.y_t3, -G.z_t3])
    for leg, length in ((1, G.k12), (2, G.k12), (3, G.k3)):
        np.testing.assert_allclose(np.linalg.norm(pos(f"base{leg}")), length)
    np.testing.assert_allclose(pos("gear1"), [-G.x_b12, 0, -G.z_b12])
    np.testing.assert_allclose(pos("gear2"), [G.x_b12, 0, -G.z_b12])
    np.testing.assert_allclose(pos("gear3"), [0, -G.y_b3, -G.z_b3])
    np.testing.assert_allclose(model.site("magbot0/gripper").pos, [0, 0, G.n])

    def coefficients(tendon):
        t = model.tendon(f"magbot0/{tendon}").id
        wraps = slice(model.tendon_adr[t], model.tendon_adr[t] + model.tendon_num[t])
        return {model.joint(j).name.split("/")[1]: c for j, c in zip(model.wrap_objid[wraps], model.wrap_prm[wraps])}

    assert coefficients("gear_train1") == pytest.approx({"gear1": 1, "alpha": G.s1, "beta": G.s1})
    assert coefficients("gear_train2") == pytest.approx({"gear2": 1, "alpha": -G.s2, "beta": G.s2})
    expected = {"gear3": 1, "alpha": -1, "finger_left": -G.s3_rad_per_m, "finger_right": -G.s3_rad_per_m}
    assert coefficients("lead_screw") == pytest.approx(expected, rel=1e-7)


@pytest.mark.parametrize("single_track", [False, True])
def test_reset_closes_the_chain_exactly(single_track):
    sim = Simulation(SceneConfig(magbots=(MagBotConfig((0.48, 0.36, 0.39, 0, 0, 0, 0), single_track),)))
    for pose in sample_reachable_poses(np.random.default_rng(3), 10, sim.scene.layout, single_track):
        sim.reset(magbot_poses=pose[None])
        equality = sim.data.efc_type[: sim.data.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert np.abs(sim.data.efc_pos[: sim.data.nefc][equality]).max() < 1e-9
        np.testing.assert_allclose(sim.magbots[0].gripper_pose(), pose, atol=1e-9)


def test_mover_yaws_drive_alpha_beta_and_fingers_through_the_gear_train():
    """Turning movers 1 and 2 against each other tilts alpha, together turns beta; mover 3 opens the fingers."""
    sim = Simulation(SceneConfig())
    movers = sim.magbots[0].mover_setpoints()
    turned = movers.copy()
    turned[0, 2] += 0.3  # mover 1 and 2 in opposite senses: alpha = -0.3 / s
    turned[1, 2] -= 0.3
    turned[:2, 2] += 0.2  # both the same way: beta = -0.2 / s
    turned[2, 2] += G.s3_rad_per_m * 0.004  # mover 3: 4 mm more opening
    sim.magbots[0].command_movers(turned)  # projected onto the linkage: these yaws are what it can take
    sim.step(50)
    measured = sim.magbots[0].gripper_pose()
    expected, _ = forward_kinematics(turned)
    assert expected[3] == pytest.approx(-0.3 / G.s1) and expected[4] == pytest.approx(-0.2 / G.s1)
    assert expected[6] == pytest.approx(0.014 + 0.3 / (G.s1 * G.s3_rad_per_m))  # alpha also turns the screw
    np.testing.assert_allclose(measured[3:], expected[3:], atol=np.radians(0.5))
    assert abs(measured[6] - expected[6]) < 0.5e-3
    assert sim.warnings() == {}


def test_payload_shows_in_the_mover_wrenches():
    """A heavier product raises the movers' summed levitation force by its weight (SPEC §5)."""
    from tests.conftest import grasp_scene

    forces = []
    for mass in (0.004, 0.204):
        sim = Simulation(grasp_scene(mass))
        _grasp_and_lift(sim)
        forces.append(sim.magbots[0].mover_wrenches()[:, 2].sum())
    assert forces[1] - forces[0] == pytest.approx(0.2 * 9.81, rel=0.05)


def _grasp_and_lift(sim):
    from tests.conftest import CUBE_XYZ

    x, y, z = CUBE_XYZ
    for target, periods in (
        ((x, y, z + 0.001, 0.017), 25),
        ((x, y, z + 0.001, 0.010), 40),
        ((x, y, z + 0.051, 0.010), 50),
    ):
        sim.magbots[0].command_gripper(np.array([target[0], target[1], target[2], -np.pi / 2, 0.0, 0.0, target[3]]))
        sim.step(periods)


@pytest.mark.parametrize("single_track", [False, True])
def test_after_a_second_of_physics_the_chain_holds_the_gripper_where_the_kinematics_put_it(single_track):
    """Start at a pose worked out by hand, hold it for 1 s of physics under gravity, then measure the model.

    Gripper sideways (alpha = -pi/2, gamma = 0) at (0.48, 0.55, 0.17751), f = 10 mm: the platform is n = 0.193 m
    behind it at (0.48, 0.357), z_p = 0.17751 - z_m = 0.17651; both linkages rise 0.07 = 0.182 * 5/13 there, so
    movers 1 and 2 sit 0.182 * 12/13 + x_b12 + x_t12 = 0.264 m either side of the platform and mover 3
    0.096 +- sqrt(k3^2 - 0.07^2) behind it (tests/test_kinematics.py works these through). Without the bearing
    welds the platform falls some 170 mm in that second; with them the chain must stay closed and carry the
    gripper to its pose within the 1 mm tracking tolerance.
    """
    pose = (0.48, 0.55, 0.17751, -np.pi / 2, 0.0, 0.0, 0.010)
    sim = Simulation(SceneConfig(magbots=(MagBotConfig(pose, single_track),)))
    sim.step(25)
    data = sim.data
    d3 = 0.096 + (-1.0 if single_track else 1.0) * np.sqrt(0.11386**2 - 0.07**2)
    s3 = np.radians(-182.4376) * 1000  # rad of mover 3 per m of opening
    expected_movers = [(0.216, 0.357, 0.9969 * np.pi / 2), (0.744, 0.357, -0.9969 * np.pi / 2),
                       (0.48, 0.357 - d3, s3 * 0.010 - np.pi / 2)]  # fmt: skip
    for k, (x, y, yaw) in enumerate(expected_movers):
        frame, gear = data.site(f"mover{k}/frame"), data.site(f"magbot0/gear{k + 1}")
        assert np.linalg.norm(gear.xpos - frame.xpos) < 2e-5  # the bearing weld holds (measured 2 um)
        assert np.linalg.norm(frame.xpos[:2] - (x, y)) < 0.5e-3  # measured under 0.1 mm
        measured_yaw = np.arctan2(frame.xmat[3], frame.xmat[0])  # one turn of the multi-turn yaw
        assert abs(np.angle(np.exp(1j * (measured_yaw - yaw)))) < np.radians(0.5)
    np.testing.assert_allclose(data.body("magbot0/platform").xpos, (0.48, 0.357, 0.17651 + 0.001), atol=1e-3)
    gripper = data.site("magbot0/gripper")
    assert np.linalg.norm(gripper.xpos - pose[:3]) < 1e-3  # measured 0.6 mm default, 0.4 mm single-track
    # Approach axis R e_z with R = Rz(0) Rx(-pi/2) Rz(0): (0, sin(pi/2), cos(pi/2)) = +y.
    np.testing.assert_allclose(gripper.xmat.reshape(3, 3)[:, 2], (0.0, 1.0, 0.0), atol=np.radians(0.5))
    assert abs(sim.magbots[0].finger_opening() - 0.010) < 0.5e-3
    assert sim.warnings() == {}


def test_the_shipped_scene_file_is_the_built_scene_and_runs():
    """``assets/scene.xml`` (``python -m magbot_rl.model.scene`` writes it) opens as a whole scene, welds included."""
    from magbot_rl.model.scene import ASSETS

    shipped = mujoco.MjModel.from_xml_path(str(ASSETS / "scene.xml"))
    built = build_model(SceneConfig())
    for field in ("nq", "nv", "nu", "nbody", "ngeom", "neq", "nexclude", "nsensor", "ntendon"):
        assert getattr(shipped, field) == getattr(built, field), field
    assert [shipped.body(i).name for i in range(shipped.nbody)] == [built.body(i).name for i in range(built.nbody)]
    data = mujoco.MjData(shipped)
    sim = Simulation(SceneConfig())
    data.qpos[:], data.ctrl[:] = sim.data.qpos, sim.data.ctrl  # the closed chain at rest, as reset puts it
    mujoco.mj_step(shipped, data, nstep=1000)
    assert not any(w.number for w in data.warning)
    np.testing.assert_allclose(data.qpos, sim.data.qpos, atol=2e-3)  # it stays standing: the welds hold it up
