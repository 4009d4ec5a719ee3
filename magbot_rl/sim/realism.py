"""The realism parts that act once per control period (``magbot_rl.model.realism`` builds the rest into the model):
tilt-axis gains by the MagBot's mode, the yaw torque limit by angle and temperature, heating, measurement noise and
drift, set-point latency and domain randomisation. All of it is NumPy over the movers, never per 1 ms step."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from magbot_rl.model.realism import Realism, heated, tile_offsets_m, tilt_gains, yaw_torque_limit_nm
from magbot_rl.model.scene import MOVER_JOINTS, SceneConfig, integral_actuator

_TILT = [MOVER_JOINTS.index("alpha"), MOVER_JOINTS.index("beta")]
_SEED_SALT = 0x5EA1  # the noise stream's own seed next to the simulation's: the ideal model draws nothing from it


class RealismState:
    """What the realism parts keep between periods for one simulation: temperatures, drift, this episode's draws."""

    def __init__(self, model: mujoco.MjModel, scene: SceneConfig, seed: int | None, steps_per_period: int) -> None:
        self.realism: Realism = scene.realism
        latest = self.realism.randomization.latency_steps[1]
        if latest >= steps_per_period:
            raise ValueError(
                f"Realism.randomization.latency_steps must stay below the {steps_per_period} physics steps of a "
                f"control period, got up to {latest}"
            )
        self.active = not self.realism.ideal  # whether begin_period has anything to do
        n = scene.n_movers
        self._mover_actuators = np.array([[model.actuator(f"mover{k}/{a}").id for a in MOVER_JOINTS] for k in range(n)])
        self._gamma_joints = np.array([model.joint(f"mover{k}/gamma").id for k in range(n)])
        self._gamma_dofs = model.jnt_dofadr[self._gamma_joints]
        self._gamma_qpos = model.jnt_qposadr[self._gamma_joints]
        if self.realism.low_level_pid:
            names = [[integral_actuator(k, a) for a in MOVER_JOINTS] for k in range(n)]
            self._integrals = np.array([[model.actuator(name).id for name in row] for row in names])
        else:
            self._integrals = np.zeros((n, 0), dtype=int)
        # Nominal values that domain randomisation scales from at every reset.
        self._nominal = {
            "actuator_gainprm": model.actuator_gainprm.copy(),
            "actuator_biasprm": model.actuator_biasprm.copy(),
            "actuator_gear": model.actuator_gear.copy(),
            "body_mass": model.body_mass.copy(),
            "body_inertia": model.body_inertia.copy(),
            "geom_friction": model.geom_friction.copy(),
        }
        randomised = [i for i in range(model.nbody) if model.body(i).name.startswith(("magbot", "cube"))]
        self._randomised_bodies = np.array(randomised, dtype=int)
        self._tile_offsets = tile_offsets_m(self.realism, scene.layout.mask.shape)  # (n_x, n_y, 2)
        self._tile_size_m = scene.layout.tile_size_m
        self.rng = np.random.default_rng(None if seed is None else [seed, _SEED_SALT])
        self.draw = {"mass_scale": 1.0, "friction_scale": 1.0, "gain_scale": 1.0, "latency_steps": 0}
        self.temperature_k = np.zeros(n)
        self.pose_noise = np.zeros((n, 6))
        self.wrench_noise = np.zeros((n, 6))
        self._drift = np.zeros((n, 6))
        self._late_controls: np.ndarray | None = None  # the last steps of the previous period, undelayed

    # ------------------------------------------------------------------ episode start
    def reset(self, model: mujoco.MjModel, seed: int | None) -> None:
        """New episode: temperatures at ambient, no drift, a new randomisation draw applied to ``model``."""
        if seed is not None:
            self.rng = np.random.default_rng([seed, _SEED_SALT])
        self.temperature_k[:] = 0.0
        self._drift[:] = 0.0
        self._late_controls = None
        if self.realism.randomization != type(self.realism.randomization)():
            self.draw = self.realism.randomization.draw(self.rng)
            self._apply_draw(model)
        self._draw_noise(0.0)

    def _apply_draw(self, model: mujoco.MjModel) -> None:
        nominal, draw = self._nominal, self.draw
        movers = self._mover_actuators.ravel()
        model.actuator_gainprm[movers] = nominal["actuator_gainprm"][movers] * draw["gain_scale"]
        model.actuator_biasprm[movers] = nominal["actuator_biasprm"][movers] * draw["gain_scale"]
        integrals = self._integrals.ravel()
        model.actuator_gear[integrals] = nominal["actuator_gear"][integrals] * math.sqrt(draw["gain_scale"])
        bodies = self._randomised_bodies
        model.body_mass[bodies] = nominal["body_mass"][bodies] * draw["mass_scale"]
        model.body_inertia[bodies] = nominal["body_inertia"][bodies] * draw["mass_scale"]
        model.geom_friction[:, 0] = nominal["geom_friction"][:, 0] * draw["friction_scale"]

    # ------------------------------------------------------------------ one period
    def begin_period(self, model: mujoco.MjModel, data: mujoco.MjData, single_track: np.ndarray) -> None:
        """Before a period: the tilt gains of each mover's parameter set (``single_track`` ``(n,)``: its MagBot's
        mode; free movers count as default mode) and the yaw torque each mover has where it stands."""
        realism = self.realism
        if realism.low_level_pid:
            kp, ki, kd = (tilt_gains(realism, single_track) * self.draw["gain_scale"]).T
            tilt = self._mover_actuators[:, _TILT]
            model.actuator_gainprm[tilt, 0] = kp[:, None]
            model.actuator_biasprm[tilt, 1] = -kp[:, None]
            model.actuator_biasprm[tilt, 2] = -kd[:, None]
            tilt_integrals = self._integrals[:, _TILT]
            old_gear, new_gear = (
                model.actuator_gear[tilt_integrals, 0],
                np.broadcast_to(np.sqrt(ki)[:, None], tilt_integrals.shape),
            )
            changed = old_gear != new_gear
            if changed.any():  # bumpless: the integral's force (gear x state) is kept through a parameter-set switch
                states = model.actuator_actadr[tilt_integrals[changed]]
                data.act[states] *= old_gear[changed] / new_gear[changed]
                model.actuator_gear[tilt_integrals, 0] = new_gear
        if realism.yaw_torque_by_angle:
            limit = yaw_torque_limit_nm(realism, data.qpos[self._gamma_qpos], self.temperature_k)
            model.jnt_actfrcrange[self._gamma_joints] = np.stack([-limit, limit], axis=1)

    def fill_integral_controls(self, model: mujoco.MjModel, controls: np.ndarray, plan: np.ndarray, z_m: np.ndarray):
        """Controls of the integral actuators for a period's set-points ``plan`` ``(steps, n, 3)`` (x, y, yaw) and
        flight altitudes ``z_m`` ``(steps, n)`` into ``controls`` ``(steps, nu)``: gear times the set-point (tilt
        set-points are 0)."""
        if not self.realism.low_level_pid:
            return
        gear = model.actuator_gear[self._integrals, 0]  # (n, 6)
        references = np.zeros((*plan.shape[:2], 6))
        references[..., [0, 1, 5]] = plan
        references[..., 2] = z_m
        controls[:, self._integrals] = gear[None] * references

    def offset(self, planar: np.ndarray) -> None:
        """Add the offset of the tile under each planned mover to its (x, y) controls ``(steps, n, 3)``, in place."""
        if not self.realism.tile_offsets:
            return
        shape = np.array(self._tile_offsets.shape[:2]) - 1
        tiles = np.clip(np.floor(planar[..., :2] / self._tile_size_m).astype(int), 0, shape)
        planar[..., :2] += self._tile_offsets[tiles[..., 0], tiles[..., 1]]

    def delay(self, controls: np.ndarray) -> None:
        """Shift a period's controls ``(steps, nu)`` in place by this episode's latency: its first steps repeat
        the previous period's last controls (at the episode's start, its first)."""
        late = self.draw["latency_steps"]
        if not late:
            return
        undelayed = controls.copy()
        previous = self._late_controls if self._late_controls is not None else np.repeat(controls[:1], late, axis=0)
        controls[late:] = undelayed[:-late]
        controls[:late] = previous
        self._late_controls = undelayed[-late:].copy()

    def end_period(self, data: mujoco.MjData, duration_s: float) -> None:
        """After a period: temperatures from the yaw torques applied, then the period's noise and drift."""
        if self.realism.heating:
            torque = data.qfrc_actuator[self._gamma_dofs]
            self.temperature_k = heated(self.realism, self.temperature_k, torque, duration_s)
        self._draw_noise(duration_s)

    def _draw_noise(self, duration_s: float) -> None:
        realism = self.realism
        if not realism.noise:
            return
        n = len(self.temperature_k)
        pose_std = np.array([realism.pose_noise_m] * 3 + [realism.pose_noise_rad] * 3)
        wrench_std = np.array([realism.wrench_noise_n] * 3 + [realism.wrench_noise_nm] * 3)
        # The drift of a torque is the force's over a 0.1 m lever (about a mover's half width): an assumption.
        drift_std = realism.drift_n_per_sqrt_s * math.sqrt(duration_s) * np.array([1.0] * 3 + [0.1] * 3)
        self._drift += self.rng.normal(0.0, 1.0, (n, 6)) * drift_std
        self.pose_noise = self.rng.normal(0.0, 1.0, (n, 6)) * pose_std
        self.wrench_noise = self.rng.normal(0.0, 1.0, (n, 6)) * wrench_std + self._drift
