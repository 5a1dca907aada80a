"""Deadlock recovery: when it starts, what each phase commands, that it breaks symmetry, and
that in the simulator two robots pressed against a wall get away from it only with it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry
from giant_common.robot import shared_params
from giant_local_nav.controller import LocalNavigator, Status
from giant_local_nav.observation import ObservationConfig
from giant_local_nav.params import local_nav_params
from giant_local_nav.recovery import DeadlockRecovery, Phase, RecoverySettings, retreat_bearing
from giant_local_nav.safety import SafetyLayer
from giant_sim.lidar import beam_angles, beam_layout
from giant_sim.scenarios import Scenario
from giant_sim.world import ACTIVE, World

from giant_common.config import ConfigError

CFG = ObservationConfig.default()
SP = shared_params()
ANGLES = beam_angles(SP.lidar)
RMAX = SP.lidar.range_max
DT = SP.robot.dt
S = RecoverySettings(patience_s=(2.0, 2.0), retreat_speed=0.3, retreat_s=1.0,
                     wait_s=(0.5, 0.5))


def open_behind(width_deg: float = 60.0) -> np.ndarray:
    """Ranges: walls 0.3 m all round except a gap around 150 degrees (left rear)."""
    r = np.full(len(ANGLES), 0.3)
    gap = np.abs(np.angle(np.exp(1j * (ANGLES - math.radians(150))))) < math.radians(width_deg / 2)
    r[gap] = RMAX
    return r


def drive(rec: DeadlockRecovery, steps: int, *, requested: float = 0.8, shielded: float = 0.0,
          turn: float = 0.3, scan: np.ndarray | None = None, yaw: float = 0.0,
          t0: float = 0.0, x0: float = 0.0):
    """Step one robot ``steps`` times; returns per step (time, phase, command) and the final
    x. Yaw and x are integrated from the commands, as a base would (x along the x axis
    whatever the heading, enough for the progress checker)."""
    scan = open_behind() if scan is None else scan
    log, x = [], x0
    for k in range(steps):
        now = t0 + k * DT
        cmd = rec.update(np.array([0]), now, np.array([requested]),
                         np.array([[shielded, turn]]), np.array([[x, 0.0, yaw]]), scan[None],
                         ANGLES, RMAX, SP.robot.w_max)[0]
        log.append((now, Phase(int(rec.phase[0])), cmd.copy()))
        yaw += cmd[1] * DT
        x += cmd[0] * DT
    return log, x


def test_a_blocked_robot_turns_to_open_space_drives_away_waits_and_hands_back():
    rec = DeadlockRecovery(1, S, seed=0)
    log, _ = drive(rec, 120)                                 # blocked all along
    phases = [p for _, p, _ in log]
    first = phases.index(Phase.TURN)
    assert log[first][0] == pytest.approx(2.0)               # exactly the patience
    assert all(np.allclose(c, (0.0, 0.3)) for _, p, c in log[:first])   # the shield's command
    runs = [(p, [(t, c) for t, _, c in g]) for p, g in
            itertools.groupby(log[first:], key=lambda e: e[1])]
    assert [p for p, _ in runs[:4]] == [Phase.TURN, Phase.RETREAT, Phase.WAIT, Phase.NORMAL]
    turn, retreat, wait = (run for _, run in runs[:3])
    assert all(c[0] == 0.0 and 0.0 < c[1] <= SP.robot.w_max for _, c in turn)   # left, in place
    assert all(c[0] == pytest.approx(S.retreat_speed) for _, c in retreat)
    assert len(retreat) * DT == pytest.approx(S.retreat_s)
    assert all(np.all(c == 0.0) for _, c in wait)
    assert len(wait) * DT == pytest.approx(0.5)
    back = phases.index(Phase.NORMAL, first)
    assert np.allclose(log[back][2], (0.0, 0.3))              # the policy (shielded) again
    assert rec.started.tolist() == [2]                       # still blocked: once more
    # it chose the open gap (150 deg, within a beam) as the way out
    fresh = DeadlockRecovery(1, S, seed=0)
    drive(fresh, 21, turn=0.0, scan=open_behind(18.0))   # 5 beams
    assert fresh.phase[0] == Phase.TURN
    assert abs(math.degrees(fresh.heading[0]) - 150.0) <= 360.0 / len(ANGLES) + 1e-6


def test_any_step_with_motion_resets_the_clock():
    """Blocked for 1.9 s, then one step at 0.25 m/s, and so on for 20 s: the blocked clock
    restarts every time, and the robot makes progress (0.5 m), so no recovery."""
    rec = DeadlockRecovery(1, S, seed=0)
    t = x = 0.0
    for _ in range(10):
        _, x = drive(rec, 19, t0=t, x0=x)
        t += 19 * DT
        _, x = drive(rec, 1, shielded=2.5, t0=t, x0=x)        # 0.25 m in one step
        t += DT
    assert rec.started.tolist() == [0] and rec.phase[0] == Phase.NORMAL


def test_a_robot_that_makes_no_progress_recovers_even_when_not_stopped():
    """Creeping at 0.02 m/s (the shield never stops it, so it is never *blocked*): after
    progress_s + patience without moving progress_radius, the progress checker starts the
    recovery. Asking for nothing does not help either: a stalled robot is stalled."""
    settings = RecoverySettings(patience_s=(2.0, 2.0), retreat_speed=0.3, retreat_s=1.0,
                                wait_s=(0.5, 0.5), progress_s=10.0, progress_radius=0.4)
    for requested in (0.8, 0.0):
        rec = DeadlockRecovery(1, settings, seed=0)
        log, _ = drive(rec, 130, requested=requested, shielded=0.02, turn=0.0)
        first = [p for _, p, _ in log].index(Phase.TURN)
        assert log[first][0] == pytest.approx(12.0)          # progress_s + patience
    with pytest.raises(ValueError, match="progress_radius"):
        RecoverySettings(patience_s=(2.0, 5.0), retreat_speed=0.3, retreat_s=1.5,
                         wait_s=(0.0, 1.0), progress_radius=0.0)


def test_two_robots_blocking_each_other_do_not_give_up_together():
    settings = RecoverySettings(patience_s=(2.0, 5.0), retreat_speed=0.3, retreat_s=1.0,
                                wait_s=(0.0, 1.0))
    rec = DeadlockRecovery(2, settings, seed=3)
    lo, hi = sorted(rec.patience)
    assert 2.0 <= lo < hi <= 5.0 and hi - lo > DT
    first = int(np.argmin(rec.patience))
    scans = np.stack([open_behind(), open_behind()])
    t = 0.0
    while not rec.active(np.arange(2)).any():
        rec.update(np.arange(2), t, np.full(2, 0.8), np.zeros((2, 2)), np.zeros((2, 3)), scans,
                   ANGLES, RMAX, 1.0)
        t += DT
    assert rec.active(np.arange(2)).tolist() == [first == 0, first == 1]
    again = DeadlockRecovery(2, settings, seed=3)             # the seed reproduces the draws
    np.testing.assert_array_equal(again.patience, rec.patience)
    # a robot draws the same alone in its own process (named as in the fleet's process)
    alone = DeadlockRecovery(1, settings, seed=3, names=["robot_1"])
    assert alone.patience[0] == rec.patience[1]
    with pytest.raises(ValueError, match="2 robot names for 3 robots"):
        DeadlockRecovery(3, settings, names=["a", "b"])


def test_retreat_bearing_is_the_widest_opening_of_the_rear_half():
    r = np.full((3, len(ANGLES)), 0.4)
    k_narrow = int(np.argmin(np.abs(ANGLES - math.radians(-170))))
    r[0, k_narrow] = RMAX                                    # one beam: narrower than the body
    wide = np.abs(np.angle(np.exp(1j * (ANGLES - math.radians(120))))) < math.radians(10)
    r[0, wide] = 2.0
    got = retreat_bearing(r, ANGLES, RMAX, width=2)
    assert abs(got[0] - math.radians(120)) <= math.radians(3) + 1e-9
    r[1, np.abs(ANGLES) < math.radians(60)] = RMAX           # open only ahead: still the rear
    assert abs(np.angle(np.exp(1j * (retreat_bearing(r[1:2], ANGLES, RMAX, 2)[0] - math.pi)))
               ) <= math.pi / 2
    assert abs(abs(retreat_bearing(r[2:3], ANGLES, RMAX, 2)[0]) - math.pi) < 1e-6   # tie


@pytest.mark.parametrize("bad, match", [
    ({"patience_s": (0.0, 1.0)}, "patience_s"), ({"patience_s": (3.0, 2.0)}, "patience_s"),
    ({"wait_s": (-1.0, 1.0)}, "wait_s"), ({"retreat_speed": 0.0}, "retreat_speed"),
    ({"retreat_s": -1.0}, "retreat_s"), ({"clearance_beams": -1}, "clearance_beams")])
def test_bad_recovery_settings_are_named(bad, match):
    kw = {"patience_s": (2.0, 5.0), "retreat_speed": 0.3, "retreat_s": 1.5,
          "wait_s": (0.0, 1.0), **bad}
    with pytest.raises(ValueError, match=match):
        RecoverySettings(**kw)


def test_yaml_recovery_errors_name_the_key_and_the_layer_has_one_slot_per_robot(tmp_path):
    from giant_local_nav.params import default_path, local_nav_params

    text = default_path().read_text().replace("retreat_s: 1.5", "retreat_s: -1.5")
    bad = tmp_path / "local_nav.yaml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match="recovery.*retreat_s"):
        local_nav_params(str(bad))
    layer = SafetyLayer.from_params(local_nav_params(), 3, radius=SP.robot.radius,
                                    w_max=SP.robot.w_max, lidar=SP.lidar)
    assert layer is not None and layer.recovery is not None and layer.recovery.n == 3
    with pytest.raises(ValueError, match="3 robot slots, the layer 2"):
        SafetyLayer(2, layer.shield, ANGLES, RMAX, SP.robot.w_max, layer.recovery)


class Forward:
    """A policy that always asks for full speed straight ahead (normalised action)."""

    def __call__(self, obs: dict) -> np.ndarray:
        return np.tile([1.0, 0.0], (len(obs["scans"]), 1))


def _wall_world() -> World:
    """Two robots side by side 0.5 m below a long wall, facing it; goals beyond it."""
    geom = StaticGeometry(bounds=(-3.0, -3.0, 3.0, 1.0))
    geom.add_segments(np.array([[-3.0, 0.0, 3.0, 0.0], [-3.0, -3.0, 3.0, -3.0],
                                [-3.0, -3.0, -3.0, 0.0], [3.0, -3.0, 3.0, 0.0]]))
    starts = np.array([[-0.25, -0.5, math.pi / 2], [0.25, -0.5, math.pi / 2]])
    sc = Scenario("wall", geom, starts, np.array([[-0.25, 0.8], [0.25, 0.8]]))
    return World(sc, seed=0, noise=True)


def _run(recovery: bool, seconds: float = 20.0) -> tuple[World, SafetyLayer, np.ndarray]:
    """Run the wall world with the configured safety layer (its shield alone unless
    ``recovery``); returns the world, the layer and each robot's lowest y after the first
    3 s (by then both have reached the wall)."""
    world = _wall_world()
    nav = LocalNavigator(2, Forward(), CFG, "giant", goal_tolerance=0.05, stale_timeout_s=0.5,
                         use_neighbours=False)
    layer = SafetyLayer.from_params(local_nav_params(), 2, radius=SP.robot.radius,
                                    w_max=CFG.w_max, lidar=CFG.lidar, seed=0)
    assert layer is not None
    if not recovery:
        layer = SafetyLayer(2, layer.shield, layer.angles, layer.range_max, layer.w_max)
    a0, inc, _ = beam_layout(SP.lidar)
    lowest = np.zeros(2)
    while world.time < seconds:
        obs = world.observe()
        for i in range(2):
            nav.set_scan(i, obs.scans[i], a0, inc, 0.0, RMAX, world.time)
            nav.set_odom(i, obs.poses[i], obs.velocities[i], world.time)
            nav.set_goal(i, world.goals[i])
            nav.set_plan(i, np.array([obs.poses[i, :2], world.goals[i]]))
        cmds, status = nav.step([0, 1], world.time)
        assert status == [Status.OK, Status.OK]
        world.step(layer.apply([0, 1], cmds, nav.safety_inputs([0, 1]), world.time))
        if world.time > 3.0:
            lowest = np.minimum(lowest, world.poses[:, 1])
    return world, layer, lowest


def test_in_the_simulator_only_the_recovery_gets_robots_off_a_wall():
    """A policy that keeps pushing into a wall: with the shield alone both robots stand at the
    wall (within 0.3 m of it) from 3 s to 20 s; with the recovery each drives at least
    0.4 m away from it at some point, and neither ever touches it."""
    world, _, lowest = _run(recovery=False)
    assert (world.status == ACTIVE).all()
    assert (lowest > -0.3).all()
    world, layer, lowest = _run(recovery=True)
    assert (world.status == ACTIVE).all()                    # no contact
    assert layer.recovery is not None and (layer.recovery.started >= 1).all()
    assert (lowest < -0.4).all()
