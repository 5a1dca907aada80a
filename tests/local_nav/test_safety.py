"""The safety layer (shield + recovery) as one method-independent object: against a wall at a
known distance it only slows or stops a robot heading into it and passes every other command
through unchanged; robots their method halted stay halted; its two ways of being fed (the
navigator's history, ``ScanPairs`` for any method) give it the same numbers; one switch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from giant_common.robot import shared_params
from giant_local_nav.controller import LocalNavigator
from giant_local_nav.observation import ObservationConfig
from giant_local_nav.params import default_path, local_nav_params
from giant_local_nav.recovery import Phase
from giant_local_nav.safety import SafetyInputs, SafetyLayer, ScanPairs
from giant_sim.lidar import beam_angles

from giant_common.config import ConfigError

SP = shared_params()
CFG = ObservationConfig.default()
R = SP.robot.radius
ANGLES = beam_angles(SP.lidar)
RMAX = SP.lidar.range_max
DT = SP.robot.dt


def layer(n: int) -> SafetyLayer:
    """The configured layer (local_nav.yaml) for ``n`` robots of the shared robot."""
    out = SafetyLayer.from_params(local_nav_params(), n, radius=R, w_max=SP.robot.w_max,
                                  lidar=SP.lidar, seed=0)
    assert out is not None
    return out


def wall(d: float, bearing: float = 0.0) -> np.ndarray:
    """Ranges (beams,) to an infinite straight wall at distance ``d`` whose closest point is
    at ``bearing`` (robot frame); no return (range_max) where a beam misses it."""
    c = np.cos(ANGLES - bearing)
    with np.errstate(divide="ignore"):
        r = np.where(c > 1e-9, d / c, np.inf)
    return np.minimum(r, RMAX)


def still(scans: np.ndarray) -> SafetyInputs:
    """Robots at rest at the origin whose previous scan was the same one."""
    n = len(scans)
    return SafetyInputs(scans, np.zeros((n, 3)), np.zeros((n, 2)), scans.copy(),
                        np.full(n, DT))


@pytest.mark.parametrize("d", [0.24, 0.3, 0.35, 0.4, 0.5, 0.8])
@pytest.mark.parametrize("v", [0.3, 1.0])
def test_heading_into_a_wall_is_slowed_to_the_largest_speed_that_keeps_the_margin(d, v):
    """Straight at a wall d ahead: the body's clearance after the horizon is d - s v H (the
    nearest return is the beam straight ahead), so the speed is the largest scale s that
    keeps radius + margin (or, already inside, the present distance); the turn rate is 0."""
    lay = layer(1)
    s = lay.shield
    out = lay.apply([0], [[v, 0.0]], still(wall(d)[None]), 0.0)
    need = min(R + s.margin, d)
    best = max(k for k in s.speed_scales if d - k * v * s.horizon_s >= need - 1e-9)
    assert out[0, 0] == pytest.approx(best * v, abs=1e-12)
    assert out[0, 1] == 0.0
    assert lay.shielded.tolist() == [int(best < 1.0)]


def test_commands_that_cannot_reach_the_wall_pass_through_unchanged():
    """Turning on the spot at 0.22 m, driving away from it, no return at all, a wall
    farther than the motion can reach: every command comes back bit for bit."""
    cmds = np.array([[0.0, 1.0], [0.0, -1.5], [1.0, 0.3], [1.0, -0.7], [0.8, 0.0],
                     [1.0, 0.5]])
    scans = np.stack([wall(0.22), wall(0.22), wall(0.22, math.pi), wall(0.4, math.pi),
                      np.full(len(ANGLES), RMAX), wall(2.0)])
    lay = layer(len(cmds))
    out = lay.apply(range(len(cmds)), cmds, still(scans), 0.0)
    np.testing.assert_array_equal(out, cmds)
    assert not lay.shielded.any()


def test_random_commands_near_a_wall_are_only_ever_slowed():
    """Walls at random distances and bearings, random commands: the turn rate is never
    changed, the speed never raised nor reversed, and a robot whose whole motion over the
    horizon (|v| H) cannot bring it within radius + margin + edge extension of any return
    keeps its command exactly."""
    rng = np.random.default_rng(3)
    n = 200
    d = rng.uniform(0.2, 2.0, n)
    scans = np.stack([wall(di, b) for di, b in zip(d, rng.uniform(-math.pi, math.pi, n),
                                                   strict=True)])
    cmds = np.column_stack([rng.uniform(0.0, SP.robot.v_max, n),
                            rng.uniform(-SP.robot.w_max, SP.robot.w_max, n)])
    lay = layer(n)
    out = lay.apply(range(n), cmds, still(scans), 0.0)
    s = lay.shield
    np.testing.assert_array_equal(out[:, 1], cmds[:, 1])
    assert (out[:, 0] >= 0.0).all() and (out[:, 0] <= cmds[:, 0]).all()
    far = d > R + s.margin + s.edge_extension + cmds[:, 0] * s.horizon_s
    assert far.any() and (~far).any()
    np.testing.assert_array_equal(out[far], cmds[far])
    assert (out[~far, 0] < cmds[~far, 0]).any()


def test_halted_robots_keep_their_command_and_their_recovery_restarts():
    """A robot pressed against a wall is taken over by the recovery after its patience; the
    step its method halts it (no plan, stale input, ...), it gets the method's zero command
    and its recovery is back to normal."""
    lay = layer(1)
    scan = wall(0.22)[None]
    t = 0.0
    while lay.recovery.phase[0] == Phase.NORMAL and t < 30.0:
        out = lay.apply([0], [[1.0, 0.0]], still(scan), t)
        t += DT
    assert lay.phase(0) == "turn" and lay.recoveries(0) == 1
    assert out[0, 0] == 0.0 and out[0, 1] != 0.0          # the recovery turns on the spot
    out = lay.apply([0], [[0.0, 0.0]], still(scan), t, halted=np.array([True]))
    np.testing.assert_array_equal(out, [[0.0, 0.0]])
    assert lay.phase(0) == "normal"


def test_scan_pairs_feed_the_layer_what_the_navigator_feeds_it():
    """Raw scans with every REP 117 oddity (NaN, +-inf, beyond range_max, below range_min),
    fed to a navigator and to ``ScanPairs``: the layer gets the same latest and previous
    scans (float32, cleaned) and the same intervals (unknown before a second scan)."""
    rng = np.random.default_rng(1)
    n = 4
    nav = LocalNavigator(n, lambda obs: obs, CFG, "giant", goal_tolerance=0.05,
                         stale_timeout_s=5.0)
    pairs = ScanPairs(n, SP.lidar)
    a0, inc = float(ANGLES[0]), float(ANGLES[1] - ANGLES[0])
    rmin = SP.lidar.range_min
    poses, vel = rng.normal(size=(n, 3)), rng.normal(size=(n, 2))
    for k, t in enumerate((0.0, 0.1, 0.25)):
        raw = rng.uniform(0.0, RMAX * 1.2, (n, len(ANGLES)))
        raw[rng.random(raw.shape) < 0.05] = np.nan
        raw[rng.random(raw.shape) < 0.05] = np.inf
        raw[rng.random(raw.shape) < 0.05] = -np.inf
        robots = [0, 1, 2, 3] if k != 1 else [0, 2]       # robots 1 and 3 skip a scan
        for i in robots:
            nav.set_scan(i, raw[i], a0, inc, rmin, RMAX, t)
            nav.set_odom(i, poses[i], vel[i], t)
        pairs.push(np.array(robots), raw[robots], t)
        got_nav, got_pairs = nav.safety_inputs(robots), pairs.inputs(robots, poses[robots],
                                                                      vel[robots])
        for name in ("scans", "previous", "dt", "poses", "velocities"):
            np.testing.assert_array_equal(getattr(got_pairs, name), getattr(got_nav, name),
                                          err_msg=f"{name}, step {k}")
        assert got_pairs.scans.dtype == np.float32
        assert (got_pairs.scans <= RMAX).all() and (got_pairs.scans >= 0.0).all()
        if k == 0:
            assert np.isnan(got_pairs.dt).all()
            np.testing.assert_array_equal(got_pairs.previous, got_pairs.scans)


def test_one_switch_turns_the_whole_layer_off(tmp_path):
    """``safety.enabled: false`` (or ``enabled=False``) builds no layer at all; a value that
    is not a boolean is an error naming the parameter."""
    lp = local_nav_params()
    assert lp.safety                              # the node ships with it on
    kw = {"radius": R, "w_max": SP.robot.w_max, "lidar": SP.lidar}
    assert SafetyLayer.from_params(lp, 2, enabled=False, **kw) is None
    text = default_path().read_text()
    assert "      enabled: true" in text
    off = tmp_path / "off.yaml"
    off.write_text(text.replace("      enabled: true", "      enabled: false", 1))
    lp_off = local_nav_params(str(off))
    assert not lp_off.safety and SafetyLayer.from_params(lp_off, 2, **kw) is None
    assert SafetyLayer.from_params(lp_off, 2, enabled=True, **kw) is not None
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("      enabled: true", "      enabled: sometimes", 1))
    with pytest.raises(ConfigError, match="safety.enabled"):
        local_nav_params(str(bad))
