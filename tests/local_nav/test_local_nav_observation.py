"""giant_local_nav.observation: running target, polar geometry, scan resampling, graphs.

References are hand-computed values or straightforward loop implementations of the
documented rules, never the vectorised code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from giant_common.robot import shared_params
from giant_local_nav.observation import (
    ObservationConfig,
    PathProgress,
    ScanHistory,
    ScanResampler,
    action_to_command,
    build_observation,
    disc_neighbours,
    goal_features,
    input_names,
    neighbour_graph,
    padded_paths,
    path_features,
    running_target,
    running_targets,
    runtime_pad,
    to_local_polar,
    velocity_features,
    world_to_robot,
)
from giant_local_nav.params import local_nav_params

CFG = ObservationConfig.default()


def test_config_comes_from_the_yaml_files() -> None:
    sp, lp = shared_params(), local_nav_params()
    assert (CFG.beams, CFG.range_max, CFG.frames) == (sp.lidar.beams, sp.lidar.range_max,
                                                      sp.lidar.frames)
    assert CFG.horizon == sp.episode.path_horizon
    assert (CFG.v_max, CFG.w_max) == (sp.robot.v_max, sp.robot.w_max)
    assert CFG.max_neighbours == lp.max_neighbours
    assert CFG.goal_distance_clip == lp.goal_distance_clip


# --------------------------------------------------------------------------- running target

def _line(n: int, spacing: float = 1.0) -> np.ndarray:
    return np.column_stack([np.arange(n) * spacing, np.zeros(n)])


@pytest.mark.parametrize(("pos", "horizon", "expected"), [
    ((2.2, 0.3), 5, 7),      # nearest 2 -> 2 + 5
    ((0.0, -1.0), 5, 5),     # nearest 0
    ((6.9, 0.0), 5, 9),      # nearest 7 -> 12 clamped to the last index 9
    ((3.5, 0.0), 5, 8),      # tie between 3 and 4: the earlier one
    ((20.0, 5.0), 5, 9),     # beyond the end
    ((4.1, 0.0), 0, 4),      # H = 0: the nearest point itself
])
def test_running_target_index_and_clamping(pos, horizon, expected) -> None:
    path = _line(10)
    t = running_target(path, np.array([*pos, 0.3]), horizon)
    assert t.index.tolist() == [expected]
    np.testing.assert_allclose(t.point[0], path[expected])


def test_running_target_batch_ignores_padding_and_matches_a_loop() -> None:
    rng = np.random.default_rng(4)
    b, p = 12, 30
    lengths = rng.integers(1, p + 1, size=b)
    paths = np.zeros((b, p, 2))           # padding at the origin, where robots also stand
    for j in range(b):
        paths[j, :lengths[j]] = rng.uniform(-5, 5, size=(lengths[j], 2))
    poses = np.column_stack([rng.uniform(-1, 1, (b, 2)), rng.uniform(-3, 3, b)])
    poses[0, :2] = 0.0
    t = running_target(paths, poses, 5, lengths)
    for j in range(b):
        dists = [math.dist(paths[j, i], poses[j, :2]) for i in range(lengths[j])]
        want = min(dists.index(min(dists)) + 5, lengths[j] - 1)
        assert t.index[j] == want


def test_path_direction_at_target() -> None:
    # L-shaped path: east along y = 0, then north along x = 3
    path = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [3, 1], [3, 2], [3, 3]], float)
    t = running_target(path, np.array([0.0, 0.0, 0.0]), 2)      # target index 2: heading east
    assert t.direction[0] == pytest.approx(0.0)
    t = running_target(path, np.array([0.9, 0.0, 0.0]), 3)      # index 4: northbound leg
    assert t.direction[0] == pytest.approx(math.pi / 2)
    t = running_target(path, np.array([3.0, 2.9, 0.0]), 5)      # clamped to the end: last leg
    assert t.index[0] == 6 and t.direction[0] == pytest.approx(math.pi / 2)
    one = np.array([[2.0, 2.0]])                                # one point: towards it
    assert running_target(one, np.array([0.0, 0.0, 0.0]), 5).direction[0] == \
        pytest.approx(math.pi / 4)
    assert running_target(one, np.array([2.0, 2.0, 1.0]), 5).direction[0] == pytest.approx(1.0)


def test_empty_path_is_an_error() -> None:
    with pytest.raises(ValueError, match="point"):
        running_target(np.zeros((0, 2)), np.zeros(3), 5)
    with pytest.raises(ValueError, match="lengths"):
        running_target(np.zeros((2, 4, 2)), np.zeros((2, 3)), 5, np.array([4, 0]))


def _doorway_path() -> np.ndarray:
    """The doorway shape: from (-4, -1) east to a door at x = 0 in the wall y = 0, through it
    and back west to (-4, 0.3) along the wall, 0.25 m apart (the wall lies between the legs;
    0.3 m is the planner's clearance)."""
    out = np.column_stack([np.linspace(-4.0, 0.0, 17), np.full(17, -1.0)])
    up = np.column_stack([np.zeros(4), [-0.75, -0.5, -0.25, 0.0]])
    back = np.column_stack([np.linspace(0.0, -4.0, 17), np.full(17, 0.3)])
    return np.vstack([out, up, back])


def test_path_progress_keeps_the_target_on_this_side_of_the_wall() -> None:
    path = _doorway_path()
    beside_wall = np.array([-3.0, -0.25, 0.0])     # pushed against the wall, under the last leg
    # eq. 3 over the whole path: the nearest point is on the far leg, the target behind it
    far = running_target(path, beside_wall, 5)
    assert path[far.index[0], 1] > 0.0
    # with progress: the robot was driving along the first leg when it was pushed
    prog = PathProgress(1, 10)
    for x in np.linspace(-4.0, -3.0, 11):
        t = prog.target(path[None], np.array([[x, -1.0, 0.0]]), 5)
    assert prog.lower.tolist() == [4]                # at (-3, -1): index 4 of the first leg
    t = prog.target(path[None], beside_wall[None], 5)
    assert t.nearest.tolist() == [4] and t.index.tolist() == [9]   # still toward the door
    assert t.point[0, 1] == pytest.approx(-1.0)


def test_path_progress_follows_the_path_and_resets() -> None:
    path = _line(40, 0.3)[None]
    prog = PathProgress(1, 10)
    for x in np.arange(0.0, 9.0, 0.1):               # 0.1 m per step along the path
        t = prog.target(path, np.array([[x, 0.2, 0.0]]), 5)
        assert t.nearest[0] == round(x / 0.3)        # the same as eq. 3 on a plain path
    lower = prog.lower.copy()
    prog.target(path, np.array([[0.0, 0.0, 0.0]]), 5)    # pushed back: progress stays
    assert prog.lower.tolist() == lower.tolist()
    prog.target(path, np.array([[0.0, 0.0, 0.0]]), 5, advance=False)
    prog.reset()
    assert prog.target(path, np.array([[0.0, 0.0, 0.0]]), 5).nearest.tolist() == [0]
    short = _line(3, 0.3)[None]                      # progress beyond a shortened path
    prog.lower[:] = 30
    assert prog.target(short, np.array([[0.3, 0.0, 0.0]]), 5).nearest.tolist() == [1]


def test_path_window_zero_is_the_papers_rule() -> None:
    rng = np.random.default_rng(7)
    paths = rng.uniform(-5, 5, (6, 25, 2))
    poses = np.column_stack([rng.uniform(-5, 5, (6, 2)), np.zeros(6)])
    prog = PathProgress(6, 0)
    prog.lower[:] = 20                                # ignored with window 0
    got = prog.target(paths, poses, 5)
    assert got.index.tolist() == running_target(paths, poses, 5).index.tolist()
    with pytest.raises(Exception, match="path_window"):
        PathProgress(2, -1)


def _targets_by_loop(paths, positions, horizon):
    """Eq. 3 robot by robot: path[argmin_k |path[k] - p| + H] clamped; NaN without a path."""
    out = np.full((len(paths), 2), np.nan)
    for i, path in enumerate(paths):
        if len(path):
            k = min(range(len(path)), key=lambda j: math.dist(path[j], positions[i]))
            out[i] = path[min(k + horizon, len(path) - 1)]
    return out


def test_running_targets_of_a_fleet_match_the_rule_robot_by_robot() -> None:
    rng = np.random.default_rng(11)
    paths = [rng.uniform(-4, 4, (int(k), 2)) for k in rng.integers(1, 30, 12)]
    paths[3] = np.zeros((0, 2))                        # no path: no target
    poses = np.column_stack([rng.uniform(-4, 4, (12, 2)), rng.uniform(-3, 3, 12)])
    want = _targets_by_loop(paths, poses[:, :2], 5)
    np.testing.assert_array_equal(running_targets(paths, poses, 5), want)
    np.testing.assert_array_equal(running_targets(padded_paths(paths), poses[:, :2], 5), want)
    assert np.isnan(want[3]).all() and not np.isnan(np.delete(want, 3, 0)).any()
    prog = PathProgress(12, 0)                        # window 0: the same memoryless rule
    np.testing.assert_array_equal(running_targets(paths, poses, 5, prog), want)


def test_the_policy_api_and_the_harness_use_the_one_running_target() -> None:
    from giant_experiments.evaluation import harness

    from giant_local_nav import policy_api

    assert policy_api.running_targets is running_targets
    assert harness.running_targets is running_targets and harness.padded_paths is padded_paths


def test_path_features_at_known_pose() -> None:
    path = np.array([[0, 0], [0, 1], [0, 2], [0, 3]], float)      # north along x = 0
    pose = np.array([[1.0, 0.0, math.pi / 2]])                    # facing north, 1 m east
    t = running_target(path, pose[0], 2)                          # target (0, 2)
    f = path_features(t, pose, CFG)[0]
    r, th = math.sqrt(5.0), math.atan2(2.0, -1.0) - math.pi / 2   # left-forward of the robot
    np.testing.assert_allclose(f, [r / CFG.range_max, math.cos(th), math.sin(th), 1.0, 0.0],
                               atol=1e-6)


# --------------------------------------------------------------------------- polar geometry

@pytest.mark.parametrize(("point", "r", "theta"), [
    ((1.0, 3.0), 2.0, 0.0),            # straight ahead
    ((0.0, 1.0), 1.0, math.pi / 2),    # to the left
    ((2.0, 1.0), 1.0, -math.pi / 2),   # to the right
    ((1.0, 0.0), 1.0, -math.pi),       # behind ([-pi, pi))
    ((2.0, 2.0), math.sqrt(2), -math.pi / 4),
])
def test_local_polar_at_known_pose(point, r, theta) -> None:
    pose = np.array([1.0, 1.0, math.pi / 2])                      # at (1, 1) facing +y
    got_r, got_th = to_local_polar(np.array(point), pose)
    assert got_r == pytest.approx(r)
    assert got_th == pytest.approx(theta)


def test_goal_and_velocity_features() -> None:
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi]])
    goals = np.array([[0.0, 2.0], [30.0, 0.0]])    # left 2 m; 30 m behind (clipped)
    f = goal_features(goals, poses, CFG)
    np.testing.assert_allclose(f[0], [2.0 / CFG.range_max, 0.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(f[1], [CFG.goal_distance_clip / CFG.range_max, -1.0, 0.0],
                               atol=1e-6)
    v = velocity_features(np.array([[0.5, -0.25]]), CFG)
    np.testing.assert_allclose(v, [[0.5 / CFG.v_max, -0.25 / CFG.w_max]])


def test_world_to_robot_rotation() -> None:
    np.testing.assert_allclose(world_to_robot(np.array([0.0, 1.0]), math.pi / 2), [1.0, 0.0],
                               atol=1e-12)
    np.testing.assert_allclose(world_to_robot(np.array([1.0, 0.0]), math.pi / 2), [0.0, -1.0],
                               atol=1e-12)


# --------------------------------------------------------------------------- scans

def _reference_resample(ranges, angle_min, inc, rmin, rmax, cfg) -> np.ndarray:
    """The documented rule, one model beam at a time."""
    n, beams = len(ranges), cfg.beams
    angles = [angle_min + inc * j for j in range(n)]
    clean = []
    for r in ranges:
        if r == -math.inf:
            clean.append(0.0)
        elif math.isnan(r) or r < rmin or r > rmax:
            clean.append(cfg.range_max)
        else:
            clean.append(float(r))
    step = 2 * math.pi / beams
    out = []
    for i in range(beams):
        centre = -math.pi + i * step

        def gap(a, centre=centre):
            return abs((a - centre + math.pi) % (2 * math.pi) - math.pi)

        inside = [clean[j] for j in range(n)
                  if -step / 2 <= ((angles[j] - centre + math.pi) % (2 * math.pi) - math.pi)
                  < step / 2]
        if inside:
            value = min(inside)
        else:
            j = min(range(n), key=lambda j: gap(angles[j]))
            value = clean[j] if gap(angles[j]) <= abs(inc) + 1e-9 else cfg.range_max
        out.append(min(value, cfg.range_max))
    return np.array(out)


def test_resample_360_beams_270_degrees_10_m() -> None:
    n = 360
    angle_min, angle_max = -math.radians(135), math.radians(135)
    inc = (angle_max - angle_min) / (n - 1)
    a = angle_min + inc * np.arange(n)
    ranges = (1.0 + 8.0 * np.abs(np.sin(3 * a))).astype(np.float32)   # 1..9 m
    ranges[10], ranges[50], ranges[90] = np.nan, np.inf, 12.0          # invalid: no return
    ranges[130] = 0.05                                                 # below range_min
    ranges[181] = -np.inf                                              # too close
    ranges[240] = 0.4                                                  # a thin pole
    rs = ScanResampler(CFG)
    got = rs(ranges, angle_min, inc, 0.1, 10.0)
    want = _reference_resample(ranges.tolist(), angle_min, inc, 0.1, 10.0, CFG)
    np.testing.assert_allclose(got, want, atol=1e-6)
    assert got.shape == (CFG.beams,) and got.dtype == np.float32
    assert got.max() <= CFG.range_max and got.min() >= 0.0
    ahead = CFG.beams // 2                               # beam 60 looks straight ahead
    assert got[ahead] == pytest.approx(0.0)              # -inf at 0.25 deg lands ahead
    pole = int(round((a[240] + math.pi) / (2 * math.pi / CFG.beams)))
    assert got[pole] == pytest.approx(0.4)               # min keeps the thin obstacle
    behind = [i for i in range(CFG.beams) if abs(-math.pi + i * 2 * math.pi / CFG.beams)
              > math.radians(137)]
    assert behind and np.all(got[behind] == CFG.range_max)   # outside the FOV: no return


def test_resample_coarser_sensor_and_simulator_layout() -> None:
    rs = ScanResampler(CFG)
    rng = np.random.default_rng(1)
    coarse = rng.uniform(0.2, 6.0, 45).astype(np.float32)        # 45 beams, 8 deg apart
    got = rs(coarse, -math.pi, 2 * math.pi / 45, 0.0, 6.0)
    np.testing.assert_allclose(
        got, _reference_resample(coarse.tolist(), -math.pi, 2 * math.pi / 45, 0.0, 6.0, CFG),
        atol=1e-6)
    a0, inc = -math.pi, 2 * math.pi / CFG.beams                  # the simulator's own layout
    sim = rng.uniform(0.1, 3.4, CFG.beams).astype(np.float32)
    sim[::9] = np.inf
    np.testing.assert_array_equal(rs(sim, a0, inc, 0.0, 3.5),
                                  np.where(np.isinf(sim), CFG.range_max, sim))
    batch = rs(np.stack([sim, sim[::-1]]), a0, inc, 0.0, 3.5)    # leading axes are kept
    assert batch.shape == (2, CFG.beams)


def test_model_angles_are_the_simulators() -> None:
    from giant_sim.lidar import beam_angles

    np.testing.assert_allclose(ScanResampler(CFG).model_angles(), beam_angles(CFG.lidar))


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"angle_increment": 0.0}, "angle_increment"),
    ({"angle_increment": float("nan")}, "angle_increment"),
    ({"angle_min": float("inf")}, "angle_min"),
    ({"range_max": -1.0}, "range_max"),
    ({"range_min": 5.0}, "range_min"),
    ({"ranges": np.zeros(0)}, "ranges"),
])
def test_resample_rejects_impossible_scans(kwargs, field) -> None:
    args = {"ranges": np.ones(10), "angle_min": 0.0, "angle_increment": 0.1,
            "range_min": 0.0, "range_max": 4.0, **kwargs}
    with pytest.raises(ValueError, match=field):
        ScanResampler(CFG)(**args)


def test_scan_history_fills_then_shifts() -> None:
    h = ScanHistory(3, CFG)
    s1, s2 = np.full(CFG.beams, 1.0), np.full(CFG.beams, 2.0)
    h.push(s1, 1)
    assert np.all(h.frames[1] == 1.0) and np.all(h.frames[0] == 0.0)
    h.push(s2, 1)
    np.testing.assert_array_equal(h.frames[1, :, 0], [1.0] * (CFG.frames - 1) + [2.0])
    h.push(np.stack([s2, s2, s2]))                    # batched push of every robot
    assert np.all(h.frames[0] == 2.0)                 # robot 0 was new: filled
    h.reset([1])
    h.push(s1[None], [1])
    assert np.all(h.frames[1] == 1.0)


# --------------------------------------------------------------------------- neighbours

def test_neighbour_graph_features_order_and_range() -> None:
    pose = np.array([[1.0, 1.0, math.pi / 2]])
    points = np.array([[[1.0, 3.0], [0.0, 1.0], [1.0, 10.0], [2.0, 1.0]]])  # 2 m, 1 m, far, 1 m
    vels = np.array([[[0.0, 1.0], [1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]])
    g = neighbour_graph(points, vels, pose, CFG, pad_to=6)
    assert g.nodes.shape == (1, 6, 5) and g.counts.tolist() == [3]
    np.testing.assert_array_equal(g.mask[0], [1, 1, 1, 0, 0, 0])
    s = CFG.range_max
    np.testing.assert_allclose(g.nodes[0, 0], [1 / s, 0.0, 1.0, 0.0, -1.0 / CFG.v_max],
                               atol=1e-6)                     # left, moving world +x = right
    np.testing.assert_allclose(g.nodes[0, 1], [1 / s, 0.0, -1.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(g.nodes[0, 2], [2 / s, 1.0, 0.0, 1.0 / CFG.v_max, 0.0],
                               atol=1e-6)                     # ahead, moving forward
    assert np.all(g.nodes[0, 3:] == 0.0)


def test_zero_neighbours_and_invalid_ones() -> None:
    poses = np.zeros((4, 3))
    g = neighbour_graph(np.zeros((4, 0, 2)), np.zeros((4, 0, 2)), poses, CFG)
    assert g.nodes.shape == (4, CFG.max_neighbours, 5) and g.mask.sum() == 0
    assert np.all(g.nodes == 0.0) and g.counts.tolist() == [0, 0, 0, 0]
    pts = np.array([[[1.0, 0.0], [np.nan, 0.0], [0.5, 0.0]]])
    vel = np.array([[[0.0, 0.0], [0.0, 0.0], [np.nan, 0.0]]])
    g = neighbour_graph(pts, vel, poses[:1], CFG, valid=np.array([[True, True, True]]))
    assert g.counts.tolist() == [1] and np.all(np.isfinite(g.nodes))
    assert runtime_pad([0, 0], CFG) == 1
    assert runtime_pad([3, 40], CFG) == CFG.max_neighbours


def test_neighbour_graph_keeps_the_nearest() -> None:
    rng = np.random.default_rng(0)
    k = CFG.max_neighbours + 7
    pts = rng.uniform(-2, 2, (1, k, 2))
    g = neighbour_graph(pts, np.zeros((1, k, 2)), np.zeros((1, 3)), CFG)
    want = np.sort(np.hypot(pts[0, :, 0], pts[0, :, 1]))[:CFG.max_neighbours] / CFG.range_max
    np.testing.assert_allclose(g.nodes[0, :, 0], want, rtol=1e-6)


def test_disc_neighbours_closest_points() -> None:
    pos = np.array([[[0.0, 0.0], [2.0, 0.0], [0.0, 3.0]]])
    vel = np.array([[[0.1, 0.0], [0.0, 0.2], [0.3, 0.3]]])
    pts, v, valid = disc_neighbours(pos, vel, 0.2, present=np.array([[True, True, False]]))
    assert pts.shape == (1, 3, 2, 2)
    np.testing.assert_allclose(pts[0, 0], [[1.8, 0.0], [0.0, 2.8]])   # robot 0 sees 1 and 2
    np.testing.assert_allclose(v[0, 0], [[0.0, 0.2], [0.3, 0.3]])
    np.testing.assert_array_equal(valid[0, 0], [True, False])        # robot 2 has left
    np.testing.assert_allclose(pts[0, 1, 0], [0.2, 0.0])             # robot 1 sees robot 0


def test_perceived_neighbours_without_noise_are_the_disc_neighbours() -> None:
    from giant_local_nav.policy_api import perceived_neighbours

    rng = np.random.default_rng(5)
    pos, vel = rng.uniform(-3, 3, (7, 2)), rng.uniform(-1, 1, (7, 2))
    pts, v, _ = disc_neighbours(pos[None], vel[None], 0.2)
    rows = perceived_neighbours(pos, vel, radius=0.2)
    for i in range(7):
        np.testing.assert_array_equal(rows[i], np.column_stack([pts[0, i], v[0, i]]))
        d = np.hypot(*(rows[i][:, :2] - np.delete(pos, i, 0)).T)   # on each disc's rim
        np.testing.assert_allclose(d, 0.2, atol=1e-12)


# --------------------------------------------------------------------------- assembly

@pytest.mark.parametrize("variant", ["giant", "no_gp", "no_gnn"])
def test_build_observation_per_variant(variant) -> None:
    b = 3
    poses = np.zeros((b, 3))
    target = running_target(np.tile(_line(8), (b, 1, 1)), poses, CFG.horizon)
    graph = neighbour_graph(np.ones((b, 2, 2)), np.zeros((b, 2, 2)), poses, CFG)
    obs = build_observation(CFG, variant, np.full((b, CFG.frames, CFG.beams), 7.0), poses,
                            np.zeros((b, 2)), np.ones((b, 2)), target, graph)
    assert tuple(obs) == input_names(variant)
    sizes = {"batch": b, "neighbours": CFG.max_neighbours}
    for name, shape in CFG.input_shapes(variant).items():
        assert obs[name].dtype == np.float32
        assert obs[name].shape == tuple(sizes.get(d, d) for d in shape)
    assert np.all(obs["scans"] == 1.0)              # 7 m reads as "no return" = 1


def test_build_observation_requires_its_parts() -> None:
    with pytest.raises(ValueError, match="running target"):
        build_observation(CFG, "giant", np.zeros((1, 3, 120)), np.zeros((1, 3)),
                          np.zeros((1, 2)), np.ones((1, 2)))


def test_action_to_command_clips_to_limits() -> None:
    cmd = action_to_command(np.array([[1.5, -3.0], [-0.2, 0.5]]), CFG)
    np.testing.assert_allclose(cmd, [[CFG.v_max, -CFG.w_max], [0.0, 0.5 * CFG.w_max]])
