"""Both baselines driving the simulator: head-on avoidance, limits, a wall, bad input.

The world is driven directly (no planner, no ROS): straight-line paths, running targets with
the paper's horizon, neighbours from ground truth with the paper's noise drawn per observer,
reported as the closest point of each body (as the tracker does).
"""

from __future__ import annotations

import numpy as np
import pytest
from giant_common.geometry import StaticGeometry, clearance
from giant_common.robot import shared_params
from giant_experiments.baselines import BASELINES, make_baseline
from giant_local_nav.policy_api import (
    EpisodeContext,
    Policy,
    StepInput,
    params_for,
    perceived_neighbours,
    robot_params_for,
    running_targets,
    straight_paths,
)
from giant_sim.scenarios import Scenario
from giant_sim.world import ARRIVED, World


def drive(policy: Policy, sc: Scenario, *, noise: bool = True, seed: int = 0,
          t_max: float = 40.0, corrupt=None, watch=None):
    """Run one episode; returns (world, min centre distance, all commands (T, N, 2), params).

    ``corrupt(step)`` may spoil a StepInput before the policy sees it; ``watch(world)`` is
    called after every step."""
    params = params_for(policy, shared_params())      # the method's own limits and LiDAR
    world = World(sc, seed=seed, noise=noise, params=params)
    policy.reset(EpisodeContext.from_params(sc.geometry, sc.n, params=params, seed=seed))
    paths = straight_paths(sc.starts, sc.goals)
    rng = np.random.default_rng(seed + 100)
    min_d, cmds = np.inf, []
    while not world.done and world.time < t_max:
        ob = world.observe()
        nb = perceived_neighbours(world.poses[:, :2], world.world_velocities,
                                  rng if noise else None, params.noise.position_m,
                                  params.noise.velocity_mps, radius=params.robot.radius)
        step = StepInput(ob.scans, ob.poses, ob.velocities, world.goals, paths,
                         running_targets(paths, ob.poses[:, :2], params.episode.path_horizon),
                         nb, world.active.copy(), world.time).validate()
        if corrupt is not None:
            corrupt(step)
        c = policy.act(step)
        cmds.append(c)
        world.step(c)
        if watch is not None:
            watch(world)
        if sc.n > 1:
            d = np.linalg.norm(world.poses[:, None, :2] - world.poses[None, :, :2], axis=-1)
            min_d = min(min_d, float((d + np.eye(sc.n) * 1e9).min()))
    return world, min_d, np.asarray(cmds), params


def head_on(offset: float = 0.02) -> Scenario:
    """Two robots 6 m apart driving straight at each other (a hair off the axis)."""
    return Scenario("head_on", StaticGeometry(bounds=(-5, -5, 5, 5)),
                    np.array([[-3.0, 0.0, 0.0], [3.0, offset, np.pi]]),
                    np.array([[3.0, 0.0], [-3.0, offset]]))


@pytest.mark.parametrize("name", BASELINES)
@pytest.mark.parametrize("noise", [False, True])
def test_head_on_both_arrive_without_collision(name, noise):
    policy = make_baseline(name)
    world, min_d, cmds, params = drive(policy, head_on(), noise=noise)
    assert list(world.status) == [ARRIVED, ARRIVED], world.collided_with
    r = params.robot.radius
    assert min_d > 2 * r, f"bodies came within {min_d - 2 * r:.3f} m of touching"
    # they really had to swerve: the straight lines would have met head on
    assert world.time < 15.0


@pytest.mark.parametrize("name", BASELINES)
def test_commands_within_limits_in_a_crowd(name):
    n = 8
    a = 2 * np.pi * np.arange(n) / n
    xy = 3.0 * np.column_stack([np.cos(a), np.sin(a)])
    sc = Scenario("ring", StaticGeometry(bounds=(-5, -5, 5, 5)),
                  np.column_stack([xy, a + np.pi]), -xy)
    policy = make_baseline(name)
    world, _, cmds, params = drive(policy, sc, t_max=8.0)
    robot = params.robot
    assert cmds.shape[1:] == (n, 2) and np.all(np.isfinite(cmds))
    assert cmds[..., 0].min() >= robot.v_min and cmds[..., 0].max() <= robot.v_max
    assert np.abs(cmds[..., 1]).max() <= robot.w_max
    assert cmds[..., 0].max() > 0.5 * robot.v_max          # and they do move
    assert world.rejected_commands == 0


def test_ga3c_turns_at_the_papers_rate():
    # The paper lets GA3C-CADRL turn at up to 5.23 rad/s to match its action set.
    policy = make_baseline("ga3c-cadrl")
    robot = robot_params_for(policy, shared_params().robot)
    assert robot.w_max == pytest.approx(np.pi / 6 / robot.dt, rel=1e-3)
    assert robot_params_for(make_baseline("nh-orca"), shared_params().robot) == \
        shared_params().robot


@pytest.mark.parametrize("name", BASELINES)
def test_static_obstacles_next_to_the_path_are_avoided(name):
    # The straight path grazes a round obstacle and the end of a wall: followed blindly, the
    # body would touch both. The robot must bend around them and still arrive.
    geom = StaticGeometry(bounds=(-5, -5, 5, 5))
    geom.add_discs(np.array([[-0.5, -0.3, 0.3]]))
    geom.add_segments(np.array([[1.5, 0.15, 1.5, 2.0]]))
    sc = Scenario("graze", geom, np.array([[-3.0, 0.0, 0.0]]), np.array([[3.0, 0.0]]))
    assert clearance(np.array([[-0.5, 0.0], [1.5, 0.0]]), geom).max() < 0.2   # really grazing
    gaps = []
    world, _, _, params = drive(make_baseline(name), sc, noise=False, t_max=30.0,
                                watch=lambda w: gaps.append(clearance(w.poses[:, :2], geom)[0]))
    assert world.status[0] == ARRIVED, world.collided_with
    assert min(gaps) > params.robot.radius


@pytest.mark.parametrize("name", BASELINES)
def test_nan_neighbour_stops_only_that_robot(name):
    def corrupt(step: StepInput) -> None:
        if len(step.neighbours[0]):
            step.neighbours[0][0, 2] = np.nan

    policy = make_baseline(name)
    world, _, cmds, _ = drive(policy, head_on(offset=1.5), noise=False, t_max=3.0,
                              corrupt=corrupt)
    assert np.all(cmds[:, 0] == 0.0)                 # robot 0 never moved
    assert np.all(np.isfinite(cmds))
    assert cmds[:, 1, 0].max() > 0.5                 # robot 1 drove on
    assert policy.stats["stopped_bad_neighbours"] == len(cmds)


@pytest.mark.parametrize("name", BASELINES)
def test_unusable_own_input_stops_the_robot(name):
    policy = make_baseline(name)
    sc = head_on(offset=1.5)
    policy.reset(EpisodeContext.from_params(sc.geometry, sc.n))
    paths = straight_paths(sc.starts, sc.goals)
    paths[1] = np.zeros((0, 2))                                       # "no valid plan"
    step = StepInput(np.full((2, 120), 3.5), sc.starts.copy(), np.zeros((2, 2)), sc.goals,
                     paths, running_targets(paths, sc.starts[:, :2], 5),
                     [np.zeros((0, 4)), np.zeros((0, 4))], np.array([True, True]))
    assert policy.act(step)[1].tolist() == [0.0, 0.0]
    step.poses[0, 0] = np.nan                                         # lost localisation
    assert policy.act(step).tolist() == [[0.0, 0.0], [0.0, 0.0]]
    step.poses[0, 0], step.active[:] = -3.0, False                    # inactive robots
    assert policy.act(step).tolist() == [[0.0, 0.0], [0.0, 0.0]]
