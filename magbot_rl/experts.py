"""Scripted experts built on the IK, with no learning: they prove each task solvable and give a baseline.

An expert reads the true state from the environment (``env.unwrapped``) and returns the action that moves the
gripper set-point towards its current waypoint, in either action mode.
"""

from __future__ import annotations

import numpy as np

from magbot_rl.control.action_maps import MOVER_STEP, action_for
from magbot_rl.model.constants import GEOMETRY
from magbot_rl.model.kinematics import inverse_kinematics
from magbot_rl.tasks.pick_place import GRIP_ABOVE_CENTRE_M, PickPlaceTask
from magbot_rl.tasks.reach import ReachTask
from magbot_rl.tasks.single_track import CORRIDOR_Y_M, SingleTrackTask
from magbot_rl.tasks.transport import CONTINUE_S, TRANSPORT_GOAL_Y_M, TRANSPORT_START_Y_M, TransportTask

CLOSED_ON_CUBE_M = 0.010  # commanded opening when gripping: the pads stop on the 16 mm cube and squeeze it
LIFT_M = 0.03  # off the start pedestal
CLEARANCE_M = 0.012  # above the goal pedestal while carrying
TURN_BEFORE_GOAL_M = 0.08  # where the pick-and-place expert flips the cube: this far before the goal in x


def _action_towards(env, waypoint: np.ndarray, single_track: bool | None = None) -> np.ndarray:
    """Action moving the set-point towards ``waypoint`` (7,), as far as one step allows."""
    magbot, action_map = env.magbot, env.action_map
    if env.action_mode == "movers":
        if single_track is not None and single_track != magbot.single_track():
            return _mode_switch_by_movers(env, waypoint, single_track)
        if magbot.switching_mode():
            waypoint = magbot.gripper_target()
        movers = inverse_kinematics(waypoint, env.sim.scene.z_m, magbot.single_track())
        step = (movers - magbot.mover_targets()) / MOVER_STEP
        return action_for(step.ravel(), env.action_map.curve)
    return gripper_action(magbot, action_map, waypoint, single_track)


def gripper_action(magbot, action_map, waypoint: np.ndarray, single_track: bool | None = None) -> np.ndarray:
    """Gripper action of ``action_map`` moving ``magbot``'s target towards ``waypoint`` (7,) as far as one step
    allows; with the map's mode switch, set to ``single_track`` (None: keep the mode)."""
    delta = (waypoint - magbot.gripper_target())[action_map.axis_index] / action_map.axis_step
    action = action_for(delta, action_map.curve)
    if action_map.mode_switch:
        mode = magbot.single_track() if single_track is None else single_track
        action = np.append(action, 1.0 if mode else -1.0)
    return action


def _mode_switch_by_movers(env, waypoint: np.ndarray, single_track: bool) -> np.ndarray:
    """With mover actions a mode switch is done by hand: raise the platform to its top height (linkage k3
    vertical), then carry mover 3 a few millimetres across to the other side."""
    sim = env.sim
    top = sim.magbots[0].gripper_setpoint()
    top[2] = GEOMETRY.z_p_max + sim.scene.z_m + GEOMETRY.n * np.cos(top[3])
    movers = inverse_kinematics(top, sim.scene.z_m, sim.magbots[0].single_track())
    z_p = sim.magbots[0].gripper_setpoint()[2] - GEOMETRY.n * np.cos(top[3]) - sim.scene.z_m
    if z_p >= GEOMETRY.z_p_max - 1e-4:  # at the top: push mover 3 across
        heading = top[5]
        inward = np.array([-np.sin(heading), np.cos(heading)])  # from mover 3 towards the platform
        movers[2, :2] += (0.005 if single_track else -0.005) * inward
    step = (movers - sim.magbots[0].mover_targets()) / MOVER_STEP
    return action_for(step.ravel(), env.action_map.curve)


def _close(a: np.ndarray, b: np.ndarray, position_m: float = 1e-3, angle_rad: float = 0.01) -> bool:
    return (
        np.abs(a[:3] - b[:3]).max() < position_m
        and np.abs(a[3:6] - b[3:6]).max() < angle_rad
        and abs(a[6] - b[6]) < 2e-4
    )


class ReachExpert:
    """Heads straight for the target pose (position, and the rest of the target pose where the task asks)."""

    def __init__(self, env) -> None:
        self.env = env.unwrapped

    def reset(self) -> None:
        pass

    def __call__(self, observation) -> np.ndarray:
        env = self.env
        waypoint = env.sim.magbots[0].gripper_setpoint()
        waypoint[:3] = env.task.target_pose[:3]
        if env.action_mode == "movers" or env.task.config.orientation:
            waypoint[3:6] = env.task.target_pose[3:6]
        if env.action_mode == "movers" or env.task.config.fingers:
            waypoint[6] = env.task.target_pose[6]
        return _action_towards(env, waypoint)


class PickPlaceExpert:
    """Approach from behind with open fingers, grip, lift, (flip), carry, lower, open, back off. Each action is a
    function of the state alone (no phase kept between calls), so that a policy that sees the state can clone it and
    DAgger's labels of the states a learner visits agree with the demonstrations."""

    def __init__(self, env) -> None:
        self.env = env.unwrapped

    def reset(self) -> None:
        pass

    def waypoint(self) -> tuple[np.ndarray, str]:
        """The set-point to head for ``(7,)`` and the name of the step it belongs to."""
        env, magbot = self.env, self.env.sim.magbots[0]
        cube, goal, flip = env.sim.cube_pose()[0], env.task.goal[:3], env.task.config.flip
        pose, target, measured = magbot.gripper_setpoint(), magbot.gripper_target(), magbot.gripper_pose()
        open_f, closed_f = GEOMETRY.finger_opening_max_m, CLOSED_ON_CUBE_M
        carry_z = max(env.task.start_height + LIFT_M, goal[2] + CLEARANCE_M)
        grip = lambda x, y, z, f, beta=pose[4]: np.array(  # noqa: E731
            [x, y, z + GRIP_ABOVE_CENTRE_M, -np.pi / 2, beta, 0.0, f]
        )
        turned = not flip or abs(pose[4] - np.pi) < 0.02
        turning = flip and not turned and abs(pose[4]) > 0.05  # a turn under way is finished where it is
        on_goal = np.abs(cube[:2] - goal[:2]).max() < 0.004 and abs(cube[2] - goal[2]) < 0.003
        lowered = np.abs(pose[:3] - grip(*goal, 0.0)[:3]).max() < 1e-3  # at the place pose (the cube may sit askew)
        if turned and (on_goal or lowered):
            if pose[6] < open_f - 2e-4 or measured[6] < open_f - 1e-3:  # open where it is: no pull on the cube
                return np.append(pose[:6], open_f), "open"
            return grip(goal[0], goal[1] - 0.06, goal[2], open_f), "back off"
        if all(magbot.pad_contacts()) and pose[6] <= closed_f + 2e-4:  # holding it
            # Margins wide enough that a policy cloning this does not flip between steps on a millimetre: lower once
            # over the goal (and keep lowering within 4 mm of it), lift straight up only while 5 mm short of the
            # carrying height (closer, carrying corrects the height on the way).
            off_goal, below_carry = np.abs(pose[:2] - goal[:2]).max(), carry_z - (pose[2] - GRIP_ABOVE_CENTRE_M)
            if turned and (off_goal < 1e-3 or (off_goal < 4e-3 and below_carry > 2e-3)):
                return grip(*goal, closed_f), "lower"
            if below_carry > 5e-3 and not turning:
                return grip(pose[0], pose[1], carry_z, closed_f), "lift"
            if not turned:  # turn the cube short of the goal: mid-turn the movers' corners stick out
                x_turn = goal[0] + np.sign(pose[0] - goal[0]) * TURN_BEFORE_GOAL_M
                if turning or abs(pose[0] - x_turn) < 4e-3:
                    return grip(pose[0] if turning else x_turn, goal[1], carry_z, closed_f, np.pi), "flip"
                return grip(x_turn, goal[1], carry_z, closed_f), "carry"
            return grip(goal[0], goal[1], carry_z, closed_f), "carry"
        at_cube = grip(*cube, pose[6], 0.0)
        in_line = np.abs((pose - at_cube)[[0, 2]]).max() < 1e-3
        arrived = np.abs(target - pose).max() < 2e-4  # at the set-point, not passing through it
        closing = in_line and abs(pose[1] - cube[1]) < 1e-3 and target[6] < open_f - 2e-4  # closing was commanded
        if (arrived and _close(pose, at_cube)) or closing:
            return grip(*cube, closed_f, 0.0), "close"
        if target[6] < open_f - 2e-4 or measured[6] < open_f - 1e-3:  # a grasp that missed: open where it is first
            return np.append(pose[:6], open_f), "release"
        if in_line and pose[1] < cube[1]:
            return grip(*cube, open_f, 0.0), "around"
        return grip(cube[0], cube[1] - 0.05, cube[2], open_f, 0.0), "behind"

    def __call__(self, observation) -> np.ndarray:
        return _action_towards(self.env, self.waypoint()[0])


class TransportExpert:
    """Wait before each lane until its traffic mover will stay clear of the MagBot's width for the crossing,
    then cross to the next waiting spot; finally move to the goal. Each action is a function of the state: where
    the gripper is says which lane comes next, and once its movers reach a lane it goes on."""

    # Where the gripper waits (y): before lane 1, between the lanes (the MagBot's movers 39 mm clear of both lanes'
    # traffic footprints), the goal row.
    SPOTS_Y_M = (TRANSPORT_START_Y_M, 1.149, TRANSPORT_GOAL_Y_M)
    # Gripper y past which a crossing goes on: 8 and 4 mm short of where the MagBot's movers reach the lane's traffic
    # footprints (148 and 39 mm past the two spots). Short of it, one off its spot goes on while the lane stays clear
    # for CONTINUE_S, else backs to the spot.
    COMMIT_Y_M = (TRANSPORT_START_Y_M + 0.14, 1.149 + 0.035)

    def __init__(self, env) -> None:
        self.env = env.unwrapped

    def reset(self) -> None:
        pass

    def waypoint(self) -> tuple[np.ndarray, str]:
        """The set-point to head for ``(7,)`` and the name of the step it belongs to."""
        env, magbot = self.env, self.env.sim.magbots[0]
        pose, waypoint = magbot.gripper_setpoint(), magbot.gripper_target()
        spots = self.SPOTS_Y_M
        margin = 5e-3  # in y: wide enough for a policy that clones this
        if pose[1] >= spots[2] - margin:
            waypoint[:2] = env.task.goal[:2]
            return waypoint, "to the goal"
        lane = 0 if pose[1] < spots[1] - margin else 1  # the lane ahead
        waits, clear = env.task.lane_clearance_s(env.sim)
        committed = pose[1] > self.COMMIT_Y_M[lane]  # in the lane: go on
        under_way = pose[1] > spots[lane] + margin and clear[lane] >= CONTINUE_S
        if committed or under_way or (pose[1] > spots[lane] - margin and waits[lane] == 0):
            waypoint[1] = spots[lane + 1]
            return waypoint, f"cross lane {lane + 1}"
        waypoint[1] = spots[lane]
        return waypoint, f"wait for lane {lane + 1}"

    def __call__(self, observation) -> np.ndarray:
        return _action_towards(self.env, self.waypoint()[0])


class SingleTrackExpert:
    """Switch to single-track mode with the platform low (mover 3 in line), wait at the start while the oncoming
    mover would meet us in a one-tile corridor, then drive along the corridor line into area B. Each action is a
    function of the state (what the observation shows: the oncoming mover and the time until it sets off)."""

    PASSAGE_S = 9.0  # time to get through, with a margin a cloned policy keeps too (7 s did not: it met the mover)
    # Off the start by more than this (m, in y), a passage goes on; short of it, one that no longer has PASSAGE_S
    # less SLACK_S (more than the move there takes) backs to the start: a policy drifting off the start while the
    # oncoming mover is due is sent back, not on.
    COMMIT_M, SLACK_S = 0.05, 1.0

    def __init__(self, env) -> None:
        self.env = env.unwrapped

    def reset(self) -> None:
        pass

    def _may_go(self, slack_s: float = 0.0) -> bool:
        task, now = self.env.task, self.env.sim.time_s
        if task.config.corridor_tiles == 2:
            return True  # side by side in single-track mode
        parked = np.allclose(task.oncoming_schedule(now), task.route[-1])
        return parked or task.depart_s > now + self.PASSAGE_S - slack_s

    def waypoint(self) -> tuple[np.ndarray, str]:
        """The set-point to head for ``(7,)`` and the name of the step it belongs to."""
        env, magbot = self.env, self.env.sim.magbots[0]
        pose = magbot.gripper_setpoint()
        low_z = GEOMETRY.z_p_min + 0.002 + env.sim.scene.z_m + GEOMETRY.n  # mover 3 right below the platform
        start_x, start_y = env.task.route[-1][0], 0.32
        line = lambda x, y: np.array([x, y, low_z, 0.0, 0.0, 0.0, 0.0])  # noqa: E731
        ready = magbot.single_track() and not magbot.switching_mode()
        if ready and abs(pose[1] - CORRIDOR_Y_M) < 0.02:  # the last 2 cm onto the line while setting off along it
            return line(env.task.goal[0] + 0.05, CORRIDOR_Y_M), "through"
        at_start = np.abs(pose[:3] - line(start_x, start_y)[:3]).max() < 5e-3  # 5 mm: a cloned policy hovers
        off_start = pose[1] - start_y
        going = off_start > self.COMMIT_M or (off_start > 5e-3 and self._may_go(self.SLACK_S))
        if ready and (going or (at_start and self._may_go())):
            return line(start_x, CORRIDOR_Y_M), "onto the line"
        return line(start_x, start_y), "start"

    def __call__(self, observation) -> np.ndarray:
        return _action_towards(self.env, self.waypoint()[0], single_track=True)


EXPERTS = {
    ReachTask.name: ReachExpert,
    PickPlaceTask.name: PickPlaceExpert,
    TransportTask.name: TransportExpert,
    SingleTrackTask.name: SingleTrackExpert,
}


def expert_for(env):
    """The scripted expert of an environment made with ``gymnasium.make``."""
    return EXPERTS[env.unwrapped.task.name](env)


class MoverTeamExpert:
    """The three agents of a movers-as-agents env (``envs.magbot_movers_v0``) driven by their task's expert: its
    ``(9,)`` mover action split into each live agent's ``(3,)`` (the env exposes what the experts read)."""

    def __init__(self, env) -> None:
        self.env = env.unwrapped
        self.expert = EXPERTS[self.env.task.name](self.env)

    def reset(self) -> None:
        self.expert.reset()

    def __call__(self, observations) -> dict[str, np.ndarray]:
        action = self.expert(None).reshape(3, 3)
        return {agent: action[self.env.possible_agents.index(agent)] for agent in self.env.agents}
