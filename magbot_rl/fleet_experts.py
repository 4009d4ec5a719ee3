"""Scripted experts of the fleet tasks (``magbot_fleet_v0``): one waypoint policy per MagBot and a right-of-way
rule for what they share, a lane of the corridor (passage) or a pair's crossing zone (pick and place).

Right of way: a MagBot enters a shared part only when it holds it; of those waiting for a free one the lowest index
takes it, and it is free again when its holder has finished (it then sits in its bay or at its goal, out of the way).
An expert reads the true state from the env and returns an action dict for ``env.agents``.
"""

from __future__ import annotations

import numpy as np

from magbot_rl.experts import CLEARANCE_M, CLOSED_ON_CUBE_M, LIFT_M, _close, gripper_action
from magbot_rl.model.constants import GEOMETRY
from magbot_rl.tasks.fleet_passage import LOW_GRIPPER_Z_M

BEHIND_M = 0.05  # the gripper approaches its cube from this far behind
SETTLE_STEPS = {2: 8, 6: 8}  # steps at a pick-and-place waypoint for the pads to settle (close, open)


def action_towards(env, agent: str, waypoint: np.ndarray, single_track: bool | None = None) -> np.ndarray:
    """Action of ``agent`` moving its gripper target towards ``waypoint`` (7,) as far as one step allows, with the
    mode switch set to ``single_track`` (None: keep the mode)."""
    return gripper_action(env.sim.magbots[env.agent_index(agent)], env.action_maps[agent], waypoint, single_track)


class _Reservations:
    """Shared parts (lanes, crossing zones) each held by at most one MagBot until it finishes."""

    def __init__(self) -> None:
        self.holder: dict[int, int] = {}

    def request(self, part: int, b: int, live: set[int], waiting: list[int]) -> bool:
        """Whether MagBot ``b`` may enter ``part``; ``waiting`` lists every live MagBot that wants it now."""
        holder = self.holder.get(part)
        if holder is not None and holder not in live:
            del self.holder[part]  # finished: out of the way
            holder = None
        if holder is None and b == min(waiting):
            self.holder[part] = holder = b
        return holder == b


class PassageExpert:
    """Single-track throughout: wait at the start spot for its lane, then onto the lane, through the corridor and
    into its bay. One lane on a one-tile corridor (one at a time); on two tiles each direction has its own."""

    def __init__(self, env) -> None:
        self.env = env
        self.reset()

    def reset(self) -> None:
        self.phase = dict.fromkeys(range(self.env.task.n_magbots), 0)
        self.lanes = _Reservations()

    def _waypoint(self, b: int) -> np.ndarray:
        x, y = self.env.task.routes[b][self.phase[b]]
        return np.array([x, y, LOW_GRIPPER_Z_M, 0.0, 0.0, 0.0, 0.0])

    def __call__(self, observations: dict | None = None) -> dict[str, np.ndarray]:
        """Actions of the live agents (``observations`` unused: the expert reads the true state)."""
        env, task = self.env, self.env.task
        live = {env.agent_index(a) for a in env.agents}
        waiting = {}
        for b in sorted(live):
            if self.phase[b] == 0:
                waiting.setdefault(task.lane_row(b), []).append(b)
        actions = {}
        for agent in env.agents:
            b = env.agent_index(agent)
            magbot = env.sim.magbots[b]
            if self.phase[b] == 0:
                lane = task.lane_row(b)
                if self.lanes.request(lane, b, live, waiting[lane]):
                    self.phase[b] = 1
            elif self.phase[b] < 3 and _close(magbot.gripper_setpoint(), self._waypoint(b)):
                self.phase[b] += 1
            actions[agent] = action_towards(env, agent, self._waypoint(b), single_track=True)
        return actions


class FleetPickPlaceExpert:
    """Per MagBot: behind its cube with open fingers; once it holds its pair's crossing zone, around the cube,
    close, lift, over the goal, lower, open, back off."""

    def __init__(self, env) -> None:
        self.env = env
        self.reset()

    def reset(self) -> None:
        n = self.env.task.n_magbots
        self.phase, self.hold = dict.fromkeys(range(n), 0), dict.fromkeys(range(n), 0)
        self.cube_at: dict[int, np.ndarray] = {}  # where each cube sat when its MagBot went for it
        self.zones = _Reservations()

    def _plan(self, b: int) -> list[np.ndarray]:
        task = self.env.task
        cube = self.cube_at.get(b, self.env.sim.cube_pose(b)[0])
        goal, s = task.goals[b], task.facing(b)
        open_f, closed_f = GEOMETRY.finger_opening_max_m, CLOSED_ON_CUBE_M
        carry_z = max(task.start_height + LIFT_M, goal[2] + CLEARANCE_M)
        grip = task.grip_pose
        return [
            grip(b, cube[0], cube[1] - s * BEHIND_M, cube[2], open_f),  # 0: behind the cube (waits here)
            grip(b, cube[0], cube[1], cube[2], open_f),  # 1: around it
            grip(b, cube[0], cube[1], cube[2], closed_f),  # 2: close
            grip(b, cube[0], cube[1], carry_z, closed_f),  # 3: lift
            grip(b, goal[0], goal[1], carry_z, closed_f),  # 4: over the goal
            grip(b, goal[0], goal[1], goal[2], closed_f),  # 5: lower onto it
            grip(b, goal[0], goal[1], goal[2], open_f),  # 6: open
            grip(b, goal[0], goal[1] - s * BEHIND_M, goal[2], open_f),  # 7: back off
        ]

    def __call__(self, observations: dict | None = None) -> dict[str, np.ndarray]:
        """Actions of the live agents (``observations`` unused: the expert reads the true state)."""
        env = self.env
        live = {env.agent_index(a) for a in env.agents}
        waiting = {}
        for b in sorted(live):
            if self.phase[b] == 0:
                waiting.setdefault(b // 2, []).append(b)
        actions = {}
        for agent in env.agents:
            b = env.agent_index(agent)
            plan = self._plan(b)
            waypoint = plan[self.phase[b]]
            pose = env.sim.magbots[b].gripper_setpoint()
            if self.phase[b] == 0:
                if _close(pose, waypoint) and self.zones.request(b // 2, b, live, waiting[b // 2]):
                    self.phase[b], self.cube_at[b] = 1, env.sim.cube_pose(b)[0]
            elif self.phase[b] < len(plan) - 1 and _close(pose, waypoint):
                self.hold[b] += 1
                if self.hold[b] >= SETTLE_STEPS.get(self.phase[b], 2):
                    self.phase[b], self.hold[b] = self.phase[b] + 1, 0
            actions[agent] = action_towards(env, agent, waypoint, single_track=False)
        return actions


FLEET_EXPERTS = {"passage": PassageExpert, "pick_place": FleetPickPlaceExpert}


def fleet_expert_for(env):
    """The scripted expert of a ``magbot_fleet_v0`` parallel env (its task by ``env.task.name``)."""
    return FLEET_EXPERTS[env.task.name](env)
