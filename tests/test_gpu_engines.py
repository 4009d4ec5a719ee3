"""The GPU-engine variant of the scene (benchmarks/check_gpu_engines.py): its per-geom contact sensors count what
the scene's body and subtree sensors count, by mj_step, and MJX accepts it where mujoco-mjx is installed."""

import importlib.util
import sys
from pathlib import Path

import mujoco
import pytest

from magbot_rl.model.scene import (
    CubeConfig,
    MagBotConfig,
    SceneConfig,
    grasp_sensor,
    magbot_contact_sensor,
    mover_contact_sensor,
)
from magbot_rl.sim.simulation import Simulation
from magbot_rl.tasks import PickPlaceTask

_PATH = Path(__file__).parent.parent / "benchmarks" / "check_gpu_engines.py"
_SPEC = importlib.util.spec_from_file_location("check_gpu_engines", _PATH)
check = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = check  # dataclasses look their module up there
_SPEC.loader.exec_module(check)
BY_GEOM = check.CHANGES[0]


def test_geom_contact_sensors_count_what_the_body_sensors_count() -> None:
    up = (0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.010)  # approach axis up, fingers 10 mm apart: the pads press the cube
    sim = Simulation(SceneConfig(magbots=(MagBotConfig(up),), cubes=(CubeConfig((0.2, 0.2, 0.5)),)))
    sim.grip_cube()
    sim.step()  # the pads settle on the cube: grasp and MagBot contacts
    mover_z = sim.model.joint("mover0/z").qposadr[0]
    sim.data.qpos[mover_z] = -0.002  # mover 0 sunk into its tile: a mover contact
    mujoco.mj_forward(sim.model, sim.data)
    spec = check.build_spec(sim.scene)
    BY_GEOM.apply(spec)
    variant = spec.compile()
    data = mujoco.MjData(variant)
    data.qpos[:] = sim.data.qpos
    mujoco.mj_forward(variant, data)
    names = [mover_contact_sensor(0), magbot_contact_sensor(0), grasp_sensor(0, "left", 0), grasp_sensor(0, "right", 0)]
    for name in names:
        expected = sim.data.sensor(name).data[0]  # MuJoCo's own body/subtree matching, the reference
        parts = [
            variant.sensor(i).name for i in range(variant.nsensor) if variant.sensor(i).name.startswith(name + "|")
        ]
        assert parts, f"no per-geom sensors for {name}"
        assert sum(data.sensor(part).data[0] for part in parts) == expected > 0, name
    kinds = {(int(variant.sensor_objtype[i]), int(variant.sensor_reftype[i])) for i in range(variant.nsensor)}
    geom, anything = int(mujoco.mjtObj.mjOBJ_GEOM), int(mujoco.mjtObj.mjOBJ_UNKNOWN)
    assert kinds <= {(geom, geom), (geom, anything)}


def test_mjx_accepts_the_variant_and_rejects_body_sensors() -> None:
    pytest.importorskip("mujoco.mjx", reason="mujoco-mjx is not installed (pip install -e '.[mjx]')")
    pytest.importorskip("jax", reason="jax is not installed (pip install -e '.[mjx]')")
    engine = check.mjx_engine("jax")
    original = check.variant_spec(PickPlaceTask, [])
    assert "Contact sensor with body matching semantics" in check.engine_error(engine, original)
    assert check.engine_error(engine, check.variant_spec(PickPlaceTask, [BY_GEOM])) is None
