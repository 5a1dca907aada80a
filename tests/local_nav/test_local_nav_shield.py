"""The LiDAR collision shield: exact speed limits against a wall's geometry, and its use in
the safety layer after the navigator (as the node applies it)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from giant_common.robot import shared_params
from giant_local_nav.controller import LocalNavigator, Status
from giant_local_nav.observation import ObservationConfig
from giant_local_nav.params import local_nav_params
from giant_local_nav.safety import SafetyLayer
from giant_local_nav.shield import CollisionShield

CFG = ObservationConfig.default()
R = shared_params().robot.radius
ANGLES = -math.pi + 2 * math.pi / CFG.beams * np.arange(CFG.beams)   # the sim's layout


def wall_ahead(d: float) -> np.ndarray:
    """Ranges to an infinite wall x = d in the robot frame (no return behind)."""
    c = np.cos(ANGLES)
    with np.errstate(divide="ignore"):
        r = np.where(c > 1e-9, d / c, np.inf)
    return np.minimum(r, CFG.range_max)


@pytest.mark.parametrize("d", [0.25, 0.3, 0.35, 0.4, 0.5, 1.0])
@pytest.mark.parametrize("v", [0.3, 1.0])
def test_straight_speed_is_the_largest_scale_that_stays_clear(d, v):
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2)
    out, slowed = shield.limit([[v, 0.0]], wall_ahead(d)[None], ANGLES, CFG.range_max)
    need = min(R + 0.03, d)                    # never closer than now when already inside
    allowed = [s for s in shield.speed_scales if d - s * v * 0.2 >= need - 1e-9]
    assert out[0, 0] == pytest.approx(max(allowed) * v)
    assert out[0, 1] == 0.0 and bool(slowed[0]) == (max(allowed) < 1.0)


def test_turning_is_never_limited_and_no_return_changes_nothing():
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2)
    cmds = np.array([[0.0, 1.0], [0.0, -1.0], [0.8, 0.4]])
    scans = np.stack([wall_ahead(0.21), wall_ahead(0.21), np.full(CFG.beams, CFG.range_max)])
    out, slowed = shield.limit(cmds, scans, ANGLES, CFG.range_max)
    np.testing.assert_array_equal(out, cmds)
    assert not slowed.any()


def test_a_robot_inside_the_margin_may_back_off_but_not_come_closer():
    """Wall 0.22 m ahead (inside radius + margin): driving on is stopped; with the wall behind
    (the robot turned away), full speed is allowed."""
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2)
    behind = np.roll(wall_ahead(0.22), CFG.beams // 2)      # the same wall at the back
    out, _ = shield.limit([[1.0, 0.0], [1.0, 0.0]], np.stack([wall_ahead(0.22), behind]),
                          ANGLES, CFG.range_max)
    assert out[0, 0] == 0.0 and out[1, 0] == 1.0


def test_sweep_follows_the_unicycle_arc():
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2, samples=4)
    v, w = 0.9, -0.8
    pos = shield.sweep(np.array([v]), np.array([w]))[0, 0]          # scale 1: (K, 2)
    x = y = th = 0.0
    dt = 1e-5
    ref = []
    for _ in range(4):
        for _ in range(int(round(0.05 / dt))):
            x += v * math.cos(th) * dt
            y += v * math.sin(th) * dt
            th += w * dt
        ref.append((x, y))                        # one sample every horizon / samples
    np.testing.assert_allclose(pos, ref, atol=1e-5)


def test_an_obstacle_beside_the_arc_limits_only_the_turn_towards_it():
    """A post 0.45 m ahead and 0.2 m to the left: turning left into it is slowed, going
    straight or right (the sweep stays > 0.23 m from it) is not."""
    post = np.array([0.45, 0.2])
    r = np.full(CFG.beams, CFG.range_max)
    b = int(np.argmin(np.abs(ANGLES - math.atan2(post[1], post[0]))))
    r[b] = np.hypot(*post)
    post = r[b] * np.array([math.cos(ANGLES[b]), math.sin(ANGLES[b])])   # on the beam
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.3)
    cmds = np.array([[1.0, 1.0], [1.0, 0.0], [1.0, -1.0]])
    out, slowed = shield.limit(cmds, np.tile(r, (3, 1)), ANGLES, CFG.range_max)
    for (v, w), got in zip(cmds, out, strict=True):
        sweep = shield.sweep(np.array([v]), np.array([w]))[0]          # (S, K, 2)
        clear = np.linalg.norm(sweep - post, axis=-1).min(axis=1)
        best = max(s for s, c in zip(shield.speed_scales, clear, strict=True) if c >= 0.23)
        assert got[0] == pytest.approx(best * v)
    assert slowed.tolist() == [True, False, False]


@pytest.mark.parametrize("bad, match", [
    ({"radius": 0.0}, "radius"), ({"margin": -0.1}, "margin"), ({"horizon_s": 0.0}, "horizon"),
    ({"samples": 0}, "samples"), ({"speed_scales": (1.0, 0.5)}, "end with 0"),
    ({"speed_scales": (0.5, 1.0, 0.0)}, "decreasing")])
def test_bad_shield_settings_are_named(bad, match):
    kw = {"radius": R, "margin": 0.03, "horizon_s": 0.2, **bad}
    with pytest.raises(ValueError, match=match):
        CollisionShield(**kw)


class FullSpeed:
    """A policy that always asks for full speed straight ahead (normalised action)."""

    def __call__(self, obs: dict) -> np.ndarray:
        return np.tile([1.0, 0.0], (len(obs["scans"]), 1))


def _nav(wall: float) -> LocalNavigator:
    nav = LocalNavigator(1, FullSpeed(), CFG, "giant", goal_tolerance=0.05, stale_timeout_s=0.5)
    nav.set_scan(0, wall_ahead(wall), -math.pi, 2 * math.pi / CFG.beams, 0.0, CFG.range_max,
                 0.0)
    nav.set_odom(0, (0.0, 0.0, 0.0), (0.0, 0.0), 0.0)
    nav.set_goal(0, (5.0, 0.0))
    nav.set_plan(0, np.column_stack([np.linspace(0, 5, 15), np.zeros(15)]))
    nav.set_neighbours(0, np.zeros((0, 2)), np.zeros((0, 2)), 0.0)
    return nav


def _safe_step(nav: LocalNavigator, layer: SafetyLayer, now: float) -> tuple[np.ndarray, list]:
    """One control cycle as the node runs it: the navigator, then the safety layer."""
    cmds, status = nav.step([0], now)
    return layer.apply([0], cmds, nav.safety_inputs([0]), now,
                       halted=np.array([s is not Status.OK for s in status])), status


def test_the_configured_layer_after_the_navigator_applies_its_shield():
    def layer() -> SafetyLayer:
        out = SafetyLayer.from_params(local_nav_params(), 1, radius=R, w_max=CFG.w_max,
                                      lidar=CFG.lidar)
        assert out is not None                   # on by default (local_nav.yaml safety.enabled)
        return out

    free, free_layer = _nav(3.0), layer()
    cmds, status = _safe_step(free, free_layer, 0.05)
    assert status == [Status.OK] and cmds[0, 0] == pytest.approx(CFG.v_max)
    assert free_layer.shielded.tolist() == [0]
    near, near_layer = _nav(0.35), layer()
    cmds, status = _safe_step(near, near_layer, 0.05)
    shield = near_layer.shield
    best = max(s for s in shield.speed_scales
               if 0.35 - s * CFG.v_max * shield.horizon_s >= R + shield.margin)
    assert 0.0 < best < 1.0
    assert status == [Status.OK] and cmds[0, 0] == pytest.approx(best * CFG.v_max)
    assert near_layer.shielded.tolist() == [1]
    alone = _nav(0.35)                           # the navigator alone does not limit
    assert alone.step([0], 0.05)[0][0, 0] == pytest.approx(CFG.v_max)


def test_near_return_shortcut_equals_checking_every_return():
    """``limit`` only measures returns within reach of the sweep; a brute-force check of
    every return against every sweep point gives the same commands on random scans."""
    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        b = 16
        r = rng.uniform(0.2, 4.0, (b, CFG.beams))
        r[rng.random(r.shape) < 0.2] = np.inf
        cmds = np.column_stack([rng.uniform(0, 1, b), rng.uniform(-1, 1, b)])
        got, _ = shield.limit(cmds, r, ANGLES, CFG.range_max)
        hit = np.isfinite(r) & (r < CFG.range_max)
        for i in range(b):
            p = np.column_stack([r[i, hit[i]] * np.cos(ANGLES[hit[i]]),
                                 r[i, hit[i]] * np.sin(ANGLES[hit[i]])])
            need = min(R + 0.03, np.hypot(*p.T).min()) if len(p) else 0.0
            sweep = shield.sweep(cmds[i:i + 1, 0], cmds[i:i + 1, 1])[0]       # (S, K, 2)
            best = 0.0
            for s, pts in zip(shield.speed_scales, sweep, strict=True):
                if not len(p) or np.linalg.norm(pts[:, None] - p[None], axis=-1).min() >= need:
                    best = s
                    break
            assert got[i, 0] == pytest.approx(best * cmds[i, 0], abs=1e-12), i


def test_layer_shield_skip_matches_limiting_every_robot():
    """The safety layer limits only robots with something within reach (``candidates``);
    fed by the navigator with the previous scan on, including scan stamps out of order
    (negative interval), its commands equal the shield's on every robot with the same
    previous scans and motions."""
    from giant_local_nav.shield import unicycle_motion

    shield = CollisionShield(radius=R, margin=0.03, horizon_s=0.2, previous_scan=True,
                             edge_extension=0.2)
    rng = np.random.default_rng(7)
    n = 24
    nav = LocalNavigator(n, FullSpeed(), CFG, "giant", goal_tolerance=0.05,
                         stale_timeout_s=5.0)
    layer = SafetyLayer(n, shield, ANGLES, CFG.range_max, CFG.w_max)
    old_d, new_d = rng.uniform(0.25, 1.2, n), rng.uniform(0.25, 1.2, n)
    stamps = rng.choice([0.1, -0.1, 0.0], n)                    # dt of the second scan
    vel = np.column_stack([rng.uniform(0, 1, n), rng.uniform(-1, 1, n)])
    for i in range(n):
        nav.set_scan(i, wall_ahead(old_d[i]), -math.pi, 2 * math.pi / CFG.beams, 0.0,
                     CFG.range_max, 1.0)
        nav.set_odom(i, (0.0, 0.0, 0.0), vel[i], 1.0)
        nav.set_goal(i, (5.0, 0.0))
        nav.set_plan(i, np.column_stack([np.linspace(0, 5, 15), np.zeros(15)]))
        nav.set_neighbours(i, np.zeros((0, 2)), np.zeros((0, 2)), 1.0)
    nav.step(list(range(n)), 1.0)
    for i in range(n):
        nav.set_scan(i, wall_ahead(new_d[i]), -math.pi, 2 * math.pi / CFG.beams, 0.0,
                     CFG.range_max, 1.0 + stamps[i])
    cmds, status = nav.step(list(range(n)), 1.0)
    assert set(status) == {Status.OK}
    cmds = layer.apply(range(n), cmds, nav.safety_inputs(range(n)), 1.0)
    motion = unicycle_motion(vel[:, 0], vel[:, 1], stamps)
    want, slowed = shield.limit(np.tile([CFG.v_max, 0.0], (n, 1)),
                                np.stack([wall_ahead(d) for d in new_d]), ANGLES,
                                CFG.range_max,
                                (np.stack([wall_ahead(d) for d in old_d]), motion))
    assert slowed.any() and not slowed.all()
    np.testing.assert_array_equal(cmds, want)
