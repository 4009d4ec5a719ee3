"""Does the MagBot scene compile for MuJoCo's batched engines, MJX (JAX) and MuJoCo Warp, and how closely do they
follow ``mujoco.mj_step``? Prints facts: each engine's own error messages, the model changes that made it accept
the scene (found by trying them one at a time), and for the accepted variant a short trajectory against mj_step
with its deviation and the speeds. Runs on whatever device JAX and Warp pick (CPU here).

    python benchmarks/check_gpu_engines.py                   # Reach and PickPlace scenes, 200 steps of 1 ms
    python benchmarks/check_gpu_engines.py --tasks reach --steps 100 --engines mjx

An engine whose package is missing is skipped with a message (``pip install -e ".[mjx]"``).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from magbot_rl.model.scene import build_spec
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks import PickPlaceTask, ReachTask, Task

TASKS = {"reach": ReachTask, "pick_place": PickPlaceTask}
# A joint position (m or rad) this far from mj_step's after the short run counts as a failed check: a quarter of
# the real robot's mean positioning error (SPEC §6), and well above float64 round-off over 200 steps.
QPOS_TOLERANCE = 1e-4
GRIPPER_TOLERANCE_M = 1e-4  # the same for the gripper point (site between the pads)
_BODY, _SUBTREE = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_XBODY


# ---------------------------------------------------------------------------------------------- model changes
@dataclass(frozen=True)
class Change:
    """One edit of the scene's ``MjSpec`` that an engine may need: ``applies`` says whether the spec has the
    feature, ``apply`` removes or replaces it in place; ``cost`` is what the edit does to the simulation."""

    name: str
    cost: str
    applies: Callable[[mujoco.MjSpec], bool]
    apply: Callable[[mujoco.MjSpec], None]


def _contact_sensors(spec: mujoco.MjSpec) -> list:
    return [s for s in spec.sensors if s.type == mujoco.mjtSensor.mjSENS_CONTACT]


def _collision_geoms(model: mujoco.MjModel, objtype: int, name: str) -> list[str]:
    """Names of the colliding geoms a contact sensor's body (its own geoms) or subtree (the body and its
    descendants) matches; an empty name (objtype unknown) matches anything and stays empty."""
    if objtype == mujoco.mjtObj.mjOBJ_UNKNOWN:
        return [""]
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    bodies = {root}
    if objtype == _SUBTREE:
        for body in range(root + 1, model.nbody):  # a child's id is always larger than its parent's
            if model.body_parentid[body] in bodies:
                bodies.add(body)
    colliding = (model.geom_contype | model.geom_conaffinity) != 0
    geoms = np.flatnonzero(np.isin(model.geom_bodyid, list(bodies)) & colliding)
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(g)) for g in geoms]


def _contact_sensors_by_geom(spec: mujoco.MjSpec) -> None:
    """Each contact sensor that matches bodies or subtrees becomes one sensor per pair of colliding geoms it
    covers, named ``<sensor>|<geom>[|<geom>]``: the sum of their counts is the original count."""
    model = spec.copy().compile()
    for sensor in _contact_sensors(spec):
        if sensor.objtype not in (_BODY, _SUBTREE) and sensor.reftype not in (_BODY, _SUBTREE):
            continue
        name, intprm = sensor.name, list(sensor.intprm[:3])
        firsts = _collision_geoms(model, sensor.objtype, sensor.objname)
        seconds = _collision_geoms(model, sensor.reftype, sensor.refname)
        spec.delete(sensor)
        for first in firsts:
            for second in seconds:
                spec.add_sensor(
                    name="|".join(part for part in (name, first, second) if part),
                    type=mujoco.mjtSensor.mjSENS_CONTACT,
                    objtype=mujoco.mjtObj.mjOBJ_GEOM,
                    objname=first,
                    reftype=mujoco.mjtObj.mjOBJ_GEOM if second else mujoco.mjtObj.mjOBJ_UNKNOWN,
                    refname=second,
                    intprm=intprm,
                )


def _delete_equalities(kind: int) -> Callable[[mujoco.MjSpec], None]:
    def delete(spec: mujoco.MjSpec) -> None:
        for equality in [e for e in spec.equalities if e.type == kind]:
            spec.delete(equality)

    return delete


def _has_equalities(kind: int) -> Callable[[mujoco.MjSpec], bool]:
    return lambda spec: any(e.type == kind for e in spec.equalities)


def _set_option(**values) -> Callable[[mujoco.MjSpec], None]:
    def set_option(spec: mujoco.MjSpec) -> None:
        for key, value in values.items():
            setattr(spec.option, key, value)

    return set_option


def _clear_autoreset(spec: mujoco.MjSpec) -> None:
    spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)


def _no_gravcomp(spec: mujoco.MjSpec) -> None:
    for body in spec.bodies:
        body.gravcomp = 0.0
    for joint in spec.joints:
        joint.actgravcomp = False


def _no_priority(spec: mujoco.MjSpec) -> None:
    for geom in spec.geoms:
        geom.priority = 0


def _condim_3(spec: mujoco.MjSpec) -> None:
    for geom in spec.geoms:
        geom.condim = min(geom.condim, 3)


# In the order they are tried. Each is a real feature of the scene; the first that makes an engine's error go away
# is what that error was about.
CHANGES = (
    Change(
        "contact sensors matching bodies/subtrees -> one contact sensor per colliding geom (pair)",
        "none for the physics; the collision and grasp checks sum more sensors (the MagBot's subtree has 11 geoms)",
        lambda spec: any(
            s.objtype in (_BODY, _SUBTREE) or s.reftype in (_BODY, _SUBTREE) for s in _contact_sensors(spec)
        ),
        _contact_sensors_by_geom,
    ),
    Change(
        "option disableflags: autoreset disabled -> MuJoCo's default (autoreset on)",
        "none: the flag is refused by name, but neither MJX nor Warp has an autoreset to disable (a diverged world "
        "stays non-finite), so the env checks for non-finite states itself, as it already does",
        lambda spec: bool(spec.option.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET),
        _clear_autoreset,
    ),
    Change(
        "elliptic friction cones -> pyramidal",
        "friction cone approximated by pyramid faces; grasp friction differs slightly",
        lambda spec: spec.option.cone == mujoco.mjtCone.mjCONE_ELLIPTIC,
        _set_option(cone=mujoco.mjtCone.mjCONE_PYRAMIDAL),
    ),
    Change(
        "implicitfast integrator -> Euler",
        "the stiff mover servos (kp 1e5 N/m) and pad springs lose their implicit damping; may need a smaller step",
        lambda spec: spec.option.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        _set_option(integrator=mujoco.mjtIntegrator.mjINT_EULER),
    ),
    Change(
        "weld equalities (the bearings that close the three legs onto the movers)",
        "the closed chain opens: the MagBot no longer rides on its movers",
        _has_equalities(mujoco.mjtEq.mjEQ_WELD),
        _delete_equalities(mujoco.mjtEq.mjEQ_WELD),
    ),
    Change(
        "tendon equalities (the gear train and lead screw)",
        "the gripper's alpha, beta and fingers no longer follow the movers' yaws",
        _has_equalities(mujoco.mjtEq.mjEQ_TENDON),
        _delete_equalities(mujoco.mjtEq.mjEQ_TENDON),
    ),
    Change(
        "joint equality (the two fingers kept symmetric)",
        "the fingers may open asymmetrically",
        _has_equalities(mujoco.mjtEq.mjEQ_JOINT),
        _delete_equalities(mujoco.mjtEq.mjEQ_JOINT),
    ),
    Change(
        "gravity compensation (movers' bodies, gravcomp through actuators)",
        "the servos carry the movers' weight: a steady sag of m g / kp",
        lambda spec: any(b.gravcomp for b in spec.bodies) or any(j.actgravcomp for j in spec.joints),
        _no_gravcomp,
    ),
    Change(
        "geom contact priority (the pads' own contact parameters)",
        "pad contacts mix their parameters with the other geom's; a held load creeps more",
        lambda spec: any(g.priority for g in spec.geoms),
        _no_priority,
    ),
    Change(
        "condim 4 (torsional friction of pads and cubes) -> 3",
        "a grasped cube may spin about the pads' normal",
        lambda spec: any(g.condim > 3 for g in spec.geoms),
        _condim_3,
    ),
)


def variant_spec(task: type[Task], changes: list[Change]) -> mujoco.MjSpec:
    """The task's scene spec with ``changes`` applied in order."""
    spec = build_spec(task().scene())
    for change in changes:
        change.apply(spec)
    return spec


# ---------------------------------------------------------------------------------------------- engines
@dataclass
class Engine:
    """An engine to check: ``accepts(model)`` raises the engine's own error where it rejects the model."""

    name: str
    accepts: Callable[[mujoco.MjModel], None]


def mjx_engine(impl: str, float64: bool = True) -> Engine | str:
    try:
        import jax
        from mujoco import mjx

        if impl == "warp":
            import mujoco_warp  # noqa: F401  (MJX's warp implementation calls it)
    except ImportError as error:
        return f"skipped: {error} (pip install -e '.[mjx]')"
    jax.config.update("jax_enable_x64", float64)  # float64 as mj_step; JAX's default is float32

    def accepts(model: mujoco.MjModel) -> None:
        model_x = mjx.put_model(model, impl=impl)
        data_x = mjx.put_data(model, mujoco.MjData(model), impl=impl)
        if impl == "jax":  # traces the whole step (no compilation): catches what only the step rejects
            jax.eval_shape(mjx.step, model_x, data_x)

    precision = "float64" if float64 else "float32"
    return Engine(f"MJX impl={impl!r} (jax {jax.__version__}, {precision}, devices {jax.devices()})", accepts)


def warp_engine() -> Engine | str:
    try:
        import warp as wp

        wp.config.quiet = True
        import mujoco_warp as mjw
    except ImportError as error:
        return f"skipped: {error} (pip install -e '.[mjx]')"
    wp.init()

    def accepts(model: mujoco.MjModel) -> None:
        mjw.put_model(model)
        mjw.put_data(model, mujoco.MjData(model))

    return Engine(f"MuJoCo Warp (warp {wp.__version__}, device {wp.get_preferred_device()})", accepts)


def engine_error(engine: Engine, spec: mujoco.MjSpec) -> str | None:
    """The engine's error for the compiled ``spec`` (type and message), or None where it accepts it."""
    try:
        engine.accepts(spec.compile())
    except Exception as error:  # noqa: BLE001  (any rejection is a fact to report)
        return f"{type(error).__name__}: {error}".strip()
    return None


def reduce(engine: Engine, task: type[Task]) -> tuple[list[tuple[str, Change]], str | None]:
    """The changes the engine needs, each with the error it removed, tried one at a time in :data:`CHANGES` order
    on top of those already needed; and the error left where no change helps (None: it accepts the variant)."""
    needed: list[tuple[str, Change]] = []
    error = engine_error(engine, variant_spec(task, []))
    while error is not None:
        applied = [change for _, change in needed]
        for change in CHANGES:
            if change in applied or not change.applies(variant_spec(task, applied)):
                continue
            after = engine_error(engine, variant_spec(task, [*applied, change]))
            if after != error:
                needed.append((error, change))
                error = after
                break
        else:
            return needed, error
    return needed, None


def report_engine(engine: Engine, task: type[Task]) -> list[Change] | None:
    """Print what the engine rejects in the task's scene and what had to go; the accepted variant's changes, or
    None where none was found."""
    needed, left = reduce(engine, task)
    if not needed and left is None:
        print("  accepts the scene as it is")
    for step, (error, change) in enumerate(needed, 1):
        print(f"  rejected: {error.splitlines()[0]}")
        print(f"    change {step}: {change.name}")
        print(f"      cost: {change.cost}")
    changes = [change for _, change in needed]
    if left is not None:
        print(f"  still rejected after {len(changes)} change(s), no listed change helps: {left.splitlines()[0]}")
        return None
    for change in changes:  # each change is needed: without it (the others kept) the engine rejects again
        without = engine_error(engine, variant_spec(task, [c for c in changes if c is not change]))
        print(f"  without '{change.name.split(' ->')[0]}' only: {'rejected' if without else 'ACCEPTED (not needed)'}")
    print(f"  accepted variant: {len(changes)} change(s)")
    return changes


# ---------------------------------------------------------------------------------------------- trajectory
@dataclass
class Run:
    """A reference start and control sequence: initial qpos and qvel, and ``ctrl`` ``(steps, nu)``."""

    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray


def planned_run(task: type[Task], steps: int) -> Run:
    """Controls of the suite's own planner for a gripper move from the scene's start (2 cm in x, 1 cm in y and z,
    alpha -0.2 rad, beta 0.3 rad, gamma 0.1 rad, fingers 3 mm closer), as the envs would send them."""
    sim = Simulation(task().scene())
    start = Run(sim.data.qpos.copy(), sim.data.qvel.copy(), np.zeros((0, sim.model.nu)))
    magbot = sim.magbots[0]
    magbot.command_gripper(magbot.gripper_pose() + np.array([0.02, 0.01, 0.01, -0.2, 0.3, 0.1, -0.003]))
    periods = []
    while sum(len(p) for p in periods) < steps:
        sim.step(1)
        periods.append(sim.last_controls())
    start.ctrl = np.concatenate(periods)[:steps]
    return start


@dataclass
class Result:
    """An engine's run of a :class:`Run`: qpos after each step ``(steps, nq)``, seconds of the first call
    (compilation included: XLA's for MJX, plus a first run with impl="warp"; MuJoCo Warp: its first step, which
    builds or loads the kernels), seconds per step after it, and the contact and constraint sizes it worked with."""

    qpos: np.ndarray
    first_s: float
    step_s: float
    sizes: str


def mj_step_run(model: mujoco.MjModel, run: Run) -> Result:
    """The run through ``mujoco.mj_step``, the reference."""
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = run.qpos, run.qvel
    mujoco.mj_forward(model, data)
    qpos = np.zeros((len(run.ctrl), model.nq))
    ncon = nefc = 0
    begin = time.perf_counter()
    for t, ctrl in enumerate(run.ctrl):
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
        qpos[t] = data.qpos
        ncon, nefc = max(ncon, data.ncon), max(nefc, data.nefc)
    seconds = (time.perf_counter() - begin) / len(run.ctrl)
    return Result(qpos, seconds, seconds, f"at most {ncon} contacts and {nefc} constraint rows in a step")


def mjx_run(model: mujoco.MjModel, run: Run, impl: str = "jax") -> Result:
    """The run through jitted ``mjx.step`` (one ``lax.scan`` over the controls); ``first_s`` is the tracing and XLA
    compilation (with impl="warp" also a first run, which builds Warp's kernels)."""
    import jax
    from mujoco import mjx

    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = run.qpos, run.qvel
    mujoco.mj_forward(model, data)
    model_x, data_x = mjx.put_model(model, impl=impl), mjx.put_data(model, data, impl=impl)

    def one_step(state, ctrl):
        stepped = mjx.step(model_x, state.replace(ctrl=ctrl))
        # With x64 on, put_data's index arrays are int32 and the step's int64: scan needs one carry type.
        stepped = jax.tree.map(lambda new, old: new.astype(old.dtype), stepped, state)
        return stepped, stepped.qpos

    rollout = jax.jit(lambda state, ctrl: jax.lax.scan(one_step, state, ctrl)[1])
    ctrl = jax.numpy.asarray(run.ctrl, dtype=data_x.ctrl.dtype)  # float32 under impl="warp"
    begin = time.perf_counter()
    compiled = rollout.lower(data_x, ctrl).compile()
    if impl == "warp":  # Warp builds its kernels at their first launch, not in XLA's compilation
        jax.block_until_ready(compiled(data_x, ctrl))
    first = time.perf_counter() - begin
    begin = time.perf_counter()
    qpos = np.asarray(jax.block_until_ready(compiled(data_x, ctrl)))
    seconds = (time.perf_counter() - begin) / len(run.ctrl)
    if impl != "jax":
        return Result(qpos, first, seconds, "sizes as MuJoCo Warp's")
    sizes = data_x._impl  # MJX sizes its contact and constraint arrays once, for every candidate geom pair
    return Result(qpos, first, seconds, f"{sizes.ncon} contacts and {sizes.nefc} constraint rows in every step")


def warp_run(model: mujoco.MjModel, run: Run) -> Result:
    """The run through ``mujoco_warp.step`` (one world; the first step compiles the kernels or loads them from
    Warp's cache), timed again without reading qpos back after each step."""
    import mujoco_warp as mjw
    import warp as wp

    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = run.qpos, run.qvel
    mujoco.mj_forward(model, data)
    model_w = mjw.put_model(model)
    data_w = mjw.put_data(model, data)
    ctrl = [wp.array(row[None].astype(np.float32), device=data_w.ctrl.device) for row in run.ctrl]
    qpos = np.zeros((len(run.ctrl), model.nq))
    nacon = nefc = 0
    begin = time.perf_counter()
    for t in range(len(run.ctrl)):
        wp.copy(data_w.ctrl, ctrl[t])
        mjw.step(model_w, data_w)
        qpos[t] = data_w.qpos.numpy()[0]
        nacon, nefc = max(nacon, int(data_w.nacon.numpy()[0])), max(nefc, int(data_w.nefc.numpy()[0]))
        if t == 0:
            first = time.perf_counter() - begin
    sizes = (
        f"at most {nacon} contacts and {nefc} constraint rows in a step, of {data_w.naconmax} and {data_w.njmax} "
        "allocated (put_data's defaults)"
    )
    data_w = mjw.put_data(model, data)  # the same run again, timed without reading qpos back
    wp.synchronize()
    begin = time.perf_counter()
    for t in range(len(run.ctrl)):
        wp.copy(data_w.ctrl, ctrl[t])
        mjw.step(model_w, data_w)
    wp.synchronize()
    return Result(qpos, first, (time.perf_counter() - begin) / len(run.ctrl), sizes)


def gripper_points(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """Gripper point (m) of MagBot 0 for each row of ``qpos`` ``(steps, nq) -> (steps, 3)``."""
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "magbot0/gripper")
    points = np.zeros((len(qpos), 3))
    for t, row in enumerate(qpos):
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        points[t] = data.site_xpos[site]
    return points


def report_deviation(model: mujoco.MjModel, qpos: np.ndarray, reference: np.ndarray) -> bool:
    """Print the largest qpos and gripper-point deviation from mj_step and where; whether both are in tolerance."""
    if not np.isfinite(qpos).all():
        first = int(np.argmax(~np.isfinite(qpos).all(axis=1)))
        print(f"    NON-FINITE qpos from step {first + 1}: FAIL")
        return False
    deviation = np.abs(qpos - reference)
    step, coordinate = np.unravel_index(int(np.argmax(deviation)), deviation.shape)
    joint = int(np.searchsorted(model.jnt_qposadr, coordinate, side="right") - 1)
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
    gripper = np.linalg.norm(gripper_points(model, qpos) - gripper_points(model, reference), axis=1)
    per_100 = ", ".join(f"{deviation[t].max():.2e}" for t in range(99, len(qpos), 100))
    ok = deviation.max() <= QPOS_TOLERANCE and gripper.max() <= GRIPPER_TOLERANCE_M
    print(
        f"    max |qpos - mj_step qpos| = {deviation.max():.3e} (joint {name}, qpos[{coordinate}], step {step + 1}); "
        f"after every 100 steps: {per_100}"
    )
    print(f"    max gripper-point distance = {gripper.max():.3e} m (at step {int(np.argmax(gripper)) + 1})")
    print(f"    tolerance {QPOS_TOLERANCE:g} (m or rad) and {GRIPPER_TOLERANCE_M:g} m: {'PASS' if ok else 'FAIL'}")
    return ok


# ---------------------------------------------------------------------------------------------- main
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", choices=sorted(TASKS), default=["reach", "pick_place"])
    parser.add_argument(
        "--engines", nargs="+", choices=["mjx", "mjx-warp", "warp"], default=["mjx", "mjx-warp", "warp"]
    )
    parser.add_argument("--steps", type=int, default=200, help="physics steps of 1 ms in the trajectory check")
    parser.add_argument("--no-trajectory", action="store_true", help="only the compile checks")
    parser.add_argument("--float32", action="store_true", help="MJX in float32, JAX's default (and a GPU's)")
    args = parser.parse_args()
    print(f"mujoco {mujoco.__version__}, numpy {np.__version__}, {os.cpu_count()} CPUs")
    factories = {
        "mjx": lambda: mjx_engine("jax", not args.float32),
        "mjx-warp": lambda: mjx_engine("warp", not args.float32),
        "warp": warp_engine,
    }
    runners = {"mjx": mjx_run, "mjx-warp": lambda model, run: mjx_run(model, run, "warp"), "warp": warp_run}
    results = []
    for key in args.engines:
        engine = factories[key]()
        if isinstance(engine, str):
            print(f"\n== {key}: {engine}")
            continue
        for task_name in args.tasks:
            task = TASKS[task_name]
            spec = variant_spec(task, [])
            model = spec.compile()
            digest = hashlib.sha1(spec.to_xml().encode()).hexdigest()[:12]  # which version of the scene this was
            print(f"\n== {engine.name}, {task_name} scene (MJCF sha1 {digest}: nq {model.nq}, ngeom {model.ngeom})")
            changes = report_engine(engine, task)
            if changes is None or args.no_trajectory:
                continue
            model = variant_spec(task, changes).compile()
            run = planned_run(task, args.steps)
            reference = mj_step_run(model, run)
            try:
                result = runners[key](model, run)
            except Exception:  # noqa: BLE001  (a failure to step is a fact to report)
                print("  trajectory FAILED:\n" + traceback.format_exc(limit=3))
                results.append((key, task_name, False))
                continue
            print(f"  trajectory: {args.steps} steps of {model.opt.timestep * 1e3:g} ms, suite planner's controls")
            results.append((key, task_name, report_deviation(model, result.qpos, reference.qpos)))
            print(f"    mj_step: {reference.step_s * 1e6:.0f} us/step, {reference.sizes}")
            print(f"    {key}: first call (compiling) {result.first_s:.1f} s, then "
                  f"{result.step_s * 1e6:.0f} us/step ({result.step_s / reference.step_s:.0f}x mj_step, one world), "
                  f"{result.sizes}")  # fmt: skip
    if results:
        print("\nsummary: " + "; ".join(f"{e} {t} {'PASS' if ok else 'FAIL'}" for e, t, ok in results))


if __name__ == "__main__":
    main()
