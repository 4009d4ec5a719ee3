"""The XPlanar realism mode: which of the real system's imperfections (the paper's section V, SPEC section 6) a
scene models, with their parameters, and the pure functions the simulation applies once per control period.

``Realism()`` is the ideal model; ``Realism.xplanar()`` turns every part on. Each part is one switch. A parameter
the paper gives carries its source; every other value is an assumption, named as one where it is defined.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class PidSet:
    """One XPlanar low-level parameter set of a mover's tilt axes (alpha, beta), in Beckhoff's parallel form
    ``u = Kp (e + 1/Tn int e dt + Tv de/dt)``, the derivative delayed by ``T1``. The paper prints the numbers
    without units: the times are read as seconds, ``Kp`` in units of ``Realism.kp_unit_nm_per_rad``."""

    kp: float  # proportional gain, in units of Realism.kp_unit_nm_per_rad
    tn_s: float  # reset (integral) time
    tv_s: float  # derivative time
    t1_s: float  # derivative delay: not modelled (MuJoCo's derivative acts on the measured rate at once)

    def gains(self, kp_unit_nm_per_rad: float) -> tuple[float, float, float]:
        """(kp N m/rad, ki N m/(rad s), kd N m s/rad), ``Kp`` read in units of ``kp_unit_nm_per_rad``."""
        kp = self.kp * kp_unit_nm_per_rad
        return kp, kp / self.tn_s, kp * self.tv_s


# The paper's Table III: set 0 is XPlanar's default (the MagBot's default mode), set 1 the authors' own, which
# removes the single-track oscillation.
PARAMETER_SETS = {0: PidSet(35.0, 0.03, 0.015, 0.001), 1: PidSet(25.0, 0.12, 0.04, 0.015)}
# Integral (reset) times of the x, y, z and yaw axes, whose XPlanar parameters the paper does not give: an
# assumption, slow enough to leave the model's PD loops (mover.xml) stable.
PLANAR_RESET_TIME_S = 0.1


@dataclass(frozen=True)
class Randomization:
    """Domain randomisation, drawn at every reset (uniform in each range; (1, 1) and (0, 0) leave it off).

    ``mass_scale``: factor on the masses of the MagBots' parts and the cubes; ``friction_scale``: factor on every
    geom's sliding friction; ``gain_scale``: factor on every mover controller gain; ``latency_steps``: the movers'
    set-points arrive this many 1 ms steps late (whole numbers)."""

    mass_scale: tuple[float, float] = (1.0, 1.0)
    friction_scale: tuple[float, float] = (1.0, 1.0)
    gain_scale: tuple[float, float] = (1.0, 1.0)
    latency_steps: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        for name in ("mass_scale", "friction_scale", "gain_scale", "latency_steps"):
            low, high = _pair(getattr(self, name), f"Randomization.{name}")
            positive = name != "latency_steps"
            if not (low <= high and (low > 0 if positive else low >= 0)) or (
                not positive and (low != int(low) or high != int(high))
            ):
                allowed = "0 < low <= high" if positive else "whole numbers 0 <= low <= high"
                raise ValueError(f"Randomization.{name} must be a (low, high) range with {allowed}, got {(low, high)}")
            object.__setattr__(self, name, (int(low), int(high)) if not positive else (float(low), float(high)))

    def draw(self, rng: np.random.Generator) -> dict[str, float]:
        """One draw: mass, friction and gain factors and the latency in steps."""
        return {
            "mass_scale": float(rng.uniform(*self.mass_scale)),
            "friction_scale": float(rng.uniform(*self.friction_scale)),
            "gain_scale": float(rng.uniform(*self.gain_scale)),
            "latency_steps": int(rng.integers(self.latency_steps[0], self.latency_steps[1] + 1)),
        }


def _pair(value: object, name: str) -> tuple[float, float]:
    values = np.asarray(value, dtype=float).reshape(-1)
    if values.shape != (2,) or not np.isfinite(values).all():
        raise ValueError(f"{name} must be a (low, high) pair of finite numbers, got {value!r}")
    return float(values[0]), float(values[1])


@dataclass(frozen=True)
class Realism:
    """Which imperfections of the real XPlanar and Gripper MagBot the scene models (all off: the ideal model)."""

    # Low-level controllers: the movers' tilt axes as XPlanar PIDs with the paper's parameter sets (chosen by the
    # MagBot's mode as the paper does: ``parameter_sets`` = (set in default mode, set in single-track mode)), and an
    # integral term on the x, y, z and yaw axes (reset time PLANAR_RESET_TIME_S, an assumption).
    low_level_pid: bool = False
    parameter_sets: tuple[int, int] = (0, 1)
    # The unit of the paper's Kp. An assumption fitted to the paper's one finding about it: of the units tried
    # (1, 1.1, 1.25, 1.4, 1.55, 1.7, 1.85 N m/rad), 1.4 to 1.55 alone leave set 0 steady in default mode and
    # oscillating in single-track mode with set 1 steady in both, as the paper reports (python -m
    # magbot_rl.experiments oscillation checks it).
    kp_unit_nm_per_rad: float = 1.5
    # Yaw torque that depends on the mover's yaw: the paper finds it weakest near 45 + k 90 deg. The limit is
    # ``yaw_torque_nm * (1 - yaw_torque_dip * sin(2 yaw)**2)``; both numbers are assumptions (the paper gives none).
    yaw_torque_by_angle: bool = False
    yaw_torque_nm: float = 1.0
    yaw_torque_dip: float = 0.7
    # With that limit the movers' yaw must be planned within the torque they have: a set-point that needs more makes
    # the stiff yaw loop (Kp 1000 N m/rad, Kd 5 N m s/rad) saturate and swing hundreds of degrees past it, a limit
    # cycle the real XPlanar's following-error monitor would stop. The planner's yaw acceleration is capped at
    # yaw_accel_share of what the weakest torque gives a mover's own yaw inertia (0.3 N m / 0.005 kg m^2 = 60
    # rad/s^2 by default): the rest is left for the gear trains' loads. The share is an assumption.
    yaw_accel_share: float = 0.5
    # A temperature state per mover that rises with the yaw torque applied and lowers its limit (the paper: "the
    # higher the temperature, the less torque"): dT/dt = heating * tau**2 - (T - 0) / cooling_time; the limit
    # shrinks by derating_per_k per kelvin above ambient. All three are assumptions.
    heating: bool = False
    heating_k_per_nm2_s: float = 0.5
    cooling_time_s: float = 60.0
    derating_per_k: float = 0.01
    # Rotation zones: full turns only within zone_radius_m of zone centres (from each tile's corner, m); elsewhere a
    # mover's yaw stays within free_yaw_rad of a multiple of 90 deg (the paper: +-10 deg), or does not change.
    # The tile centre as the only zone, and its radius, are assumptions.
    rotation_zones: bool = False
    zone_centres_m: tuple[tuple[float, float], ...] = ((0.12, 0.12),)
    zone_radius_m: float = 0.02
    free_yaw_rad: float = math.radians(10.0)
    # Mechanical play and compliance: the alpha/beta gear trains (printed gears and toothed belts) as springs of
    # gear_stiffness_nm_per_rad with a dead band of +-gear_play_rad (rad of mover yaw), the finger lead screw with a
    # dead band of +-finger_play_m; Coulomb friction at the gripper's alpha and beta joints (N m) and each finger
    # slide (N). The paper reports play around alpha's zero and in beta, but no sizes: all are assumptions. A dead band
    # leaves the fingers one play behind the side they were driven from, so finger_play_m is fitted to Table II: 0.8 mm
    # puts the fingers' error (0.71 mm in both modes) mid-way in both modes' factor-of-two bands (0.55-1.0 mm did).
    play: bool = False
    gear_play_rad: float = math.radians(0.3)
    gear_stiffness_nm_per_rad: float = 8.0
    gear_damping_nm_s_per_rad: float = 0.05
    finger_play_m: float = 0.0008
    friction: bool = False
    alpha_friction_nm: float = 0.05
    beta_friction_nm: float = 1.5
    finger_friction_n: float = 2.0
    # Link lengths as built: each of links k12 (legs 1, 2) and k3 this much longer than the CAD length that the IK
    # uses (m). The MagBot is 3D-printed; deviations of a few tenths of a millimetre are an assumption.
    geometry_errors: bool = False
    link_length_errors_m: tuple[float, float, float] = (0.0004, -0.0003, 0.0005)
    # The printed legs and docking pins give a little: each leg's joint to its mover as a soft weld of time constant
    # leg_compliance_s instead of the rigid 2 ms, which takes up the strain that tile offsets and link errors put
    # on the closed chain. The value is an assumption.
    leg_compliance: bool = False
    leg_compliance_s: float = 0.01
    # Tiles as mounted: each tile places the movers over it off by a fixed (x, y) offset, drawn once per layout
    # (normal, tile_offset_std_m per axis, seed tile_offset_seed), which the mover's own position reading does not
    # see. The size is an assumption (mounting tolerances of a few tenths of a millimetre).
    tile_offsets: bool = False
    tile_offset_std_m: float = 0.0006
    tile_offset_seed: int = 2026
    # Measurement noise (white, per control period) and drift (a random walk) on the movers' reported poses and
    # wrenches: XPlanar's own readings. The sizes are assumptions.
    noise: bool = False
    pose_noise_m: float = 5e-6
    pose_noise_rad: float = 1e-4
    wrench_noise_n: float = 0.05
    wrench_noise_nm: float = 0.005
    drift_n_per_sqrt_s: float = 0.005
    randomization: Randomization = field(default_factory=Randomization)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.type == "bool" and not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"Realism.{f.name} must be true or false, got {value!r}")
            number = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
                value, (bool, np.bool_)
            )
            if f.type == "float" and not (number and math.isfinite(value) and value >= 0):
                raise ValueError(f"Realism.{f.name} must be a finite number >= 0, got {value!r}")
            if f.type == "float":
                object.__setattr__(self, f.name, float(value))
        if tuple(self.parameter_sets) not in {(a, b) for a in PARAMETER_SETS for b in PARAMETER_SETS}:
            raise ValueError(f"Realism.parameter_sets must be two of {list(PARAMETER_SETS)}, got {self.parameter_sets}")
        object.__setattr__(self, "parameter_sets", tuple(int(s) for s in self.parameter_sets))
        errors = np.asarray(self.link_length_errors_m, dtype=float)
        if errors.shape != (3,) or not (np.abs(errors) < 0.005).all():
            raise ValueError(
                f"Realism.link_length_errors_m must be 3 lengths in m below 5 mm, got {self.link_length_errors_m!r}"
            )
        object.__setattr__(self, "link_length_errors_m", tuple(float(v) for v in errors))
        centres = np.asarray(self.zone_centres_m, dtype=float)
        if centres.ndim != 2 or centres.shape[1] != 2 or not np.isfinite(centres).all():
            raise ValueError(f"Realism.zone_centres_m must be (x, y) pairs in m, got {self.zone_centres_m!r}")
        object.__setattr__(self, "zone_centres_m", tuple(tuple(float(v) for v in c) for c in centres))
        if not 0 <= self.yaw_torque_dip < 1:
            raise ValueError(f"Realism.yaw_torque_dip must be in [0, 1), got {self.yaw_torque_dip}")
        if min(self.cooling_time_s, self.yaw_torque_nm, self.kp_unit_nm_per_rad, self.yaw_accel_share) <= 0:
            names = "cooling_time_s, yaw_torque_nm, kp_unit_nm_per_rad and yaw_accel_share"
            raise ValueError(f"Realism.{names} must be > 0")
        if isinstance(self.randomization, dict):
            object.__setattr__(self, "randomization", Randomization(**self.randomization))
        if not isinstance(self.randomization, Randomization):
            raise ValueError(
                f"Realism.randomization must be a mapping of Randomization's ranges, got {self.randomization!r}"
            )
        seed = self.tile_offset_seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"Realism.tile_offset_seed must be a whole number >= 0, got {seed!r}")

    @classmethod
    def xplanar(cls, **overrides) -> Realism:
        """Every part on, as the paper describes the real system (``overrides``: fields to change)."""
        parts = ("low_level_pid", "yaw_torque_by_angle", "heating", "rotation_zones", "play", "friction",
                 "geometry_errors", "leg_compliance", "tile_offsets", "noise")  # fmt: skip
        return cls(**{**dict.fromkeys(parts, True), **overrides})

    @classmethod
    def from_option(cls, value: str | dict | Realism | None) -> Realism:
        """An env or scene option: ``"ideal"``, ``"xplanar"``, a ``Realism``, or a mapping of its fields (with an
        optional ``preset`` key, "ideal" by default, that the fields change); ``ValueError`` naming the keys."""
        if value is None or isinstance(value, Realism):
            return value if value is not None else cls()
        presets = {"ideal": cls, "xplanar": cls.xplanar}
        if isinstance(value, str):
            if value not in presets:
                raise ValueError(f"realism must be one of {list(presets)} or a mapping of fields, got {value!r}")
            return presets[value]()
        if not isinstance(value, dict):
            raise ValueError(f"realism must be one of {list(presets)} or a mapping of fields, got {value!r}")
        options = dict(value)
        preset = options.pop("preset", "ideal")
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(options) - set(names))
        if preset not in presets or unknown:
            raise ValueError(
                f"realism keys must be 'preset' ({list(presets)}) and fields of Realism {names}; got {value!r}"
            )
        return presets[preset](**options)

    @property
    def ideal(self) -> bool:
        """Whether nothing of the real system's imperfections is modelled."""
        return self == Realism()


def tile_offsets_m(realism: Realism, tile_grid_shape: tuple[int, int]) -> np.ndarray:
    """The fixed (x, y) placement offset of every tile ``(n_x, n_y, 2)`` (m); zeros without ``tile_offsets``."""
    if not realism.tile_offsets:
        return np.zeros((*tile_grid_shape, 2))
    rng = np.random.default_rng(realism.tile_offset_seed)
    return rng.normal(0.0, realism.tile_offset_std_m, (*tile_grid_shape, 2))


def tilt_gains(realism: Realism, single_track: np.ndarray) -> np.ndarray:
    """``(n, 3)`` (kp, ki, kd) of each mover's tilt axes for its MagBot's mode ``single_track`` ``(n,)`` bool."""
    table = np.array([PARAMETER_SETS[s].gains(realism.kp_unit_nm_per_rad) for s in realism.parameter_sets])
    return table[np.asarray(single_track, dtype=int)]


def yaw_torque_limit_nm(realism: Realism, yaw_rad: np.ndarray, temperature_k: np.ndarray) -> np.ndarray:
    """Yaw torque available ``(...)`` (N m) at yaws ``(...)`` and temperatures above ambient ``(...)`` (K)."""
    limit = realism.yaw_torque_nm * (1.0 - realism.yaw_torque_dip * np.sin(2.0 * np.asarray(yaw_rad)) ** 2)
    if realism.heating:
        limit = limit * np.clip(1.0 - realism.derating_per_k * np.asarray(temperature_k), 0.1, 1.0)
    return limit


def yaw_accel_limit_rad_s2(realism: Realism, yaw_inertia_kg_m2: float, actuator_nm: float = math.inf) -> float:
    """The yaw acceleration (rad/s^2) the planner may ask of a mover of yaw inertia ``yaw_inertia_kg_m2`` under the
    yaw torque limit: ``yaw_accel_share`` of the weakest torque (at 45 deg, ambient temperature; at most the yaw
    actuator's own ``actuator_nm``) over the inertia. Heating's derating is not counted: the share leaves room."""
    weakest_nm = min(float(yaw_torque_limit_nm(realism, math.pi / 4, 0.0)), actuator_nm)
    return realism.yaw_accel_share * weakest_nm / yaw_inertia_kg_m2


def heated(realism: Realism, temperature_k: np.ndarray, torque_nm: np.ndarray, duration_s: float) -> np.ndarray:
    """Temperatures above ambient ``(n,)`` (K) after ``duration_s`` at yaw torques ``torque_nm`` ``(n,)``: the exact
    solution of dT/dt = heating tau**2 - T / cooling_time over the interval."""
    steady = realism.heating_k_per_nm2_s * realism.cooling_time_s * np.asarray(torque_nm) ** 2
    decay = math.exp(-duration_s / realism.cooling_time_s)
    return steady + (np.asarray(temperature_k) - steady) * decay


def in_rotation_zone(realism: Realism, tile_size_m: float, xy_m: np.ndarray) -> np.ndarray:
    """Whether movers at ``xy_m`` ``(..., 2)`` stand in a rotation zone: ``(...)`` bool."""
    local = np.mod(np.asarray(xy_m, dtype=float), tile_size_m)[..., None, :]  # (..., 1, 2) from the tile corner
    centres = np.array(realism.zone_centres_m)
    # A zone near a tile edge reaches over into the neighbour tile: compare with the centres one tile either side.
    shifts = np.array([[i, j] for i in (-1, 0, 1) for j in (-1, 0, 1)], dtype=float) * tile_size_m
    all_centres = (centres[:, None, :] + shifts[None]).reshape(-1, 2)
    return (np.linalg.norm(local - all_centres, axis=-1) <= realism.zone_radius_m).any(axis=-1)


def _band_offset_rad(yaw_rad: np.ndarray) -> np.ndarray:
    """How far yaws ``(...)`` lie from the nearest multiple of 90 deg (rad): ``(...)``."""
    quarter = math.pi / 2
    yaw = np.asarray(yaw_rad)
    return np.abs(yaw - quarter * np.round(yaw / quarter))


def yaw_outside_band(realism: Realism, yaw_rad: np.ndarray) -> np.ndarray:
    """Whether yaws ``(...)`` lie more than ``free_yaw_rad`` from every multiple of 90 deg: ``(...)`` bool."""
    return _band_offset_rad(yaw_rad) > realism.free_yaw_rad + 1e-9


def first_zone_violation(realism: Realism, tile_size_m: float, movers: np.ndarray, start: np.ndarray) -> tuple:
    """The first sample ``i`` and mover ``k`` of a path ``movers`` ``(S, M, 3)`` (x, y, yaw) where a mover outside
    the rotation zones turns to a yaw outside the free band, further from it than at ``start`` ``(M, 3)``; (-1, -1)
    when the path keeps the rule. A mover already outside the band may stay there or turn back towards it."""
    yaw = movers[..., 2]
    # Turning further out of the band counts; turning back towards it (or standing still) does not.
    further = _band_offset_rad(yaw) > _band_offset_rad(start[:, 2])[None] + 1e-9
    away = (np.abs(yaw - start[None, :, 2]) > 1e-9) & further
    bad = away & yaw_outside_band(realism, yaw) & ~in_rotation_zone(realism, tile_size_m, movers[..., :2])
    if not bad.any():
        return -1, -1
    sample, mover = np.argwhere(bad)[0]
    return int(sample), int(mover)
