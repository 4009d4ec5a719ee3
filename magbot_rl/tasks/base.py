"""Task base: what every task provides (scene, episode start, goals, reward terms, success) and shared helpers.

A task never builds models itself: it describes its scene with :class:`~magbot_rl.model.scene.SceneConfig`, and acts
on a :class:`~magbot_rl.sim.simulation.Simulation` through its public methods. Every task has one success function,
used by the reward, the termination and ``info["is_success"]``. Goal terms are functions of (achieved, desired)
goal batches so that goal-conditioned tasks can recompute rewards for relabelled goals (HER); the other terms are
stored per step in ``info``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from magbot_rl import rewards
from magbot_rl.model.constants import MOVER
from magbot_rl.model.kinematics import check_workspace, describe_limits
from magbot_rl.model.scene import SceneConfig
from magbot_rl.sim.collisions import Collisions
from magbot_rl.sim.simulation import TRACKING_MARGIN_M, Simulation

# Tasks keep movers this far inside the tiles, room for their tracking error.

SAFE_MOVER_SIZE_M = MOVER.mover_size_m + 2 * TRACKING_MARGIN_M
COLLISION_KINDS = Collisions.kinds()
MOVER_SPEED_RANGE_M_S = (0.05, 2.0)  # speeds the tasks allow for the movers they drive themselves (traffic)


@dataclass(frozen=True)
class ResetOption:
    """One key of ``reset(options=...)``: what it pins, its shape and its allowed range (per element)."""

    doc: str
    shape: tuple[int, ...] = ()
    low: float = -np.inf
    high: float = np.inf

    def validate(self, name: str, value) -> np.ndarray:
        """``value`` as a float array of this option's shape; ValueError naming what is allowed otherwise."""
        allowed = f"{self.doc}: shape {self.shape}, each in [{self.low:g}, {self.high:g}]"
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"reset option {name!r} must be numbers ({allowed}), got {value!r}") from None
        if array.shape != self.shape or not np.isfinite(array).all():
            raise ValueError(f"reset option {name!r} must be finite with {allowed}, got {value!r}")
        if (array < self.low).any() or (array > self.high).any():
            raise ValueError(f"reset option {name!r} is out of range ({allowed}), got {value!r}")
        return array


class OptionError(ValueError):
    """An option (of a task, the env or a training config) given a value that its type or :class:`Rule` does not
    allow. ``reason`` says what was given and what is allowed without naming the option, so that each caller names
    it its own way (``config key 'env.kwargs.tolerance_m'``)."""

    def __init__(self, option: str, reason: str, owner: str = "") -> None:
        self.option, self.reason = option, reason
        super().__init__(f"{owner + ' ' if owner else ''}option {option!r}: {reason}")


@dataclass(frozen=True)
class Rule:
    """The values a number option allows besides being finite and of its type: the one vocabulary of range checks.
    Task options declare theirs once, in their config field (:func:`option`); the training config keeps tables of
    them. For a pair the bounds hold for each element."""

    low: float = -math.inf  # smallest allowed value
    high: float = math.inf  # largest allowed value
    low_open: bool = False  # low itself is not allowed (greater than low)
    high_open: bool = False  # high itself is not allowed (less than high)
    choices: tuple = ()  # the only allowed values, instead of the bounds (when not empty)
    also: tuple = ()  # values allowed besides the bounds (SB3's gradient_steps=-1, ent_coef="auto")
    ordered: bool = False  # a (low, high) pair: the first element at most the second

    def describe(self) -> str:
        """What is allowed, in words: ``finite and in (0, 1]``, ``finite and at least 1``, ``one of [1, 2]``."""
        if self.choices:
            text = f"one of {list(self.choices)}"
        elif self.low > -math.inf and self.high < math.inf:
            low, high = _number_text(self.low), _number_text(self.high)
            text = f"finite and in {'(' if self.low_open else '['}{low}, {high}{')' if self.high_open else ']'}"
        elif self.low > -math.inf:
            text = f"finite and {'greater than' if self.low_open else 'at least'} {_number_text(self.low)}"
        elif self.high < math.inf:
            text = f"finite and {'less than' if self.high_open else 'at most'} {_number_text(self.high)}"
        else:
            text = "a finite number"
        return text + "".join(f" or {value!r}" for value in self.also)

    def allows(self, value: Any) -> bool:
        """Whether the single (not pair) ``value`` is allowed."""
        if any(value == other and type(value) is type(other) for other in self.also):
            return True
        if self.choices:
            return value in self.choices
        if not is_finite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below


def _number_text(value: float) -> str:
    """``4294967295`` for whole numbers (not ``4.29497e+09``), ``0.192`` and ``3.14159`` for the others."""
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


def is_number(value: Any) -> bool:
    """A real number that is not a bool (YAML's true is no 1)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def is_finite(value: Any) -> bool:
    """A number (:func:`is_number`) that is finite as a float: not NaN, not infinite, no int beyond a float's range."""
    try:
        return is_number(value) and math.isfinite(float(value))
    except OverflowError:
        return False


def option(default: Any, within: tuple[float, float] | None = None, **rule: Any) -> Any:
    """A task config field with a default and its :class:`Rule` (``option(0.01, low=0.0, low_open=True)``;
    ``within=(low, high)`` for a range the task also states elsewhere); an unknown rule key is a TypeError when the
    module is imported."""
    if within is not None:
        rule = {"low": within[0], "high": within[1], **rule}
    return field(default=default, metadata={"rule": Rule(**rule)})


class TaskConfig:
    """Base of the tasks' frozen config dataclasses: a config checks its fields with :func:`check_option` however
    it is made (from YAML, by an env, by hand), and keeps them in the fields' types (a list pair as a tuple)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, check_option(type(self), f.name, getattr(self, f.name)))


def check_option(config_type: type, name: str, value: Any, owner: str = "") -> Any:
    """``value`` of task option ``name`` as the config takes it: a bool; an int (not a bool); a float (ints too,
    returned as float), finite; a tuple of floats from a list or tuple of the default's length, finite; and inside the
    field's :class:`Rule` (``metadata["rule"]``), if it has one. OptionError (a ValueError) saying what was given and
    what is allowed otherwise; ``owner`` (the task's name) starts its message."""
    fields = {f.name: f for f in dataclasses.fields(config_type)}
    if name not in fields:
        raise TypeError(f"{owner or config_type.__name__} has no option {name!r}; task options: {sorted(fields)}")
    default, rule = fields[name].default, fields[name].metadata.get("rule", Rule())
    got = f"got {type(value).__name__} {value!r}"

    def fail(reason: str) -> OptionError:
        return OptionError(name, reason, owner)

    if isinstance(default, bool):
        if not isinstance(value, bool | np.bool_):
            raise fail(f"expected bool (true or false), {got}")
        return bool(value)
    elif isinstance(default, int):
        if not isinstance(value, numbers.Integral) or isinstance(value, bool | np.bool_):
            raise fail(f"expected int, {got}")
        value = int(value)
    elif isinstance(default, float):
        if not is_number(value):
            raise fail(f"expected float or int, {got}")
        if not is_finite(value):
            raise fail(f"must be finite, {got}")
        value = float(value)
    elif isinstance(default, tuple):
        size = len(default)
        if (not isinstance(value, list | tuple | np.ndarray) or np.ndim(value) != 1 or len(value) != size
                or not all(map(is_number, value))):  # fmt: skip
            raise fail(f"expected a list of {size} numbers, {got}")
        if not all(map(is_finite, value)):
            raise fail(f"must be finite numbers, {got}")
        value = tuple(float(v) for v in value)
        if not all(rule.allows(v) for v in value) or (rule.ordered and value[0] > value[-1]):
            order = ", the first at most the second" if rule.ordered else ""
            raise fail(f"must be {size} numbers each {rule.describe()}{order}, got {list(value)}")
        return value
    elif not rule.choices:  # a new kind of field: say so rather than call every value of it not a number
        raise TypeError(f"{config_type.__name__}.{name}: check_option knows bool, int, float and tuple fields")
    if not rule.allows(value):
        raise fail(f"must be {rule.describe()}, {got}")
    return value


POSE_OPTION_DOC = "gripper pose (x, y, z, alpha, beta, gamma, f) in m/rad, inside the workspace"


def rotation_6d(quat: np.ndarray) -> np.ndarray:
    """First two columns of the rotation matrix of a (w, x, y, z) quaternion ``(6,)``: no sign flips."""
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array(
        [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y),
         2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)]
    )  # fmt: skip


def term_floor(weight: float, low: float, high: float) -> float:
    """The lowest value of a reward term ``weight * x`` with ``x`` in ``[low, high]``."""
    return min(weight * low, weight * high)


def up_vector(quat: np.ndarray) -> np.ndarray:
    """The body z axis (red half's direction for the cube) in the world frame ``(3,)``."""
    w, x, y, z = quat / np.linalg.norm(quat)
    return np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])


class Task:
    """Base of the tasks. Subclasses set ``name``, ``config_type`` and the hooks below."""

    name = ""
    config_type: type  # the frozen dataclass of the task's options
    default_axes: tuple[str, ...] = ("x", "y", "z")
    goal_conditioned = False  # Dict observations with achieved and desired goals (HER)
    needs_mode_switch = False  # the gripper action gets a mode component (> 0: single-track)
    max_episode_steps = 100
    goal_size = 3  # length of the goal vector
    reset_options: dict[str, ResetOption] = {}  # what reset(options=...) can pin; the rest is drawn

    def __init__(self, **options) -> None:
        fields = {f.name for f in dataclasses.fields(self.config_type)}
        unknown = sorted(set(options) - fields)
        if unknown:
            raise TypeError(f"{self.name} has no option {unknown}; task options: {sorted(fields)}")
        try:  # types and ranges from the config's fields (TaskConfig), the same checks as a training config's
            self.config = self.config_type(**options)
        except OptionError as error:
            raise OptionError(error.option, error.reason, self.name) from None
        self.goal = np.zeros(self.goal_size)

    def scene(self) -> SceneConfig:
        raise NotImplementedError

    def check_options(self, options: dict | None) -> dict[str, np.ndarray]:
        """Validated ``reset(options=...)``: each key one of :attr:`reset_options`; ValueError otherwise."""
        options = {} if options is None else options
        if not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict, got {type(options).__name__}")
        unknown = sorted(set(options) - set(self.reset_options))
        if unknown:
            allowed = {k: v.doc for k, v in self.reset_options.items()}
            raise ValueError(f"{self.name} has no reset option {unknown}; allowed: {allowed or 'none'}")
        return {k: self.reset_options[k].validate(k, v) for k, v in options.items()}

    def start(self, sim: Simulation, rng: np.random.Generator, options: dict[str, np.ndarray]) -> None:
        """Start the episode: start pose, objects, goal (into ``self.goal``), drawn from ``rng`` except what
        ``options`` (checked by :meth:`check_options`) pin; a pinned value that the task cannot start from raises
        ValueError before the scene moves."""
        raise NotImplementedError

    def before_step(self, sim: Simulation, step: int) -> None:
        """Command anything the task moves itself (traffic) before the agent's step is simulated."""

    def achieved_goal(self, sim: Simulation) -> np.ndarray:
        raise NotImplementedError

    def observation(self, sim: Simulation) -> np.ndarray:
        """Task part of the observation (objects, goal), float64, finite."""
        raise NotImplementedError

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def goal_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of achieved and desired goals (goal-conditioned tasks)."""
        raise NotImplementedError

    def goal_terms(self, achieved: np.ndarray, desired: np.ndarray, success: np.ndarray) -> dict[str, np.ndarray]:
        """Weighted reward terms that depend on the goals, ``(B, k)`` x2 and the :meth:`success` of the same
        transitions ``(B,)`` -> ``{name: (B,)}``. The success is passed in, never recomputed here: a reward can only
        pay for a success the env reports."""
        raise NotImplementedError

    def success(self, achieved: np.ndarray, desired: np.ndarray, released: np.ndarray) -> np.ndarray:
        """The task's one success function, ``(B, k)`` x2, ``(B,)`` -> ``(B,)`` bool; ``released``: the gripper
        holds nothing (see :meth:`released`)."""
        raise NotImplementedError

    def step_terms(self, sim: Simulation, collisions: Collisions, projection: float) -> dict[str, float]:
        """Weighted goal-independent terms of one step."""
        counts = collisions.counts()
        penalties = (
            self.config.w_collision * rewards.collision(np.array([counts[k] for k in COLLISION_KINDS]))
        ).tolist()
        terms = {f"collision_{kind}": p for kind, p in zip(COLLISION_KINDS, penalties)}
        terms["workspace"] = float(self.config.w_workspace * rewards.workspace(projection, 0.01))
        return terms

    def mover_terms(self, collisions: dict[str, int], strain_m: float, w_strain: float) -> dict[str, float]:
        """Weighted terms of one mover acting as an agent (``envs.magbot_movers_v0``): ``own_collision_<kind>``
        for the collisions it took part in (``Collisions.for_mover``, weighted by ``w_collision``) and
        ``own_strain``, ``w_strain`` times the workspace term of how far its proposal was from the mover commanded
        (scale 0.01 m)."""
        kinds = list(collisions)
        penalties = self.config.w_collision * rewards.collision(np.array([collisions[k] for k in kinds]))
        terms = {f"own_collision_{kind}": p for kind, p in zip(kinds, penalties.tolist())}
        terms["own_strain"] = float(w_strain * rewards.workspace(strain_m, 0.01))
        return terms

    def min_step_reward(self) -> float:
        """The lowest reward one step can pay, every term at its bound (<= 0). An episode that ends because the
        task's object left the layout is charged this for each step it had left, so that losing the object never
        pays better than trying (it would, with rewards below 0, were the episode simply to end)."""
        return -(len(COLLISION_KINDS) * abs(self.config.w_collision) + abs(self.config.w_workspace))

    def object_off_layout_charge(self, steps_left: int) -> float:
        """What losing the task's object off the layout costs with ``steps_left`` steps of the episode to go: the
        worst those steps could have paid (:meth:`min_step_reward` each), so that it never beats trying."""
        return max(steps_left, 0) * self.min_step_reward()

    def released(self, sim: Simulation) -> bool:
        """Whether the gripper holds nothing (no pad touches a cube); stored per step as ``info["released"]``."""
        return not sim.scene.cubes or not any(sim.magbots[0].pad_contacts())

    @staticmethod
    def workspace_flags(sim: Simulation, pose: np.ndarray) -> int:
        """The limits (default mode) that a gripper ``pose`` breaks with its movers the tracking margin inside the
        tiles; 0 where it is a safe place to start or aim for."""
        return int(check_workspace(pose, False, sim.scene.layout, sim.scene.z_m, mover_size_m=SAFE_MOVER_SIZE_M))

    def workspace_error(self, sim: Simulation, pose: np.ndarray, what: str) -> None:
        """ValueError naming the broken limits if :meth:`workspace_flags` of ``pose`` is not 0."""
        flags = self.workspace_flags(sim, pose)
        if flags:
            raise ValueError(f"{what} {np.round(pose, 6).tolist()} breaks {describe_limits(flags)}")
