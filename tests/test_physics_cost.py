"""The cuts that make a physics step cheaper (issue 13) drop only work that can never matter: the MagBot's legs never
come near the tiles, every other pair that collided still collides, and the cube's one collision box is the two
halves it replaced."""

import itertools

import mujoco
import numpy as np
import pytest

from magbot_rl import sample_reachable_poses
from magbot_rl.model.constants import CUBE_HALF_M
from magbot_rl.model.layout import TileLayout
from magbot_rl.model.scene import (
    TILE_BLOCK_PREFIX,
    CubeConfig,
    MagBotConfig,
    PedestalConfig,
    SceneConfig,
    build_model,
)
from magbot_rl.sim.simulation import Simulation

LEGS = ("platform", "link1", "link2", "link3", "base1", "base2", "base3")  # the parts that no longer meet the tiles
CLEARANCE_M = 0.002  # least gap between a leg and a tile that the tests accept (the geometry gives 4 mm or more)


def _role(model: mujoco.MjModel, geom: int) -> str:
    prefix, _, part = model.geom(geom).name.partition("/")
    if prefix.startswith("tile"):
        return "tile"
    if prefix.startswith("mover"):
        return "mover"
    if prefix.startswith("magbot"):
        return "leg" if part in LEGS else "pad" if part.startswith("pad") else "gripper"
    return "object"


def _collidable(model: mujoco.MjModel) -> list[int]:
    return [g for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g]]


def _leg_tile_distance(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Least distance (m) between any MagBot leg geom and any tile, up to 0.05 m."""
    geoms = _collidable(model)
    legs = [g for g in geoms if _role(model, g) == "leg"]
    tiles = [g for g in geoms if _role(model, g) == "tile"]
    return min(mujoco.mj_geomDistance(model, data, a, b, 0.05, None) for a in legs for b in tiles)


@pytest.mark.parametrize("single_track", [False, True], ids=["default", "single_track"])
def test_the_legs_stay_clear_of_the_tiles_over_random_reachable_poses(single_track):
    """Static poses over the whole workspace, pointing down included, the chain closed: distances measured by
    MuJoCo's own geometry on the model, whatever the contact bits say."""
    layout = SceneConfig().layout
    poses = sample_reachable_poses(np.random.default_rng(1), 40, layout, single_track=single_track)
    sim = Simulation(SceneConfig(layout, magbots=(MagBotConfig(tuple(poses[0]), single_track),)))
    for pose in poses:
        sim.reset(magbot_poses=pose[None])
        mujoco.mj_forward(sim.model, sim.data)
        equality = sim.data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        assert np.abs(sim.data.efc_pos[equality]).max() < 1e-5  # the chain is closed at this pose
        assert _leg_tile_distance(sim.model, sim.data) > CLEARANCE_M, pose


def test_the_legs_stay_clear_of_the_tiles_while_the_magbot_moves_fast():
    """Random targets 0.4 s apart at the motion limits: the movers tilt under the MagBot's inertia, and the legs
    still keep their distance, checked every 5 ms by replaying each period's controls."""
    sim = Simulation(SceneConfig(), seed=0)
    targets = sample_reachable_poses(np.random.default_rng(2), 12, sim.scene.layout, gamma_range_rad=(-0.5, 0.5))
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.zeros(mujoco.mj_stateSize(sim.model, spec))
    replay = mujoco.MjData(sim.model)
    least = np.inf
    for target in targets:
        sim.magbots[0].command_gripper(target)
        for _ in range(10):
            mujoco.mj_getState(sim.model, sim.data, state, spec)
            sim.step()
            mujoco.mj_setState(sim.model, replay, state, spec)
            for step, ctrl in enumerate(sim.last_controls()):
                replay.ctrl[:] = ctrl
                mujoco.mj_step(sim.model, replay)
                if step % 5 == 4:
                    least = min(least, _leg_tile_distance(sim.model, replay))
    assert least > CLEARANCE_M, f"{least * 1e3:.2f} mm"
    assert sim.warnings() == {}


# Which roles must collide with which (a MagBot's own parts and movers are excluded by body pairs, apart from this).
MUST_COLLIDE = {
    ("tile", "mover"), ("tile", "gripper"), ("tile", "pad"), ("tile", "object"),
    ("mover", "mover"), ("mover", "leg"), ("mover", "gripper"), ("mover", "pad"), ("mover", "object"),
    ("leg", "leg"), ("leg", "gripper"), ("leg", "pad"), ("leg", "object"),
    ("gripper", "gripper"), ("gripper", "pad"), ("gripper", "object"),
    ("pad", "pad"), ("pad", "object"), ("object", "object"),
}  # fmt: skip


def test_every_pair_but_legs_and_tiles_can_collide():
    scene = SceneConfig(
        layout=TileLayout.grid(8, 3),
        magbots=(MagBotConfig(), MagBotConfig((1.44, 0.36, 0.38, 0.0, 0.0, 0.0, 0.010))),
        free_movers=((0.96, 0.6, 0.0),),
        cubes=(CubeConfig((0.2, 0.6, 0.2)),),
        pedestals=(PedestalConfig((0.8, 0.6)),),
    )
    model = build_model(scene)
    seen = set()
    for a, b in itertools.combinations(_collidable(model), 2):
        roles = tuple(sorted((_role(model, a), _role(model, b))))
        collide = bool(
            model.geom_contype[a] & model.geom_conaffinity[b] or model.geom_contype[b] & model.geom_conaffinity[a]
        )
        expected = roles in {tuple(sorted(pair)) for pair in MUST_COLLIDE}
        assert collide == expected, (model.geom(a).name, model.geom(b).name)
        seen.add(roles)
    assert ("leg", "tile") in seen  # the one pair left out was there to leave out


def test_the_cube_collides_as_one_box_with_the_halves_mass_and_inertia():
    mass_kg = 0.05
    model = build_model(SceneConfig(cubes=(CubeConfig((0.2, 0.2, 0.2), mass_kg=mass_kg),)))
    body = model.body("cube0/cube").id
    geoms = range(model.body_geomadr[body], model.body_geomadr[body] + model.body_geomnum[body])
    colliding = [g for g in geoms if model.geom_contype[g] or model.geom_conaffinity[g]]
    assert [model.geom(g).name for g in colliding] == ["cube0/box"]
    box = colliding[0]
    np.testing.assert_allclose(model.geom_size[box], [CUBE_HALF_M] * 3)
    # The visual halves together fill exactly the box.
    halves = [model.geom(f"cube0/{half}").id for half in ("white_half", "red_half")]
    low = np.min([model.geom_pos[g] - model.geom_size[g] for g in halves], axis=0)
    high = np.max([model.geom_pos[g] + model.geom_size[g] for g in halves], axis=0)
    np.testing.assert_allclose(low, model.geom_pos[box] - model.geom_size[box], atol=1e-12)
    np.testing.assert_allclose(high, model.geom_pos[box] + model.geom_size[box], atol=1e-12)
    # A uniform cube of side s: mass m, inertia m s^2 / 6 about every axis through its centre.
    assert model.body_mass[body] == pytest.approx(mass_kg)
    np.testing.assert_allclose(model.body_inertia[body], mass_kg * (2 * CUBE_HALF_M) ** 2 / 6, rtol=1e-9)
    np.testing.assert_allclose(model.body_ipos[body], 0.0, atol=1e-12)


def test_islands_are_skipped_only_with_a_single_agent():
    island = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    assert build_model(SceneConfig()).opt.disableflags & island
    assert build_model(SceneConfig(magbots=(), free_movers=((0.2, 0.2, 0.0),))).opt.disableflags & island
    two = SceneConfig(magbots=(), free_movers=((0.2, 0.2, 0.0), (0.6, 0.4, 0.0)))
    assert not build_model(two).opt.disableflags & island


@pytest.mark.parametrize(
    "layout",
    [
        TileLayout.grid(),
        TileLayout.grid(5, 4, holes=((1, 1), (3, 0), (3, 3))),
        TileLayout(((True, False), (True, True))),
    ],
    ids=["4x3", "5x4_with_holes", "L"],
)
def test_the_tiles_collide_as_blocks_that_cover_exactly_the_tiles(layout):
    """The collision boxes of the tile blocks cover a point of the plane where a tile lies under it and nowhere
    else (checked at random points 1 mm or more from any tile edge), at the tiles' top face z = 0 and their 5 cm
    depth, with the tiles' contact bits; the tiles' own boxes are drawn only."""
    model = build_model(SceneConfig(layout=layout, magbots=()))
    blocks = [g for g in range(model.ngeom) if model.geom(g).name.startswith(TILE_BLOCK_PREFIX)]
    assert len(blocks) == len(layout.rectangles) <= layout.mask.sum()
    for g in range(model.ngeom):
        if model.geom(g).name.endswith("/surface"):
            assert model.geom_contype[g] == model.geom_conaffinity[g] == 0
    surfaces = {
        (i, j): model.geom(f"tile{i}_{j}/surface").id for i, j in zip(*np.nonzero(layout.mask))
    }  # their outer faces: each block's must be those of the tiles it covers
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # where every geom is in the world (a tile's box is placed by its frame)
    for g, (i0, j0, i1, j1) in zip(blocks, layout.rectangles):
        assert (model.geom_contype[g], model.geom_conaffinity[g]) == (1, 30)  # tiles: 1; movers, MagBot, pads, objects
        np.testing.assert_allclose(data.geom_xpos[g][2] + model.geom_size[g][2], 0.0, atol=1e-12)
        np.testing.assert_allclose(model.geom_size[g][2], 0.025)
        covered = [surfaces[i, j] for i in range(i0, i1) for j in range(j0, j1)]
        low = np.min([data.geom_xpos[t][:2] - model.geom_size[t][:2] for t in covered], axis=0)
        high = np.max([data.geom_xpos[t][:2] + model.geom_size[t][:2] for t in covered], axis=0)
        np.testing.assert_allclose(data.geom_xpos[g][:2] - model.geom_size[g][:2], low, atol=1e-12)
        np.testing.assert_allclose(data.geom_xpos[g][:2] + model.geom_size[g][:2], high, atol=1e-12)
    pitch = layout.tile_size_m
    points = np.random.default_rng(0).uniform(-0.05, 1.0, (4000, 2)) * np.array(layout.size_m) * 1.1
    offset = np.abs((points / pitch + 0.5) % 1.0 - 0.5) * pitch  # distance to the nearest grid line
    points = points[(offset > 0.001).all(axis=1)]
    for x, y in points:
        centre, size = data.geom_xpos[blocks, :2], model.geom_size[blocks, :2]
        inside = (np.abs(np.array([x, y]) - centre) <= size).all(axis=1)
        i, j = int(np.floor(x / pitch)), int(np.floor(y / pitch))
        on_tile = 0 <= i < layout.mask.shape[0] and 0 <= j < layout.mask.shape[1] and bool(layout.mask[i, j])
        assert sum(inside) == int(on_tile), (x, y)


def test_the_tiles_are_geoms_of_one_body():
    """MuJoCo computes every body's pose, inertia and velocity in every step: the tiles, which never move, are
    geoms of one body without joints, not a body each."""
    model = build_model(SceneConfig())
    tile_bodies = {int(model.geom_bodyid[g]) for g in range(model.ngeom) if model.geom(g).name.startswith("tile")}
    assert len(tile_bodies) == 1 and model.body_jntnum[tile_bodies.pop()] == 0
    # Counted by hand for the default scene: the world, the tiles, 3 movers and the MagBot's 16 parts (platform,
    # 3 links, 3 bases, 3 gears, the gripper's two axes, 2 fingers, 2 pads).
    assert model.nbody == 1 + 1 + 3 + 16
