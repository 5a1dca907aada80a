"""giant_tracker core against analytic references (no ROS, no simulator).

Scans are computed exactly (ray/disc and ray/segment intersections), then corrupted with
the paper's evaluation noise as the simulator does: 3.5 % Gaussian range noise on returns
and +-0.1 m uniform noise on the odometry position, +-0.1 m/s and rad/s on its twist.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from giant_tracker.association import associate, associate_blocks
from giant_tracker.batch import block_pairs
from giant_tracker.cloud import CLOUD_DTYPE, FIELDS, POINT_STEP, pack, unpack
from giant_tracker.params import ConfigError, flat_params, load_params, with_overrides
from giant_tracker.scan import Scan, ScanError, make_scan, scan_to_world, valid_returns
from giant_tracker.synthetic import occupancy_from_segments, ray_ranges, synthetic_scan
from giant_tracker.tracker import Tracker

from giant_tracker import kalman

DT = 0.1
ROOM = np.array([[-4.0, -4.0, 4.0, -4.0], [4.0, -4.0, 4.0, 4.0],
                 [4.0, 4.0, -4.0, 4.0], [-4.0, 4.0, -4.0, -4.0],
                 [-1.0, 2.0, 1.5, 2.0]])          # four walls and a free-standing wall
OBSTACLE = np.array([[1.5, -1.5, 0.4]])            # a round static obstacle
BOUNDS = (-4.5, -4.5, 4.5, 4.5)


def noisy_odom(rng: np.random.Generator, pose: np.ndarray, twist: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Odometry as the simulator's evaluation noise makes it (i.i.d. per step)."""
    p = pose.copy()
    p[:2] += rng.uniform(-0.1, 0.1, 2)
    return p, twist + rng.uniform(-0.1, 0.1, 2)


def make_tracker(with_map: bool, segments=ROOM, discs=OBSTACLE, **overrides) -> Tracker:
    tr = Tracker(load_params(overrides=overrides) if overrides else None)
    if with_map:
        grid, origin = occupancy_from_segments(segments, discs, BOUNDS, 0.05)
        tr.set_map(grid, 0.05, origin)
    return tr


def unicycle(pose: np.ndarray, v: float, w: float, dt: float = DT) -> np.ndarray:
    th = pose[2] + 0.5 * w * dt
    return np.array([pose[0] + v * dt * math.cos(th), pose[1] + v * dt * math.sin(th),
                     pose[2] + w * dt])


# --------------------------------------------------------------------------- tracking
@pytest.mark.parametrize("with_map", [True, False])
def test_moving_disc_is_tracked_with_its_velocity(with_map: bool) -> None:
    rng = np.random.default_rng(7)
    tr = make_tracker(with_map)
    ego = np.array([-2.0, -2.0, 0.3])
    v = np.array([0.45, 0.3])
    start = np.array([-1.5, -3.2])
    vel_est, ids = [], set()
    for k in range(45):
        t = k * DT
        c = start + v * t
        discs = np.vstack([OBSTACLE, [[c[0], c[1], 0.2]]])
        scan = synthetic_scan(ego, discs=discs, segments=ROOM, sigma_frac=0.035, rng=rng)
        pose, twist = noisy_odom(rng, ego, np.zeros(2))
        out = tr.step(t, scan, pose, twist).tracks
        if t >= 2.5:
            assert len(out) == 1, f"t={t:.1f}: expected exactly the moving disc, got {out}"
            o = out[0]
            ids.add(o.id)
            vel_est.append(o.velocity)
            assert np.linalg.norm(o.centre - c) < 0.12
            # The published point is the disc's point nearest the robot.
            near = c - 0.2 * (c - ego[:2]) / np.linalg.norm(c - ego[:2])
            assert np.linalg.norm(o.point - near) < 0.15
            rel = near - ego[:2]
            assert o.range_m == pytest.approx(np.linalg.norm(rel), abs=0.15)
            assert abs(o.bearing_rad - (math.atan2(rel[1], rel[0]) - ego[2])) < 0.08
            assert o.vel_std < 0.3 and o.pos_std < 0.15
    assert len(ids) == 1, f"the disc changed id: {ids}"
    err = np.asarray(vel_est) - v
    assert np.sqrt(np.mean(np.sum(err ** 2, axis=1))) < 0.12
    assert np.linalg.norm(err.mean(axis=0)) < 0.06


def test_velocity_in_robot_frame_and_turn_rate() -> None:
    """A disc driving a circle: omega converges to its turn rate; velocity_robot is the
    world velocity rotated into the (rotated) observer's axes."""
    tr = make_tracker(True, segments=np.zeros((0, 4)), discs=np.zeros((0, 3)))
    ego = np.array([0.0, 0.0, 1.0])
    w_true, speed, radius = 0.5, 0.5, 1.0
    out = []
    for k in range(60):
        t = k * DT
        a = w_true * t
        c = np.array([1.6 + radius * math.sin(a), radius * (1.0 - math.cos(a)) - 0.5])
        scan = synthetic_scan(ego, discs=np.array([[c[0], c[1], 0.2]]), sigma_frac=0.0)
        out = tr.step(t, scan, ego, np.zeros(2)).tracks
    assert len(out) == 1
    o = out[0]
    a = w_true * 5.9
    v_true = speed * np.array([math.cos(a), math.sin(a)])
    assert np.linalg.norm(o.velocity - v_true) < 0.1
    assert o.omega == pytest.approx(w_true, abs=0.2)
    c, s = math.cos(ego[2]), math.sin(ego[2])
    vx, vy = o.velocity
    expect = np.array([c * vx + s * vy, -s * vx + c * vy])
    np.testing.assert_allclose(o.velocity_robot, expect, atol=1e-9)


def test_two_crossing_robots_keep_their_ids() -> None:
    rng = np.random.default_rng(11)
    tr = make_tracker(True, segments=np.zeros((0, 4)), discs=np.zeros((0, 3)))
    ego = np.array([0.0, 0.0, 0.0])
    # Their paths cross; at t = 2.67 s they pass side by side with 0.1 m between surfaces.
    a0, va = np.array([1.0, -1.5]), np.array([0.3, 0.6])
    b0, vb = np.array([2.6, -1.0]), np.array([-0.3, 0.6])
    owner: dict[int, set[int]] = {0: set(), 1: set()}
    for k in range(50):
        t = k * DT
        pa, pb = a0 + va * t, b0 + vb * t
        discs = np.array([[pa[0], pa[1], 0.2], [pb[0], pb[1], 0.2]])
        scan = synthetic_scan(ego, discs=discs, sigma_frac=0.035, rng=rng)
        pose, twist = noisy_odom(rng, ego, np.zeros(2))
        for o in tr.step(t, scan, pose, twist).tracks:
            d = [np.linalg.norm(o.centre - pa), np.linalg.norm(o.centre - pb)]
            j = int(np.argmin(d))
            if d[j] < 0.3:
                owner[j].add(o.id)
    assert len(owner[0]) == 1 and len(owner[1]) == 1, f"ids per robot: {owner}"
    assert owner[0] != owner[1]


@pytest.mark.parametrize("with_map", [True, False])
@pytest.mark.parametrize("motion", ["drive", "spin", "drive_and_turn"])
def test_static_world_never_becomes_tracks_under_ego_motion(with_map: bool, motion: str) -> None:
    """Walls and a round obstacle, seen from a moving, turning robot with noisy odometry."""
    rng = np.random.default_rng(5)
    tr = make_tracker(with_map)
    v, w = {"drive": (0.8, 0.0), "spin": (0.0, 1.0), "drive_and_turn": (0.7, 0.6)}[motion]
    pose = np.array([-2.5, -2.5, 0.6])
    published = 0
    for k in range(120):
        scan = synthetic_scan(pose, discs=OBSTACLE, segments=ROOM, sigma_frac=0.035, rng=rng)
        odom, twist = noisy_odom(rng, pose, np.array([v, w]))
        res = tr.step(k * DT, scan, odom, twist)
        published += len(res.tracks)
        pose = unicycle(pose, v, w)
        if np.any(np.abs(pose[:2]) > 3.3):          # bounce inside the room
            pose[2] += math.pi / 2
    assert published == 0


def test_static_obstacle_without_map_becomes_background() -> None:
    """Without a map, returns seen in place for a while are learnt as static background."""
    rng = np.random.default_rng(2)
    tr = make_tracker(False)
    pose = np.array([0.0, 0.0, 0.0])
    for k in range(40):
        scan = synthetic_scan(pose, discs=OBSTACLE, segments=ROOM, sigma_frac=0.035, rng=rng)
        tr.step(k * DT, scan, *noisy_odom(rng, pose, np.zeros(2)))
    near_obstacle = tr.accum.nearest(np.array([[1.5 - 0.4 * math.sqrt(0.5),
                                                -1.5 + 0.4 * math.sqrt(0.5)]]), 3.9)[0]
    assert near_obstacle[0] < 0.15
    assert not any(t.confirmed for t in tr.tracks)


def test_odometry_jump_clears_tracks() -> None:
    tr = make_tracker(True, segments=np.zeros((0, 4)), discs=np.zeros((0, 3)))
    ego = np.array([0.0, 0.0, 0.0])
    for k in range(15):
        c = np.array([1.5, -0.5 + 0.05 * k])
        res = tr.step(k * DT, synthetic_scan(ego, discs=np.array([[*c, 0.2]])), ego, np.zeros(2))
    assert len(res.tracks) == 1
    first_id = res.tracks[0].id
    jumped = ego + np.array([3.0, 0.0, 0.0])                 # teleport / odometry reset
    res = tr.step(1.5, synthetic_scan(jumped, discs=np.array([[1.5, 0.25, 0.2]])), jumped,
                  np.zeros(2))
    assert "jumped" in res.reset and res.tracks == []
    for k in range(16, 20):
        res = tr.step(k * DT, synthetic_scan(jumped, discs=np.array([[4.5, 0.3, 0.2]])), jumped,
                      np.zeros(2))
    assert len(res.tracks) == 1 and res.tracks[0].id != first_id
    assert np.linalg.norm(res.tracks[0].velocity) < 0.3   # no absurd speed from the jump
    res = tr.step(0.5, synthetic_scan(jumped), jumped, np.zeros(2))   # time went backwards
    assert "time" in res.reset


# --------------------------------------------------------------------------- scans
def test_empty_and_no_return_scans_give_no_tracks() -> None:
    tr = make_tracker(True)
    pose = np.zeros(3)
    a0, inc = -math.pi, 2 * math.pi / 120
    for k, ranges in enumerate([np.full(120, math.inf), np.full(120, 3.5), np.full(120, math.nan),
                                np.zeros(0), np.full(120, -1.0)]):
        scan = make_scan(ranges, a0, inc if len(ranges) else 0.1, 0.0, 3.5)
        res = tr.step(k * DT, scan, pose, np.zeros(2))
        assert res.tracks == [] and res.n_points == 0


def test_invalid_beams_are_dropped_not_fatal() -> None:
    r = np.array([1.0, math.nan, -0.5, math.inf, 0.05, 3.5, 2.0, 10.0])
    scan = make_scan(r, 0.0, 0.1, 0.1, 3.5)
    np.testing.assert_array_equal(valid_returns(scan, 0.0, 0.01),
                                  [True, False, False, False, False, False, True, False])
    pts = scan_to_world(scan, np.array([1.0, 2.0, math.pi / 2]), 0.0, 0.01)
    np.testing.assert_allclose(pts.xy[0], [1.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(pts.xy[1], [1.0 + 2.0 * math.cos(math.pi / 2 + 0.6),
                                           2.0 + 2.0 * math.sin(math.pi / 2 + 0.6)], atol=1e-12)


@pytest.mark.parametrize("kwargs, field", [
    ({"angle_increment": 0.0}, "angle_increment"),
    ({"angle_increment": -0.05}, "angle_increment"),
    ({"angle_increment": math.nan}, "angle_increment"),
    ({"angle_increment": 0.1}, "angle_increment"),           # 120 x 0.1 rad > 2 pi
    ({"range_max": 0.0}, "range_max"),
    ({"range_min": -1.0}, "range_min"),
    ({"angle_min": math.inf}, "angle_min"),
    ({"angle_max": 1.0}, "ranges"),                           # beam count does not match
    ({"ranges": np.ones((2, 60))}, "ranges"),
    ({"ranges": ["a"] * 120}, "ranges"),
])
def test_malformed_scans_are_rejected_naming_the_field(kwargs: dict, field: str) -> None:
    args = {"ranges": np.ones(120), "angle_min": -math.pi, "angle_increment": 2 * math.pi / 120,
            "range_min": 0.0, "range_max": 3.5, "angle_max": None}
    args.update(kwargs)
    with pytest.raises(ScanError, match=field):
        make_scan(**args)


def test_other_scanners_are_accepted() -> None:
    """A 270-degree, 541-beam, 10 m scanner with NaNs tracks the disc as well."""
    tr = make_tracker(True, segments=np.zeros((0, 4)), discs=np.zeros((0, 3)))
    fov, n = math.radians(270.0), 541
    a0, inc = -fov / 2, fov / (n - 1)
    angles = a0 + inc * np.arange(n)
    ego = np.array([0.0, 0.0, 0.0])
    out = []
    for k in range(25):
        c = np.array([5.0, -1.0 + 0.05 * k])
        r = ray_ranges(ego, angles, 10.0, discs=np.array([[*c, 0.2]]))
        r = np.where(r >= 10.0, math.inf, r)
        r[::7] = math.nan
        scan = make_scan(r, a0, inc, 0.05, 10.0, a0 + inc * (n - 1))
        out = tr.step(k * DT, scan, ego, np.zeros(2)).tracks
    assert len(out) == 1 and abs(out[0].velocity[1] - 0.5) < 0.15


def test_bad_pose_is_an_error() -> None:
    tr = make_tracker(False)
    scan = synthetic_scan(np.zeros(3))
    with pytest.raises(ValueError, match="pose"):
        tr.step(0.0, scan, np.array([0.0, math.nan, 0.0]))
    with pytest.raises(ValueError, match="map resolution"):
        tr.set_map(np.zeros((4, 4)), 0.0, (0.0, 0.0))


# --------------------------------------------------------------------------- pieces
def test_coordinated_turn_prediction_follows_the_circle() -> None:
    w, speed, dt = 0.8, 0.5, 0.1
    x = np.array([[0.0, 0.0, speed, 0.0, w]])
    xp, F = kalman.transition(x, dt)
    # Exact arc of radius speed / w starting along +x, turning left.
    rad = speed / w
    np.testing.assert_allclose(xp[0, :2], [rad * math.sin(w * dt), rad * (1 - math.cos(w * dt))],
                               atol=1e-12)
    np.testing.assert_allclose(xp[0, 2:4], [speed * math.cos(w * dt), speed * math.sin(w * dt)],
                               atol=1e-12)
    for x0 in (x, np.array([[1.0, 2.0, -0.3, 0.7, 1e-7]])):       # Jacobian vs numeric
        num = np.zeros((5, 5))
        for i in range(5):
            e = np.zeros(5)
            e[i] = 1e-6
            hi, lo = kalman.transition(x0 + e, dt)[0], kalman.transition(x0 - e, dt)[0]
            num[:, i] = (hi - lo)[0] / 2e-6
        np.testing.assert_allclose(kalman.transition(x0, dt)[1][0], num, atol=1e-6)


def test_assignment_is_optimal_and_gated() -> None:
    # Greedy would give track 0 measurement 0 (cost 1) and leave track 1 with cost 9.
    d2 = np.array([[1.0, 2.0], [2.0, 9.0], [50.0, 50.0]])
    pairs, un_t, un_m = associate(d2, np.zeros_like(d2), gate_chi2=11.8, gate_max_m=1.0)
    assert sorted(map(tuple, pairs.tolist())) == [(0, 1), (1, 0)]
    assert un_t.tolist() == [2] and un_m.tolist() == []
    pairs, _, un_m = associate(d2, np.full_like(d2, 2.0), gate_chi2=11.8, gate_max_m=1.0)
    assert len(pairs) == 0 and un_m.tolist() == [0, 1]


def _best_gated(d2: np.ndarray, ok: np.ndarray) -> set[tuple[int, int]]:
    """Brute force: the most gated pairs, then the least summed d2 among those."""
    t, m = d2.shape
    best, best_key = set(), (0, 0.0)
    rows = list(range(t))
    for cols in itertools.permutations(range(max(t, m)), t):
        pairs = {(i, j) for i, j in zip(rows, cols, strict=True) if j < m and ok[i, j]}
        key = (len(pairs), -sum(d2[i, j] for i, j in pairs))
        if key > best_key:
            best, best_key = pairs, key
    return best


def test_block_assignment_is_each_blocks_optimal_assignment() -> None:
    """All robots' assignments at once: each robot's block gets what assigning it alone gives
    (the brute-force optimum over its gated pairs), whether or not its gates overlap."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        nb = int(rng.integers(1, 6))
        tn, cn = rng.integers(0, 4, nb), rng.integers(0, 4, nb)
        ts, cs = np.cumsum(tn) - tn, np.cumsum(cn) - cn
        blk, ti, mi = block_pairs(ts, tn, cs, cn)
        d2 = rng.uniform(0.0, 20.0, len(ti))
        dist = rng.uniform(0.0, 1.5, len(ti))
        got_t, got_m = associate_blocks(d2, dist, blk, ti, mi, gate_chi2=11.8, gate_max_m=1.0)
        assert np.all(np.diff(got_t) > 0)  # by track, each track at most once
        got = set(zip(got_t.tolist(), got_m.tolist(), strict=True))
        want = set()
        for k in range(nb):
            sel = blk == k
            if not sel.any():
                continue
            shape = (int(tn[k]), int(cn[k]))
            a, b = d2[sel].reshape(shape), dist[sel].reshape(shape)
            one = _best_gated(a, (a <= 11.8) & (b <= 1.0))
            pairs, _, _ = associate(a, b, gate_chi2=11.8, gate_max_m=1.0)
            assert set(map(tuple, pairs.tolist())) == one
            want |= {(i + int(ts[k]), j + int(cs[k])) for i, j in one}
        assert got == want


def test_cloud_layout() -> None:
    assert POINT_STEP == 40 and CLOUD_DTYPE.itemsize == 40
    assert [f[0] for f in FIELDS] == ["x", "y", "z", "vx", "vy", "omega", "id", "age_s",
                                       "pos_std", "vel_std"]
    assert [f[1] for f in FIELDS] == list(range(0, 40, 4))
    assert [f[2] for f in FIELDS] == [7] * 6 + [6] + [7] * 3

    class T:
        point, velocity, omega, id, age_s, pos_std, vel_std = (
            np.array([1.0, 2.0]), np.array([0.5, -0.5]), 0.1, 42, 1.5, 0.05, 0.1)
    arr = unpack(pack([T()]).tobytes(), 1)
    assert arr["id"][0] == 42 and arr["x"][0] == 1.0 and arr["vy"][0] == -0.5
    with pytest.raises(ValueError, match="fields"):
        unpack(b"", 0, names=["x", "y"])


def test_params_file_and_overrides() -> None:
    p = load_params()
    flat = flat_params(p)
    assert flat["noise.lidar_sigma_frac"] == pytest.approx(0.035)    # from robot.yaml
    assert flat["robot.radius"] == pytest.approx(0.2)
    q = with_overrides(p, {"kalman.accel_sigma": 1, "lifecycle.confirm_hits": 4})
    assert q.kalman.accel_sigma == 1.0 and q.lifecycle.confirm_hits == 4
    with pytest.raises(ConfigError, match="kalman.nope"):
        with_overrides(p, {"kalman.nope": 1.0})
    with pytest.raises(ConfigError, match="lifecycle.confirm_hits"):
        with_overrides(p, {"lifecycle.confirm_hits": 1.5})
    with pytest.raises(ConfigError, match="kalman.accel_sigma"):
        with_overrides(p, {"kalman.accel_sigma": -1.0})


def test_params_file_errors(tmp_path) -> None:
    bad = tmp_path / "tracker.yaml"
    bad.write_text("tracker_node:\n  ros__parameters:\n    scan: {max_range_m: 0.0}\n")
    (tmp_path / "robot.yaml").write_text("/**:\n  ros__parameters: {}\n")
    with pytest.raises(ConfigError, match="missing"):
        load_params(bad)
    bad.write_text("not_the_node: {}\n")
    with pytest.raises(ConfigError, match="tracker_node"):
        load_params(bad)


def test_scan_dataclass_geometry() -> None:
    s = Scan(np.ones(4), -math.pi, math.pi / 2, 0.0, 3.5)
    assert s.full_circle
    np.testing.assert_allclose(s.angles, [-math.pi, -math.pi / 2, 0.0, math.pi / 2])
    assert not Scan(np.ones(4), 0.0, 0.1, 0.0, 3.5).full_circle


def test_reset_after_a_little_accumulation_makes_no_grid_memory_resident() -> None:
    """The soak's sequence: ten robots accumulate a few static returns before the map
    arrives, then the simulator restarts (reset). Zeroing the grids at that reset made all
    ten robots' grids resident at once (12.8 MB, a +10 % RSS step); dropping them must not."""
    import subprocess
    import sys

    script = (
        "import numpy as np\n"
        "from giant_tracker.background import AccumulatedBackground\n"
        "def anon():\n"
        "    for line in open('/proc/self/status'):\n"
        "        if line.startswith('RssAnon:'):\n"
        "            return int(line.split()[1]) / 1024.0\n"
        "grids = [AccumulatedBackground(0.1, 4.0, 20.0, 40.0) for _ in range(10)]\n"
        "for g in grids:\n"
        "    g.recentre(np.zeros(2))\n"
        "    g.add(np.array([[1.0, 1.0], [2.0, -1.0]]), 0.0)\n"
        "before = anon()\n"
        "for g in grids:\n"
        "    g.clear()\n"
        "print(anon() - before)\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True, timeout=60)
    assert float(out.stdout.split()[-1]) < 2.0        # 10 x 1.28 MB if the grids were zeroed


def test_clear_after_accumulating_forgets_the_static_cells() -> None:
    from giant_tracker.background import AccumulatedBackground

    g = AccumulatedBackground(0.1, 1.0, 20.0, 4.0)
    g.recentre(np.zeros(2))
    pts = np.array([[0.55, 0.55]] * 3)
    g.add(pts, 0.0)
    assert np.isfinite(g.nearest(pts, 0.0)[0]).all()
    g.clear()
    g.recentre(np.zeros(2))
    assert np.isinf(g.nearest(pts, 0.0)[0]).all()


def test_ego_filter_restarts_on_an_absurd_twist_without_overflow() -> None:
    """A finite but absurd odometry twist (fuzzed, 1e300 m/s) must not overflow the EKF's
    covariance into inf/NaN: the filter restarts from the pose and says why."""
    import warnings

    from giant_tracker.ego import EgoFilter

    p = load_params()
    ego = EgoFilter(p.ego, p.sensor)
    ego.update(0.0, np.array([1.0, 2.0, 0.3]), np.array([0.5, 0.1]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")                          # no overflow warning either
        x, cov, why = ego.update(0.1, np.array([1.05, 2.0, 0.31]), np.array([1e300, 1e300]))
    assert "non-finite prediction" in why
    assert np.allclose(x, [1.05, 2.0, 0.31]) and np.all(np.isfinite(cov))
    assert np.array_equal(ego.velocity, np.zeros(2))
    x, cov, why = ego.update(0.2, np.array([1.1, 2.0, 0.31]), np.array([0.5, 0.0]))
    assert why == "" and np.all(np.isfinite(x)) and np.all(np.isfinite(cov))


def test_turn_terms_are_the_same_per_track_whatever_the_others_are() -> None:
    """The coordinated-turn terms evaluate one formula per track (series near omega = 0);
    a batch where every track is on one side of the switch, or on both, must give each
    track what it gets alone, and the series must agree with the closed form at the switch."""
    dt = 0.1
    w = np.array([0.0, 3e-4, -2e-4, 0.5, -1.7, 1e-3])
    batch = kalman._turn_terms(w, dt)
    for k in range(len(w)):
        alone = kalman._turn_terms(w[k:k + 1], dt)
        for b, a in zip(batch, alone, strict=True):
            assert b[k] == a[0]
    # the series (just below the switch) and the closed form (above it) against the exact
    # functions, written out independently
    for wk in (0.99e-3, 0.5):
        a = wk * dt
        exact = (math.sin(a) / wk, (1.0 - math.cos(a)) / wk,
                 (dt * math.cos(a) * wk - math.sin(a)) / wk ** 2,
                 (dt * math.sin(a) * wk - (1.0 - math.cos(a))) / wk ** 2)
        got = kalman._turn_terms(np.array([wk]), dt)[2:]
        for e, g in zip(exact, got, strict=True):
            assert g[0] == pytest.approx(e, rel=1e-6, abs=1e-12)
