"""The paper's metrics (as its public code computes them), per robot and aggregated.

* success: reached the goal within the time limit (120 s) without collision;
  collision: touched anything; stuck: neither. Rates are over all robots of all episodes.
* extra time (s): mean travel time, where a robot that collided or got stuck counts the
  full time limit, minus the mean A* path length travelled at 1 m/s.
* average speed (m/s): mean |v| over the steps each robot was travelling (until it arrived,
  collided or the episode ended).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from giant_sim.world import ARRIVED, COLLIDED

SUCCESS, COLLISION, STUCK = "success", "collision", "stuck"
REFERENCE_SPEED = 1.0  # m/s: the A* path length is converted to time at this speed


@dataclass(frozen=True)
class RobotRecord:
    """One robot's outcome in one episode."""

    outcome: str
    travel_time_s: float
    astar_length_m: float
    avg_speed_mps: float
    # What a collided robot touched ("static", or "robot_<k>" for robot k); "" otherwise, and
    # in records stored before it was kept.
    collided_with: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


def robot_records(status: np.ndarray, event_time: np.ndarray, speeds: np.ndarray,
                  travelling: np.ndarray, astar_lengths: np.ndarray, max_time_s: float,
                  collided_with: list[str | None] | None = None) -> list[RobotRecord]:
    """Records of the N robots of an episode.

    ``status`` (N,) final World statuses, ``event_time`` (N,) their event times,
    ``speeds`` (T, N) |v| commanded at each step and ``travelling`` (T, N) whether the robot
    was still moving at that step, ``astar_lengths`` (N,) metres, ``collided_with`` (N,) the
    World's collision partners (None where there was none).
    """
    out = []
    for i in range(len(status)):
        if status[i] == ARRIVED and event_time[i] <= max_time_s + 1e-9:
            outcome, t = SUCCESS, float(event_time[i])
        elif status[i] == COLLIDED:
            outcome, t = COLLISION, float(max_time_s)
        else:
            outcome, t = STUCK, float(max_time_s)
        moving = travelling[:, i]
        speed = float(np.mean(np.abs(speeds[moving, i]))) if np.any(moving) else 0.0
        partner = (collided_with[i] or "") if collided_with and outcome == COLLISION else ""
        out.append(RobotRecord(outcome, t, float(astar_lengths[i]), speed, partner))
    return out


def collision_partners(records: list[RobotRecord]) -> dict[str, int]:
    """How many collisions were with the static world, with another robot, or are of
    records that did not keep the partner: what a policy hits decides what to fix."""
    out = {"static": 0, "robot": 0, "unknown": 0}
    for r in records:
        if r.outcome == COLLISION:
            k = r.collided_with
            out["static" if k == "static" else "robot" if k.startswith("robot") else
                "unknown"] += 1
    return out


def aggregate(records: list[RobotRecord]) -> dict[str, float]:
    """``success_rate``, ``collision_rate``, ``stuck_rate`` (fractions), ``extra_time_s``,
    ``avg_speed_mps`` over every robot of every episode."""
    if not records:
        nan = float("nan")
        return {"robots": 0, "success_rate": nan, "collision_rate": nan, "stuck_rate": nan,
                "extra_time_s": nan, "avg_speed_mps": nan}
    outcome = np.array([r.outcome for r in records])
    travel = np.array([r.travel_time_s for r in records])
    length = np.array([r.astar_length_m for r in records])
    return {
        "robots": len(records),
        "success_rate": float(np.mean(outcome == SUCCESS)),
        "collision_rate": float(np.mean(outcome == COLLISION)),
        "stuck_rate": float(np.mean(outcome == STUCK)),
        "extra_time_s": float(travel.mean() - (length / REFERENCE_SPEED).mean()),
        "avg_speed_mps": float(np.mean([r.avg_speed_mps for r in records])),
    }


BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
CI_LEVEL = 0.95
METRIC_KEYS = ("success_rate", "collision_rate", "stuck_rate", "extra_time_s", "avg_speed_mps")


def bootstrap_intervals(episodes: list[list[RobotRecord]], resamples: int = BOOTSTRAP_RESAMPLES,
                        seed: int = BOOTSTRAP_SEED, level: float = CI_LEVEL
                        ) -> dict[str, list[float]]:
    """Percentile bootstrap interval of every ``aggregate`` metric, resampling EPISODES.

    Why episodes and not robots: robots of one episode share its layout and block one
    another (one jammed door stops everyone behind it), so they are not independent
    samples; episodes are. Each resample draws as many episodes as there are, with
    replacement, and pools their robots exactly as ``aggregate`` does, so the interval is
    around the same estimate. Seeded: the same episodes give the same interval.
    Returns ``{"<metric>_ci95": [low, high]}``; NaN bounds when there are no robots.
    """
    tag = f"_ci{round(100 * level)}"
    eps = [e for e in episodes if e]
    if not eps:
        return {k + tag: [float("nan")] * 2 for k in METRIC_KEYS}
    # per-episode sums: robots, successes, collisions, stuck, travel, A* length, speed
    sums = np.array([[len(e), sum(r.outcome == SUCCESS for r in e),
                      sum(r.outcome == COLLISION for r in e), sum(r.outcome == STUCK for r in e),
                      sum(r.travel_time_s for r in e), sum(r.astar_length_m for r in e),
                      sum(r.avg_speed_mps for r in e)] for e in eps], dtype=float)
    idx = np.random.default_rng(seed).integers(0, len(eps), size=(resamples, len(eps)))
    tot = sums[idx].sum(axis=1)                          # (resamples, 7)
    n = tot[:, 0]
    values = {"success_rate": tot[:, 1] / n, "collision_rate": tot[:, 2] / n,
              "stuck_rate": tot[:, 3] / n,
              "extra_time_s": (tot[:, 4] - tot[:, 5] / REFERENCE_SPEED) / n,
              "avg_speed_mps": tot[:, 6] / n}
    q = [(1 - level) / 2, (1 + level) / 2]
    return {k + tag: [float(x) for x in np.quantile(values[k], q)] for k in METRIC_KEYS}


RATE_OUTCOMES = {"success_rate": SUCCESS, "collision_rate": COLLISION, "stuck_rate": STUCK}


def paired_difference(a: dict[int, list[RobotRecord]], b: dict[int, list[RobotRecord]],
                      metric: str = "success_rate", resamples: int = BOOTSTRAP_RESAMPLES,
                      seed: int = BOOTSTRAP_SEED, level: float = CI_LEVEL
                      ) -> tuple[float, list[float], int]:
    """Rate of ``a`` minus rate of ``b`` (``metric`` one of ``RATE_OUTCOMES``) with a paired
    percentile bootstrap interval over the episodes both ran, keyed by seed.

    Why paired: an episode's seed fixes its layout, starts and goals, and some are harder
    for every method (a door that jams whoever drives), so comparing two methods on the
    same seeds removes that shared variance. Each resample draws seeds with replacement and
    pools the robots of the drawn episodes of each method, as ``aggregate`` does. Returns
    (difference, [low, high], number of common seeds); NaNs when there is none in common.
    """
    if metric not in RATE_OUTCOMES:
        raise ValueError(f"paired_difference: metric {metric!r} is not one of "
                         f"{sorted(RATE_OUTCOMES)}")
    seeds = sorted(set(a) & set(b))
    if not seeds:
        return float("nan"), [float("nan")] * 2, 0
    want = RATE_OUTCOMES[metric]
    # per common seed: robots and hits of a, robots and hits of b
    sums = np.array([[len(a[s]), sum(r.outcome == want for r in a[s]),
                      len(b[s]), sum(r.outcome == want for r in b[s])] for s in seeds],
                    dtype=float)
    tot = sums.sum(axis=0)
    point = tot[1] / tot[0] - tot[3] / tot[2]
    idx = np.random.default_rng(seed).integers(0, len(seeds), size=(resamples, len(seeds)))
    t = sums[idx].sum(axis=1)
    diff = t[:, 1] / t[:, 0] - t[:, 3] / t[:, 2]
    q = np.quantile(diff, [(1 - level) / 2, (1 + level) / 2])
    return float(point), [float(q[0]), float(q[1])], len(seeds)
