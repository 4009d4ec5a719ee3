"""The grasp: the finger pads stay on their declared travel however hard the fingers close on the cube, and a held
payload at the MagBot's 0.2 kg maximum does not creep out of the pads."""

import numpy as np
import pytest

from magbot_rl.model.constants import CUBE_HALF_M
from magbot_rl.model.scene import CubeConfig, MagBotConfig, SceneConfig
from magbot_rl.sim.simulation import Simulation

MAX_PAYLOAD_KG = 0.2  # SPEC §1
LIMIT_PENETRATION_M = 1e-3  # how far a pad may pass its stop under the hardest grip: under a millimetre
CREEP_TOLERANCE_M = 1e-4  # how far a held payload may move relative to the gripper in 10 s
UP = (0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.010)  # approach axis up: the payload's weight pulls it towards the palm
SIDEWAYS = (0.40, 0.50, 0.169, -np.pi / 2, 0.0, 0.0, 0.010)  # approach axis horizontal, pads side by side


def _gripping(pose: tuple[float, ...], mass_kg: float) -> Simulation:
    """A MagBot at ``pose`` holding a cube of ``mass_kg`` between its pads from the first step."""
    scene = SceneConfig(magbots=(MagBotConfig(pose),), cubes=(CubeConfig((0.2, 0.2, 0.5), mass_kg=mass_kg),))
    sim = Simulation(scene)
    sim.grip_cube()
    return sim


def _cube_from_gripper(sim: Simulation) -> np.ndarray:
    """Cube centre minus gripper point, in the world frame (m)."""
    return sim.cube_pose()[0] - sim.magbots[0].gripper_pose()[:3]


@pytest.mark.parametrize("mass_kg", [0.004, MAX_PAYLOAD_KG])
def test_pads_stay_on_their_travel_when_the_fingers_close_fully_on_the_cube(mass_kg):
    sim = _gripping(UP, mass_kg)
    joints = [sim.model.joint(f"magbot0/pad_{side}") for side in ("left", "right")]
    lower, upper = sim.model.jnt_range[joints[0].id]
    assert np.array_equal(sim.model.jnt_range[joints[1].id], [lower, upper])
    pads = [int(joint.qposadr[0]) for joint in joints]
    fingers = [int(sim.model.joint(f"magbot0/finger_{side}").qposadr[0]) for side in ("left", "right")]
    closed = np.array([*UP[:6], 0.0])
    sim.magbots[0].command_gripper(closed)
    travel = []
    for _ in range(50):  # 2 s: the fingers close in well under one
        sim.step()
        travel.append(sim.data.qpos[pads])
    travel = np.array(travel)
    # The fingers went well past where the pads reach their stops (until mover 3's yaw torque ran out): without
    # the stops the pads would have travelled this far.
    demanded = CUBE_HALF_M - sim.data.qpos[fingers]
    assert (demanded > upper + 1e-3).all(), demanded
    assert travel.max() <= upper + LIMIT_PENETRATION_M, f"pad travel {travel.max() * 1e3:.3f} mm"
    assert travel.min() >= lower - LIMIT_PENETRATION_M
    assert np.linalg.norm(_cube_from_gripper(sim)) < 1e-3  # still held where it was gripped
    assert sim.magbots[0].pad_contacts() == (True, True)
    assert sim.warnings() == {}


@pytest.mark.parametrize("pose", [UP, SIDEWAYS], ids=["approach_up", "sideways"])
def test_a_held_payload_of_the_maximum_mass_does_not_creep(pose):
    sim = _gripping(pose, MAX_PAYLOAD_KG)
    sim.step(25)  # 1 s: the pads' springs and contacts settle under the load
    settled = _cube_from_gripper(sim)
    sim.step(250)  # 10 s held still
    moved = _cube_from_gripper(sim) - settled
    assert np.linalg.norm(moved) < CREEP_TOLERANCE_M, f"moved {np.round(moved * 1e3, 4).tolist()} mm in 10 s"
    assert sim.warnings() == {}
