"""Shared scenes and helpers for the simulation tests."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless offscreen rendering (Mesa EGL), chosen before mujoco loads

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from magbot_rl.model.layout import TileLayout
from magbot_rl.model.scene import CubeConfig, MagBotConfig, PedestalConfig, SceneConfig

# Accuracy the simulation must reach 2 s after a command: 1 mm (3-D distance), 0.5 deg, 0.5 mm of finger opening.
POSITION_TOL_M = 1e-3
ANGLE_TOL_RAD = np.radians(0.5)
FINGER_TOL_M = 0.5e-3

# A cube on a slim pedestal, gripped sideways (alpha = -90 deg) so that it can be lifted 5 cm.
CUBE_XYZ = (0.40, 0.55, 0.168)


def assert_pose_close(measured: np.ndarray, expected: np.ndarray) -> None:
    """Gripper pose within the tracking tolerances, with a readable message."""
    error = measured - expected
    position, angles, finger = np.linalg.norm(error[:3]), np.abs(error[3:6]).max(), abs(error[6])
    assert position <= POSITION_TOL_M and angles <= ANGLE_TOL_RAD and finger <= FINGER_TOL_M, (
        f"pose error {error.round(5).tolist()} (position {position * 1e3:.3f} mm, angle "
        f"{np.degrees(angles):.3f} deg, finger {finger * 1e3:.3f} mm) for target {expected.round(4).tolist()}"
    )


def grasp_scene(cube_mass_kg: float = 0.004) -> SceneConfig:
    """MagBot 5 cm behind the cube with its fingers open, on a 5 x 4 layout (room to carry it 0.3 m in x)."""
    x, y, z = CUBE_XYZ
    start = (x, y - 0.05, z + 0.001, -np.pi / 2, 0.0, 0.0, 0.017)
    return SceneConfig(
        layout=TileLayout.grid(5, 4),
        magbots=(MagBotConfig(start),),
        cubes=(CubeConfig((x, y, z), mass_kg=cube_mass_kg),),
        pedestals=(PedestalConfig((x, y), (0.012, 0.012), z - 0.008),),
    )


SCENES = {
    "default": SceneConfig(),
    "holes_and_free_movers": SceneConfig(
        layout=TileLayout.grid(5, 4, holes=((0, 3), (4, 0))),
        magbots=(MagBotConfig((0.6, 0.45, 0.37, -0.2, 0.3, 0.2, 0.005)),),
        free_movers=((0.12, 0.36, 0.0), (1.08, 0.6, 0.5)),
    ),
    "two_magbots": SceneConfig(
        layout=TileLayout.grid(6, 3),
        magbots=(MagBotConfig((0.36, 0.36, 0.38, 0, 0, 0, 0)), MagBotConfig((1.08, 0.36, 0.38, 0, 0, 0, 0.01), True)),
    ),
    "cube_and_pedestals": grasp_scene(),
    "single_track_start": SceneConfig(magbots=(MagBotConfig((0.48, 0.36, 0.37, 0.0, 0.0, 0.0, 0.008), True),)),
}


@pytest.fixture(params=list(SCENES), ids=list(SCENES))
def scene(request) -> SceneConfig:
    return SCENES[request.param]


def _drop_options_probe(parallel):
    """``parallel`` with its reset ignoring the probe of PettingZoo's API tests, ``reset(seed=0, options={"options":
    1})``, which only checks that reset takes options: the envs refuse reset options their task does not have
    (tested on their own), so that one made-up key is dropped; every other call goes through unchanged."""
    reset = parallel.reset

    def probed_reset(seed=None, options=None):
        return reset(seed=seed, options=None if options == {"options": 1} else options)

    parallel.reset = probed_reset
    return parallel


@pytest.fixture
def without_options_probe():
    """:func:`_drop_options_probe`, for the PettingZoo envs' API tests."""
    return _drop_options_probe
