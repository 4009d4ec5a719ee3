"""The realism mode: each part changes what it should, against the ideal model or a physical expectation, and the
paper's experiments run in their quick variants with their key figures in band."""

from __future__ import annotations

import dataclasses
import json
import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from magbot_rl import experiments
from magbot_rl.model.realism import Randomization, Realism, heated, in_rotation_zone, yaw_torque_limit_nm
from magbot_rl.model.scene import MagBotConfig, SceneConfig
from magbot_rl.sim.simulation import Simulation

POSE = (0.48, 0.36, 0.39, 0.0, 0.0, 0.0, 0.005)


def _sim(realism: Realism, pose=POSE, single_track=False, **kwargs) -> Simulation:
    return Simulation(SceneConfig(magbots=(MagBotConfig(pose, single_track),), realism=realism), seed=0, **kwargs)


def _hold(sim: Simulation, pose, periods: int) -> np.ndarray:
    for _ in range(periods):
        sim.magbots[0].command_gripper(np.array(pose))
        sim.step()
    return sim.magbots[0].gripper_pose()


def test_the_options_parse_and_refuse_with_the_allowed_values():
    assert Realism.from_option("ideal").ideal and not Realism.from_option("xplanar").ideal
    assert Realism.from_option({"preset": "xplanar", "noise": False}) == Realism.xplanar(noise=False)
    # As YAML gives them: lists for the pairs and a mapping for the randomisation ranges.
    from_yaml = Realism.from_option({"zone_centres_m": [[0.1, 0.1]], "randomization": {"mass_scale": [0.8, 1.2]}})
    assert from_yaml.zone_centres_m == ((0.1, 0.1),) and from_yaml.randomization.mass_scale == (0.8, 1.2)
    hash(from_yaml)  # a scene config field: it must stay hashable
    for bad, words in (("real", "ideal"), ({"nosie": True}, "fields of Realism"), ({"play": "yes"}, "true or false"),
                       ({"yaw_torque_dip": 1.5}, "[0, 1)"), ({"parameter_sets": (0, 2)}, "two of")):  # fmt: skip
        with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
            Realism.from_option(bad)
    with pytest.raises(ValueError, match="latency_steps"):
        Randomization(latency_steps=(0, 2.5))
    with pytest.raises(ValueError, match="realism"):
        gym.make("MagBot/Reach-v0", realism="real")


def test_the_yaw_torque_is_weakest_at_45_degrees_and_falls_with_temperature():
    realism = Realism.xplanar()
    yaws = np.radians([0.0, 45.0, 90.0, 135.0, 225.0])
    limits = yaw_torque_limit_nm(realism, yaws, np.zeros(5))
    np.testing.assert_allclose(limits[[0, 2]], realism.yaw_torque_nm)
    np.testing.assert_allclose(limits[[1, 3, 4]], realism.yaw_torque_nm * (1 - realism.yaw_torque_dip))
    assert yaw_torque_limit_nm(realism, 0.0, 10.0) < realism.yaw_torque_nm
    # dT/dt = h tau^2 - T / c: from ambient, after one time constant T = (1 - 1/e) of its steady value h c tau^2.
    steady = realism.heating_k_per_nm2_s * realism.cooling_time_s * 0.5**2
    np.testing.assert_allclose(heated(realism, np.zeros(1), np.array([0.5]), realism.cooling_time_s),
                               steady * (1 - math.exp(-1)))  # fmt: skip


def test_the_integral_term_removes_the_static_sag():
    # Ideal PD movers sag under the MagBot's weight (0.1 to 0.4 mm); the integral terms pull them back to the set-point.
    ideal = _hold(_sim(Realism()), POSE, 50)
    pid = _hold(_sim(Realism(low_level_pid=True)), POSE, 50)
    assert abs(ideal[2] - POSE[2]) > 1e-4
    assert abs(pid[2] - POSE[2]) < 0.3 * abs(ideal[2] - POSE[2])


def test_parameter_set_0_oscillates_in_single_track_and_set_1_does_not():
    result = experiments.oscillation(quick=True)["runs"]
    assert result["set0"]["y_amplitude_mm"] > 0.5  # the paper's Fig. 8: clearly visible
    assert result["set1"]["y_amplitude_mm"] < 0.05
    # The third mover steadies default mode: what is left of the step's transient is a few per cent of it.
    assert result["default_mode_set0"]["y_amplitude_mm"] < 0.1 * result["set0"]["y_amplitude_mm"]
    assert 1.0 < result["set0"]["frequency_hz"] < 25.0


def test_beta_error_grows_as_the_yaw_torque_limit_falls():
    errors = []
    for torque_nm in (2.0, 0.6):
        realism = Realism(
            low_level_pid=True, yaw_torque_by_angle=True, yaw_torque_nm=torque_nm, play=True, friction=True
        )
        pose = np.array(POSE)
        pose[4] = math.radians(30.0)
        errors.append(abs(math.degrees(_hold(_sim(realism), pose, 75)[4] - pose[4])))
    # With torque to spare, beta lags by at most what friction winds into the two gear trains' springs.
    strong = Realism()
    assert errors[0] < math.degrees(strong.beta_friction_nm / (2 * strong.gear_stiffness_nm_per_rad)) + 1.0
    assert errors[1] > errors[0] + 10.0, errors  # at 0.6 N m the movers stall well short of 30 deg


def test_full_turns_are_refused_outside_the_rotation_zones_and_allowed_inside():
    realism = Realism(rotation_zones=True)
    assert in_rotation_zone(realism, 0.24, np.array([0.36, 0.36])) and not in_rotation_zone(
        realism, 0.24, np.array([0.3, 0.3])
    )
    closed = (*POSE[:6], 0.0)  # fingers closed: every mover at yaw 0
    sim = _sim(realism, closed)
    magbot = sim.magbots[0]
    opened = np.array(closed)
    opened[6] = 0.012  # mover 3 turns 38 rad
    report = magbot.command_gripper(opened)
    assert report.refused and "rotation zones" in report.reason and "mover 2" in report.reason
    np.testing.assert_allclose(magbot.gripper_target(), closed)
    small = np.array(closed)
    small[5] = math.radians(8.0)  # within the +-10 deg every mover may turn anywhere
    assert magbot.command_gripper(small).reason == ""
    np.testing.assert_allclose(magbot.gripper_target(), small)
    movers = magbot.mover_setpoints()
    zones = tuple(tuple(float(v) for v in np.mod(m[:2], 0.24)) for m in movers)
    inside = _sim(Realism(rotation_zones=True, zone_centres_m=zones, zone_radius_m=0.01), closed)
    assert inside.magbots[0].command_gripper(opened).reason == ""


def test_play_lets_the_gripper_move_within_its_dead_band_only():
    realism = Realism(play=True, gear_stiffness_nm_per_rad=200.0)  # stiff outside the band: play alone
    alpha = _hold(_sim(realism), POSE, 50)[3]
    play_alpha = realism.gear_play_rad / 0.9969
    assert 0.2 * play_alpha < abs(alpha) < 1.5 * play_alpha  # the arm leans into its play, no further
    assert abs(_hold(_sim(Realism()), POSE, 50)[3]) < 0.1 * play_alpha


def test_noise_is_seeded_and_leaves_the_physics_alone():
    first, second = (_sim(Realism(noise=True)) for _ in range(2))
    plain = _sim(Realism())
    for sim in (first, second, plain):
        _hold(sim, POSE, 10)
    np.testing.assert_array_equal(first.magbots[0].mover_wrenches(), second.magbots[0].mover_wrenches())
    noise = first.magbots[0].mover_wrenches() - plain.magbots[0].mover_wrenches()
    assert 0 < np.abs(noise[:, :3]).max() < 10 * Realism().wrench_noise_n
    np.testing.assert_allclose(first.magbots[0].gripper_pose(), plain.magbots[0].gripper_pose(), atol=1e-12)


def test_domain_randomisation_draws_per_reset_and_latency_delays_the_movers():
    sim = _sim(Realism(randomization=Randomization(mass_scale=(0.5, 2.0))))
    masses = [sim.model.body_mass[sim.model.body("magbot0/platform").id]]
    sim.reset(seed=1)
    masses.append(sim.model.body_mass[sim.model.body("magbot0/platform").id])
    assert masses[0] != masses[1] and 0.5 * 0.62 <= min(masses) and max(masses) <= 2.0 * 0.62
    # A 20 ms latency (and nothing else drawn): the period's first 20 set-points are the previous period's last.
    late, prompt = _sim(Realism(randomization=Randomization(latency_steps=(20, 20)))), _sim(Realism())
    for s in (late, prompt):
        s.reset(seed=1)
        moved = np.array(POSE)
        moved[0] += 0.02
        s.magbots[0].command_gripper(moved)
        s.step()
    assert late.magbots[0].mover_poses()[0, 0] < prompt.magbots[0].mover_poses()[0, 0] - 1e-4


def test_an_env_in_xplanar_mode_steps_and_reports_refusals():
    env = gym.make("MagBot/PickPlace-v0", realism="xplanar")
    env.reset(seed=0)
    for _ in range(5):
        _, reward, _, _, info = env.step(env.action_space.sample())
        assert np.isfinite(reward) and info["warnings"] == {}
    env.close()


def test_the_quick_accuracy_experiment_writes_its_table(tmp_path):
    assert experiments.main(["accuracy", "--quick", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "accuracy_quick.json").read_text())
    ideal, xplanar = result["runs"]["ideal/default"], result["runs"]["xplanar/default"]
    # The ideal model is far more accurate than the real robot; the xplanar mode's beta error is the paper's kind.
    assert ideal["x"]["quasi_static"]["mean_abs"] < 0.05 and ideal["beta"]["quasi_static"]["mean_abs"] < 0.1
    assert xplanar["beta"]["quasi_static"]["mean_abs"] > 10 * ideal["beta"]["quasi_static"]["mean_abs"]
    assert (tmp_path / "accuracy_quick.png").stat().st_size > 1000


def test_the_quick_payload_experiment_orders_the_payloads():
    result = experiments.payload(quick=True)["runs"]
    for key, run in result.items():
        assert run["pca_ascending"], key
    # The total lift weighs the payload to a fraction of a gram in the ideal model; the xplanar mode's soft tilt
    # axes, play and noise leave a few grams to a few tens in the quick variant's 1 s hold.
    assert max(result[f"ideal/{mode}"]["lift_estimate_max_error_g"] for mode in ("default", "single_track")) < 1.0
    assert max(result[f"xplanar/{mode}"]["lift_estimate_max_error_g"] for mode in ("default", "single_track")) < 25.0


def test_feeding_the_rate_forward_removes_most_of_a_streamed_circles_lag():
    # A 0.1 m/s circle streamed pose by pose lags it by about a period's travel (2.5 mm); with the rate fed forward the
    # set-point moves with the path.
    radius_m, speed_m_s = 0.05, 0.1
    rate = speed_m_s / radius_m

    def pose(t):
        return np.array([0.48 + radius_m * math.cos(rate * t), 0.36 + radius_m * math.sin(rate * t), *POSE[2:]])

    errors = {}
    for feedforward in (False, True):
        sim = _sim(Realism(), tuple(pose(0.0)))
        commanded, measured = experiments._track(sim, pose, 4.0, feedforward)
        errors[feedforward] = 1000.0 * np.linalg.norm(measured[50:, :2] - commanded[50:, :2], axis=1).mean()
    assert 1.5 < errors[False] < 4.0  # about 0.1 m/s x 25 ms
    assert errors[True] < 0.3 * errors[False], errors


def test_flight_altitudes_ramp_to_their_command_and_refuse_outside_the_range():
    sim = _sim(Realism(low_level_pid=True))  # integral terms: no sag under the load that moves between the movers
    sim.magbots[0].command_flight_altitudes([0.0035, 0.0035, 0.001])
    _hold(sim, POSE, 25)  # 1 s: the 2.5 mm climb takes 0.25 s at 10 mm/s
    np.testing.assert_allclose(sim.magbots[0].mover_poses()[:, 2], [0.0035, 0.0035, 0.001], atol=1e-4)
    with pytest.raises(ValueError, match="flight altitudes must lie in"):
        sim.movers[0].command_altitude(0.02)
    np.testing.assert_allclose(sim.flight_altitudes()[:3], [0.0035, 0.0035, 0.001])


def test_docking_drops_off_and_picks_up_with_roles_switched():
    for name, run in experiments.docking(quick=True)["runs"].items():
        assert run["drop_offs"] == run["pick_ups"] == 3, (name, run["failures"])
        assert run["movers_on_legs"][1] != run["movers_on_legs"][0]  # the movers changed legs


def _finger_opening(realism: Realism) -> tuple[np.ndarray, float]:
    """Open the fingers 8 mm from closed: mover 3's yaw less its final set-point each period (rad), then the
    fingers' error once settled (m)."""
    closed = (*POSE[:6], 0.0)
    sim = _sim(realism, closed)
    opened = np.array(closed)
    opened[6] = 0.008  # mover 3 turns 25.5 rad
    swing = []
    for _ in range(100):  # 4 s
        sim.magbots[0].command_gripper(opened)
        sim.step()
        swing.append(sim.magbots[0].mover_poses()[2, 5] - sim.magbots[0].mover_setpoints()[2, 2])
    return np.array(swing), float(sim.magbots[0].gripper_pose()[6] - opened[6])


def test_the_yaw_is_planned_within_its_torque_and_the_fingers_end_one_play_behind():
    realism = Realism.xplanar(rotation_zones=False, noise=False)
    swing, finger_error_m = _finger_opening(realism)
    assert np.abs(swing).max() < math.radians(5.0)  # the yaw follows its set-point: no limit cycle
    # A dead band leaves the driven side one play behind where it was driven from (here: the opening side).
    assert abs(abs(finger_error_m) - realism.finger_play_m) < 0.1e-3, finger_error_m
    # Planned for the full 400 rad/s^2 instead, the saturated yaw loop swings hundreds of degrees past its set-point.
    unplanned, _ = _finger_opening(dataclasses.replace(realism, yaw_accel_share=20.0))
    assert np.abs(unplanned[-25:]).max() > math.radians(90.0)


def test_docking_refuses_what_is_not_aligned_and_a_reset_undoes_it():
    from magbot_rl.model.scene import DockingStationConfig

    station = DockingStationConfig(POSE[:6] + (0.0,))
    away = MagBotConfig((0.40, 0.36, 0.39, 0, 0, 0, 0.0))
    sim = Simulation(SceneConfig(magbots=(away,), docking_stations=(station,)))
    with pytest.raises(ValueError, match="from station 0's cradle"):
        sim.dock(0)  # the MagBot stands 80 mm away from the station
    with pytest.raises(ValueError, match="not docked"):
        sim.undock(0)
    _hold(sim, station.pose, 50)
    sim.dock(0)
    with pytest.raises(ValueError, match="an order of MagBot 0's movers"):
        sim.undock(0, (0, 1, 1))
    with pytest.raises(ValueError, match="carries MagBot"):
        Simulation(SceneConfig()).movers[0].command(np.zeros(3))  # an undocked MagBot's mover
    sim.movers[0].command(sim.movers[0].setpoint() + np.array([0.0, 0.1, 0.0]))
    sim.step(25)
    with pytest.raises(ValueError, match="mover 1 is"):
        sim.undock(0)  # mover 0 left its leg
    sim.reset(seed=0)
    assert sim.magbots[0].docked is None and sim.magbots[0].mover_indices == (0, 1, 2)
    np.testing.assert_allclose(_hold(sim, (0.45, 0.36, 0.39, 0, 0, 0, 0.0), 50)[0], 0.45, atol=1e-3)


def test_the_quick_pick_place_experiment_succeeds_where_the_real_robot_could():
    runs = experiments.pick_place(quick=True)["runs"]
    assert runs["flip/ideal"]["success_rate"] == 1.0 and runs["flip/ideal"]["time_per_success_s"] < 19.661
    # The real robot's 4+1-DoF task in xplanar without zones: 3 of 10 in the full run, the rest lost as the pads, one
    # dead band short of fully open, drag the placed cube off the goal (README); not a figure the quick run checks.
    assert runs["no_flip/xplanar"]["success_rate"] == 0.0  # the fingers turn only in a rotation zone


def test_a_realism_simulation_copies_and_continues_bit_identically():
    import copy
    import pickle

    sim = _sim(Realism.xplanar())
    _hold(sim, POSE, 5)
    copies = [pickle.loads(pickle.dumps(sim)), copy.deepcopy(sim)]
    _hold(sim, POSE, 5)
    expected = sim.data.qpos.copy()
    del sim  # the copies own their data: the mujoco.pid plugin's included
    for copied in copies:
        _hold(copied, POSE, 5)
        np.testing.assert_array_equal(copied.data.qpos, expected)


def test_a_held_flight_altitude_stays_put_in_the_ideal_model():
    sim = _sim(Realism())
    sim.magbots[0].command_flight_altitudes([0.0035, 0.0035, 0.001])
    _hold(sim, POSE, 25)
    z_controls = sim.last_controls()[:, sim.model.actuator("mover0/z").id]
    np.testing.assert_array_equal(z_controls, 0.0035)  # held, not the last ramp replayed
    with pytest.raises(ValueError, match="one altitude or one per mover"):
        sim.command_flight_altitudes([0, 1], [0.002, 0.002, 0.002])
    with pytest.raises(ValueError, match="each mover once"):
        sim.command_flight_altitudes([0, 0], 0.002)


def test_a_docked_magbot_takes_no_gripper_commands_and_docking_checks_the_finger_turn():
    from magbot_rl.model.scene import DockingStationConfig

    station = DockingStationConfig(POSE[:6] + (0.0,))
    sim = Simulation(SceneConfig(magbots=(MagBotConfig(station.pose),), docking_stations=(station,)))
    one_turn = np.array(station.pose)
    one_turn[6] = 2 * math.pi / abs(3184.136799436407)  # a full turn of mover 3: the same leg orientation
    _hold(sim, one_turn, 50)
    with pytest.raises(ValueError, match="is not station 0's pose"):
        sim.dock(0)
    _hold(sim, station.pose, 50)
    sim.dock(0)
    with pytest.raises(ValueError, match="is docked at station 0"):
        sim.magbots[0].command_gripper(np.array(station.pose))
    with pytest.raises(ValueError, match="an order of MagBot 0's movers"):
        sim.undock(0, (0.7, 1, 2))


def test_a_fed_forward_turn_keeps_to_the_rotation_band():
    sim = _sim(Realism(rotation_zones=True), (*POSE[:6], 0.0))
    magbot = sim.magbots[0]
    pose = np.array((*POSE[:6], 0.0))
    pose[5] = math.radians(8.0)  # allowed: within 10 deg; fed forward at 3 rad/s it would carry on past 10 deg
    for _ in range(10):
        magbot.command_gripper(pose, velocity=np.array([0, 0, 0, 0, 0, 3.0, 0]))
        sim.step()
        assert np.degrees(np.abs(sim.last_mover_setpoints()[..., 2])).max() <= 10.0 + 1e-6


def test_bad_realism_values_are_refused_with_what_is_allowed():
    for bad, words in (({"randomization": 5}, "mapping of Randomization"), ({"tile_offset_seed": -1}, "whole number"),
                       ({"yaw_torque_nm": True}, "finite number")):  # fmt: skip
        with pytest.raises(ValueError, match=words):
            Realism.from_option(bad)
    assert Realism.from_option({"yaw_torque_nm": np.float32(2.0)}).yaw_torque_nm == 2.0
    with pytest.raises(ValueError, match="below the 10 physics steps"):
        _sim(Realism(randomization=Randomization(latency_steps=(0, 20))), control_period_s=0.01)
