"""Kinematics against values worked out from the SPEC and the paper (IK and FK, both modes), the IK/FK round trip,
the workspace check and bad input."""

import dataclasses

import numpy as np
import pytest

from magbot_rl import GEOMETRY, Limit, TileLayout, check_workspace, forward_kinematics, inverse_kinematics
from magbot_rl.model.kinematics import describe_limits, lowest_pad_height, sample_reachable_poses

G = GEOMETRY
# SPEC §3 as published (m; s in rad per rad; s3 in rad per m of opening from the paper's -182.4376 deg/mm): the
# worked values below come from these and the paper's equations, not from the code under test.
N, Z_M = 0.193, 0.001
Z_B12, Z_T12, X_B12, X_T12, K12 = 0.05811, 0.0484, 0.030, 0.066, 0.182
Z_B3, Z_T3, Y_B3, Y_T3, K3 = 0.06801, 0.0385, 0.032, 0.064, 0.11386
S12 = 0.9969
S3 = np.radians(-182.4376) * 1000


@pytest.mark.parametrize("single_track", [False, True])
def test_round_trip_on_10000_random_valid_poses(single_track):
    rng = np.random.default_rng(7)
    poses = sample_reachable_poses(rng, 10_000, single_track=single_track)
    movers = inverse_kinematics(poses, single_track=single_track)
    assert movers.shape == (10_000, 3, 3)
    back, mode = forward_kinematics(movers)
    np.testing.assert_allclose(back, poses, atol=1e-9, rtol=0)
    assert (mode == single_track).all()


def test_round_trip_keeps_multi_turn_yaws():
    pose = np.array([0.5, 0.4, 0.38, -0.3, 7.0, 13.0, 0.012])  # beta and gamma beyond one turn
    movers = inverse_kinematics(pose)
    assert movers[2, 2] < -2 * np.pi  # mover 3 turned several times, not wrapped
    back, _ = forward_kinematics(movers, gamma_ref=13.0)
    np.testing.assert_allclose(back, pose, atol=1e-9)


def test_batch_with_mixed_modes_broadcasts():
    rng = np.random.default_rng(1)
    poses = sample_reachable_poses(rng, 6).reshape(2, 3, 7)
    modes = np.array([[False, True, False], [True, True, False]])
    movers = inverse_kinematics(poses, single_track=modes)
    back, mode = forward_kinematics(movers)
    np.testing.assert_allclose(back, poses, atol=1e-9)
    np.testing.assert_array_equal(mode, modes)


def test_constants_are_the_spec_values():
    """The code's constants are the published ones that the worked values below are computed from."""
    spec = dict(n=N, z_b12=Z_B12, z_t12=Z_T12, x_b12=X_B12, x_t12=X_T12, k12=K12, z_b3=Z_B3, z_t3=Z_T3, y_b3=Y_B3,
                y_t3=Y_T3, k3=K3, s1=S12, s2=S12)  # fmt: skip
    assert {name: getattr(G, name) for name in spec} == spec
    assert G.s3_rad_per_m == pytest.approx(S3, rel=1e-12)
    assert S3 == pytest.approx(-3184.19, rel=1e-4)  # SPEC §3 quotes it rounded
    # z range at alpha = 0, z_m = 1 mm: 0.36173 .. 0.41437 m (SPEC §2 and the paper's accuracy table).
    assert G.z_p_min + Z_M + N == pytest.approx(0.36173, abs=5e-6)
    assert G.z_p_max + Z_M + N == pytest.approx(0.41437, abs=5e-6)


# Worked values: gripper poses and the mover commands (x, y, gamma) of movers 1..3 that SPEC §4 gives for them,
# worked out here from the published constants. Both linkages pivot the same height below the alpha axis,
# z_b12 + z_t12 = z_b3 + z_t3 = 0.10651 m, so both rise z_p - 0.10651.
# - Lowest height, at the paper's payload pose (SPEC §4 check: z = 0.36173 m at alpha = 0, so z_p = 0.36173 - n
#   - z_m = 0.16773 m, rise 0.06122): k12 leans sqrt(0.182^2 - 0.06122^2) = 0.171395, d12 / 2 = 0.171395 + 0.096
#   = 0.267395; k3 leans sqrt(0.11386^2 - 0.06122^2) = 0.096 = y_b3 + y_t3 (this is what fixes z_p_min), so
#   d3 = 0.096 - 0.096 = 0 in single-track mode (mover 3 right below the platform) and 0.096 + 0.096 = 0.192 in
#   default mode.
# - Top height (z = 0.41437 m, z_p = 0.22037, rise 0.11386 = k3): linkage k3 vertical, d3 = 0.096 in both modes
#   (they meet there); k12 leans sqrt(0.182^2 - 0.11386^2) = 0.141986, d12 / 2 = 0.237986. A 10 mm opening
#   turns mover 3 by s3 * 0.010 = -1824.376 deg.
# - Gripper sideways (alpha = -pi/2: |sin(alpha)| = 1, cos(alpha) = 0) at z_p = 0.17651: rise 0.07 = 0.182 * 5/13,
#   so k12 leans 0.182 * 12/13 = 0.168 exactly and d12 / 2 = 0.168 + 0.096 = 0.264; k3 leans
#   sqrt(0.11386^2 - 0.07^2) = 0.0898003, d3 = 0.1858003 (default) or 0.0061997 (single-track). The platform
#   point is n = 0.193 m behind the gripper: (x + n sin(gamma), y - n cos(gamma)).
HALF12_LOW = np.sqrt(K12**2 - (0.16773 - Z_B12 - Z_T12) ** 2) + X_B12 + X_T12
HALF12_TOP = np.sqrt(K12**2 - (0.22037 - Z_B12 - Z_T12) ** 2) + X_B12 + X_T12
LEAN3_SIDEWAYS = np.sqrt(K3**2 - 0.07**2)
TOP_Z = 0.41437  # where the modes meet: the side mover 3 is on says nothing there
HALF_PI = np.pi / 2
WORKED = [
    pytest.param(
        (0.48, 0.36, 0.36173, 0.0, 0.0, 0.0, 0.0), True,
        [[0.48 - HALF12_LOW, 0.36, 0.0], [0.48 + HALF12_LOW, 0.36, 0.0], [0.48, 0.36, 0.0]],
        1e-5, id="lowest-single-track-d3-0",
    ),
    pytest.param(
        (0.48, 0.36, 0.36173, 0.0, 0.0, 0.0, 0.0), False,
        [[0.48 - HALF12_LOW, 0.36, 0.0], [0.48 + HALF12_LOW, 0.36, 0.0], [0.48, 0.36 - 0.192, 0.0]],
        1e-5, id="lowest-default-d3-0.192",
    ),
    pytest.param(
        (0.48, 0.36, TOP_Z, 0.0, 0.0, 0.0, 0.010), False,
        [[0.48 - HALF12_TOP, 0.36, 0.0], [0.48 + HALF12_TOP, 0.36, 0.0], [0.48, 0.36 - 0.096, np.radians(-1824.376)]],
        1e-5, id="top-default-opened-10mm",
    ),
    pytest.param(
        (0.48, 0.36, TOP_Z, 0.0, 0.0, 0.0, 0.010), True,
        [[0.48 - HALF12_TOP, 0.36, 0.0], [0.48 + HALF12_TOP, 0.36, 0.0], [0.48, 0.36 - 0.096, np.radians(-1824.376)]],
        1e-5, id="top-single-track-opened-10mm",
    ),
    # Platform at (0.48, 0.55 - 0.193) = (0.48, 0.357); gamma = 0: movers 1 and 2 along x, mover 3 along -y;
    # yaws -s (alpha + beta), s (alpha - beta), s3 f + alpha.
    pytest.param(
        (0.48, 0.55, 0.17751, -HALF_PI, 0.0, 0.0, 0.010), False,
        [[0.48 - 0.264, 0.357, S12 * HALF_PI], [0.48 + 0.264, 0.357, -S12 * HALF_PI],
         [0.48, 0.357 - (0.096 + LEAN3_SIDEWAYS), S3 * 0.010 - HALF_PI]],
        1e-9, id="sideways-gamma-0-default",
    ),
    # Platform at (0.30 + 0.193, 0.36) = (0.493, 0.36); gamma = 90 deg: movers 1 and 2 along y, mover 3 along +x;
    # every yaw gets + gamma, mover 3's also + alpha: s3 f - pi/2 + pi/2.
    pytest.param(
        (0.30, 0.36, 0.17751, -HALF_PI, 0.3, HALF_PI, 0.004), True,
        [[0.493, 0.36 - 0.264, -S12 * (0.3 - HALF_PI) + HALF_PI],
         [0.493, 0.36 + 0.264, -S12 * (HALF_PI + 0.3) + HALF_PI],
         [0.493 + (0.096 - LEAN3_SIDEWAYS), 0.36, S3 * 0.004]],
        1e-9, id="sideways-gamma-90-beta-0.3-single-track",
    ),
]  # fmt: skip


@pytest.mark.parametrize(("pose", "single_track", "movers", "ik_atol"), WORKED)
def test_inverse_kinematics_gives_the_worked_mover_commands(pose, single_track, movers, ik_atol):
    # ik_atol 1e-5 where the SPEC's heights are rounded to 10 um (the IK clips them into [z_p_min, z_p_max]).
    movers_ik = inverse_kinematics(np.array(pose), single_track=single_track)
    np.testing.assert_allclose(movers_ik, movers, atol=ik_atol, rtol=0)


@pytest.mark.parametrize(("pose", "single_track", "movers", "ik_atol"), WORKED)
def test_forward_kinematics_gives_the_worked_gripper_pose(pose, single_track, movers, ik_atol):
    back, mode = forward_kinematics(np.array(movers))
    np.testing.assert_allclose(back, pose, atol=1e-9, rtol=0)  # movers placed by hand: no rounded height to clip
    if pose[2] != TOP_Z:
        assert bool(mode) == single_track


def test_nan_and_inf_input_name_the_entries():
    poses = np.zeros((3, 7)) + [0.48, 0.36, 0.38, 0, 0, 0, 0]
    poses[1, 3] = np.nan
    poses[2, 6] = np.inf
    with pytest.raises(ValueError, match=r"pose\[1\]\.alpha.*pose\[2\]\.finger_opening"):
        inverse_kinematics(poses)
    movers = inverse_kinematics(poses[:1])
    movers[0, 2, 2] = -np.inf
    with pytest.raises(ValueError, match=r"movers\[0, 2\]\.gamma"):
        forward_kinematics(movers)
    with pytest.raises(ValueError, match="non-finite"):
        check_workspace(poses)


def test_unreachable_and_malformed_input_errors():
    with pytest.raises(ValueError, match=r"unreachable pose.*platform height.*allowed \[0\.16773, 0\.22037\]"):
        inverse_kinematics([0.48, 0.36, 0.50, 0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 7\)"):
        inverse_kinematics(np.zeros(6))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3, 3\)"):
        forward_kinematics(np.zeros((3, 2)))
    movers = inverse_kinematics([0.48, 0.36, 0.38, 0, 0, 0, 0])
    movers[1, 0] += 0.2  # movers 1 and 2 pulled further apart than the linkage reaches
    with pytest.raises(ValueError, match="mover 1-2 distance"):
        forward_kinematics(movers)


@pytest.mark.parametrize(
    ("pose", "single_track", "expected"),
    [
        ((0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.01), False, Limit.NONE),
        ((0.48, 0.36, 0.45, 0.0, 0.0, 0.0, 0.01), False, Limit.PLATFORM_HEIGHT),
        ((0.48, 0.36, 0.38, 0.1, 0.0, 0.0, 0.01), False, Limit.ALPHA),
        ((0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.02), False, Limit.FINGER_OPENING),
        ((0.48, 0.60, 0.005, -np.pi, 0.0, 0.0, 0.01), False, Limit.GRIPPER_TOO_LOW),
        ((0.10, 0.36, 0.38, 0.0, 0.0, 0.0, 0.01), False, Limit.OFF_TILES),
        ((0.48, 0.20, 0.38, 0.0, 0.0, 0.0, 0.01), False, Limit.OFF_TILES),  # mover 3 below y = 0
        ((0.48, 0.20, 0.38, 0.0, 0.0, 0.0, 0.01), True, Limit.NONE),  # single-track keeps mover 3 close
    ],
)
def test_workspace_check_names_the_broken_limit(pose, single_track, expected):
    flags = check_workspace(np.array(pose), single_track, TileLayout.grid(4, 3))
    assert int(flags) == expected
    assert describe_limits(flags) == [limit.name for limit in Limit if limit and expected & limit]


def test_workspace_detects_movers_over_a_hole_and_overlapping_movers():
    pose = np.array([0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.01])  # mover 1 over tile (0, 1), x in [0, 0.24)
    assert check_workspace(pose, False, TileLayout.grid(4, 3, holes=((0, 1),))) == Limit.OFF_TILES
    assert check_workspace(pose, False, TileLayout.grid(4, 3, holes=((3, 0),))) == Limit.NONE
    small = np.array(pose)
    flags = check_workspace(small, False, None, mover_size_m=0.5)  # footprints larger than the mover spacing
    assert flags & Limit.MOVER_OVERLAP


def test_lowest_pad_height_matches_the_pad_boxes_of_the_model():
    """The workspace's pad model against the MJCF: the lowest corner of the two pad geoms, as MuJoCo places them."""
    from magbot_rl.sim.simulation import Simulation

    sim = Simulation()
    for pose in ([0.48, 0.36, 0.03, -2.6, 0.9, 0.3, 0.010], [0.48, 0.60, 0.25, -1.2, -2.0, 0.0, 0.004]):
        sim.reset(magbot_poses=np.array([pose]))
        model, data = sim.model, sim.data
        lowest = np.inf
        for side in ("left", "right"):
            geom = model.geom(f"magbot0/pad_{side}").id
            corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * model.geom_size[geom]
            world = data.geom_xpos[geom] + corners @ data.geom_xmat[geom].reshape(3, 3).T
            lowest = min(lowest, world[:, 2].min())
        np.testing.assert_allclose(lowest_pad_height(np.array(pose)), lowest, atol=2e-5)


def test_the_sampler_refuses_a_layout_that_cannot_hold_a_magbot_and_gives_empty_batches():
    rng = np.random.default_rng(0)
    # Movers 1 and 2 stand at least d12(z_p_max) = 2 (x_b12 + x_t12 + sqrt(K12^2 - (z_p_max - z_b12 - z_t12)^2))
    # = 0.476 m apart, worked from the SPEC numbers: one tile (or 2 x 2) has no room for both 0.155 m movers.
    z_p_max = Z_B3 + Z_T3 + K3
    d12_min = 2 * (X_B12 + X_T12 + np.sqrt(K12**2 - (z_p_max - Z_B12 - Z_T12) ** 2))
    assert d12_min == pytest.approx(0.476, abs=1e-3)
    for layout in (TileLayout.grid(1, 1), TileLayout.grid(2, 2)):
        with pytest.raises(ValueError, match=rf"cannot hold a MagBot.*at least {d12_min:.3f} m"):
            sample_reachable_poses(rng, 1, layout)
    # One row of four tiles is long enough, but mover 3 stands beside the row in default mode: found by sampling.
    with pytest.raises(ValueError, match="none of the .* poses drawn passes the workspace check"):
        sample_reachable_poses(rng, 1, TileLayout.grid(4, 1), False)
    single = sample_reachable_poses(rng, 1, TileLayout.grid(4, 1), True)  # single-track fits: mover 3 in line
    assert check_workspace(single, True, TileLayout.grid(4, 1)) == 0
    assert sample_reachable_poses(rng, 0, TileLayout.grid(1, 1)).shape == (0, 7)
    for count in (-1, 2.5, True):
        with pytest.raises(ValueError, match="count must be an integer >= 0"):
            sample_reachable_poses(rng, count)
    with pytest.raises(ValueError, match="gamma_range_rad must be a finite"):
        sample_reachable_poses(rng, 1, gamma_range_rad=(0.0, np.nan))


POSE = np.array([0.48, 0.36, 0.38, 0.0, 0.0, 0.0, 0.01])


def _fk(**parameters):
    return forward_kinematics(inverse_kinematics(POSE), **parameters)


def _sample(**parameters):
    return sample_reachable_poses(np.random.default_rng(0), 1, **parameters)


BAD_PARAMETERS = {  # id: (call, what the error must say)
    "z_m_nan": (lambda: inverse_kinematics(POSE, z_m=np.nan), "z_m must be a finite"),
    "z_m_negative": (lambda: inverse_kinematics(POSE, z_m=-0.001), "z_m must be a finite"),
    "gamma_ref_nan": (lambda: _fk(gamma_ref=np.nan), "gamma_ref must be finite"),
    "gamma_ref_inf_entry": (lambda: _fk(gamma_ref=[0.0, np.inf]), "gamma_ref must be finite"),
    "fk_z_m_inf": (lambda: _fk(z_m=np.inf), "z_m must be a finite"),
    "single_track_string": (lambda: inverse_kinematics(POSE, single_track="no"), r"must be a bool .*np\.bool_"),
    "single_track_int": (lambda: check_workspace(POSE, 1), "single_track must be a bool"),
    "single_track_floats": (lambda: check_workspace(POSE, np.array([0.0])), "single_track must be a bool"),
    "mover_size_nan": (lambda: check_workspace(POSE, mover_size_m=np.nan), "mover_size_m must be a finite"),
    "mover_size_zero": (lambda: check_workspace(POSE, mover_size_m=0.0), "mover_size_m must be a finite"),
    "geometry_nan": (lambda: inverse_kinematics(POSE, geometry=dataclasses.replace(G, k3=np.nan)), "k3 = nan is not"),
    "geometry_negative": (lambda: check_workspace(POSE, geometry=dataclasses.replace(G, n=-0.1)), "n = -0.1 must be"),
    "sampler_z_m_nan": (lambda: _sample(z_m=np.nan), "z_m must be a finite"),
    "sampler_single_track_string": (lambda: _sample(single_track="no"), "single_track must be a bool"),
}


@pytest.mark.parametrize(("call", "match"), list(BAD_PARAMETERS.values()), ids=list(BAD_PARAMETERS))
def test_bad_parameters_raise_instead_of_giving_nan(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_bool_modes_of_every_kind_are_accepted():
    movers = inverse_kinematics(POSE, single_track=True)
    np.testing.assert_array_equal(inverse_kinematics(POSE, single_track=np.bool_(True)), movers)
    batch = inverse_kinematics(np.stack([POSE, POSE]), single_track=[True, False])  # a list of bools
    np.testing.assert_array_equal(batch[0], movers)
    np.testing.assert_array_equal(batch[1], inverse_kinematics(POSE, single_track=False))
    assert forward_kinematics(movers, gamma_ref=np.float32(0.1))[1]  # any real finite heading
