"""``giant_bench tracker``: the LiDAR tracker on every robot of the evaluation scenarios,
scored against the simulator's ground truth.

Scenarios (with the paper's observation noise): circle_eval with 20 robots, doorway_eval
with 10 and random_eval with 20. Robots are driven by giant_sim's simple goal-seeking
controller on their own noisy observations; every robot runs its own tracker (map given, as
the tracker node gets ``/map``) on its noisy scan and odometry.

Scoring, per observing robot and scan (CLEAR-MOT, Bernardin and Stiefelhagen 2008):

- ground truth: the other robots within the LiDAR range (3.5 m) and in line of sight, i.e.
  hit by at least one beam of the noise-free scan (so part of the robot is within range);
- matching: a ground-truth robot keeps last scan's track if that track is still published
  and within 0.5 m (centre to centre); the rest are matched by an optimal assignment with a
  0.5 m gate;
- MOTA = 1 - (misses + false positives + identity switches) / ground-truth count;
  MOTP = mean centre distance of the matches (m);
- velocity RMSE: matched tracks older than 1 s, track vs true world velocity;
- static false positives: published tracks further than 0.6 m from every robot (visible or
  not), i.e. tracks made of walls, obstacles or noise, per scan;
- time: tracker step (scan validation included) per scan, median and p95 in ms; and
  ``batch_ms``: one step of all the robots' trackers as one ``TrackerBatch`` (what the
  evaluation harness runs; the same tracks), per robot and scan, median in ms.

The default run (300 steps = 30 s per scenario, two seeds) is
what ``giant_bench`` prints; ``python -m giant_bringup.bench.tracker --long`` runs the
full 120 s episodes with five seeds (``--steps``, ``--seeds``, ``--per-scenario`` too).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from giant_sim.controllers import goal_seeking
from giant_sim.lidar import beam_angles, beam_layout
from giant_sim.occupancy import occupancy_grid
from giant_sim.scenarios import load_scenario
from giant_sim.world import World
from giant_tracker.background import MapBackground
from giant_tracker.batch import TrackerBatch
from giant_tracker.params import TrackerParams, load_params
from giant_tracker.scan import Scan, make_scan
from giant_tracker.tracker import Tracker
from scipy.optimize import linear_sum_assignment

SCENARIOS = (("circle_eval", 20), ("doorway_eval", 10), ("random_eval", 20))
MATCH_GATE_M = 0.5          # CLEAR-MOT correspondence gate
STATIC_FP_M = 0.6           # a track this far from every robot is not a robot
VEL_MIN_AGE_S = 1.0         # velocity error only for tracks at least this old
DEFAULT_STEPS = 300         # 30 s per scenario (robots mostly still on their way)
LONG_STEPS = 1200           # 120 s (the paper's episode limit)
DEFAULT_SEEDS = 2           # the default run takes well under a minute on one core
LONG_SEEDS = 5
MAP_MARGIN_M = 0.5         # giant_sim rasterises walls on the max bounds only with a margin


@dataclass
class Score:
    """CLEAR-MOT and velocity accumulators over any number of observers and scans."""

    gt: int = 0
    matches: int = 0
    misses: int = 0
    false_pos: int = 0
    id_switches: int = 0
    dist_sum: float = 0.0
    vel_sq_sum: float = 0.0
    vel_n: int = 0
    static_fp: int = 0
    scans: int = 0
    times_ms: list[float] = field(default_factory=list)
    batch_ms: list[float] = field(default_factory=list)   # per robot, one entry per step

    def merge(self, o: Score) -> None:
        for name in ("gt", "matches", "misses", "false_pos", "id_switches", "dist_sum",
                     "vel_sq_sum", "vel_n", "static_fp", "scans"):
            setattr(self, name, getattr(self, name) + getattr(o, name))
        self.times_ms.extend(o.times_ms)
        self.batch_ms.extend(o.batch_ms)

    def summary(self) -> dict:
        t = np.asarray(self.times_ms) if self.times_ms else np.zeros(1)
        return {
            "mota": round(1.0 - (self.misses + self.false_pos + self.id_switches)
                          / max(self.gt, 1), 4),
            "motp_m": round(self.dist_sum / max(self.matches, 1), 4),
            "id_switches": int(self.id_switches),
            "vel_rmse_mps": round(math.sqrt(self.vel_sq_sum / max(self.vel_n, 1)), 4),
            "static_fp_per_scan": round(self.static_fp / max(self.scans, 1), 5),
            "median_ms": round(float(np.median(t)), 3),
            "p95_ms": round(float(np.percentile(t, 95)), 3),
            "batch_ms": round(float(np.median(self.batch_ms)) if self.batch_ms else 0.0, 3),
        }

    def details(self) -> dict:
        return {"gt": self.gt, "matches": self.matches, "misses": self.misses,
                "false_pos": self.false_pos, "scans": self.scans, "static_fp": self.static_fp}


def visible(poses: np.ndarray, radius: np.ndarray, ranges: np.ndarray, angles: np.ndarray,
            i: int, range_max: float) -> np.ndarray:
    """Indices of the robots that robot ``i`` sees: hit by at least one beam of its
    noise-free scan ``ranges`` (which also puts them within range_max)."""
    hit = ranges < range_max
    if not np.any(hit):
        return np.zeros(0, dtype=np.int64)
    a = poses[i, 2] + angles[hit]
    pts = poses[i, :2] + ranges[hit, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
    d = np.linalg.norm(pts[:, None, :] - poses[None, :, :2], axis=2) - radius[None]
    seen = np.any(np.abs(d) < 1e-3, axis=0)
    seen[i] = False
    return np.flatnonzero(seen)


class Observer:
    """CLEAR-MOT bookkeeping for one observing robot (its previous correspondences)."""

    def __init__(self) -> None:
        self.current: dict[int, int] = {}   # gt robot -> track id matched last scan
        self.last_id: dict[int, int] = {}   # gt robot -> track id of its last match

    def score(self, score: Score, tracks: list, gt_idx: np.ndarray, gt_pos: np.ndarray,
              gt_vel: np.ndarray, all_pos: np.ndarray) -> None:
        score.scans += 1
        score.gt += len(gt_idx)
        ids = [tr.id for tr in tracks]
        pos = np.array([tr.centre for tr in tracks]).reshape(-1, 2)
        if len(tracks):
            d_all = np.linalg.norm(pos[:, None, :] - all_pos[None], axis=2).min(axis=1)
            score.static_fp += int(np.sum(d_all > STATIC_FP_M))
        d = np.linalg.norm(gt_pos[:, None, :] - pos[None], axis=2) if len(tracks) else \
            np.zeros((len(gt_idx), 0))
        pairs: dict[int, int] = {}       # gt row -> track column
        used: set[int] = set()
        for g, j in enumerate(gt_idx.tolist()):
            tid = self.current.get(j)
            if tid is not None and tid in ids:
                k = ids.index(tid)
                if k not in used and d[g, k] <= MATCH_GATE_M:
                    pairs[g] = k
                    used.add(k)
        rest_g = [g for g in range(len(gt_idx)) if g not in pairs]
        rest_t = [k for k in range(len(tracks)) if k not in used]
        if rest_g and rest_t:
            sub = d[np.ix_(rest_g, rest_t)]
            rows, cols = linear_sum_assignment(np.where(sub <= MATCH_GATE_M, sub, 1e6))
            for r, c in zip(rows, cols, strict=True):
                if sub[r, c] <= MATCH_GATE_M:
                    pairs[rest_g[r]] = rest_t[c]
        self.current = {}
        for g, k in pairs.items():
            j = int(gt_idx[g])
            tid = ids[k]
            if j in self.last_id and self.last_id[j] != tid:
                score.id_switches += 1
            self.last_id[j] = tid
            self.current[j] = tid
            score.dist_sum += float(d[g, k])
            if tracks[k].age_s >= VEL_MIN_AGE_S:
                score.vel_sq_sum += float(np.sum((tracks[k].velocity - gt_vel[g]) ** 2))
                score.vel_n += 1
        score.matches += len(pairs)
        score.misses += len(gt_idx) - len(pairs)
        score.false_pos += len(tracks) - len(pairs)


def evaluate(name: str, agents: int, seed: int, steps: int,
             params: TrackerParams | None = None, use_map: bool = True) -> Score:
    """Run one scenario for ``steps`` control periods and score every robot's tracker."""
    sc = load_scenario(name, agents=agents, seed=seed)
    w = World(sc, seed=seed, noise=True)
    spec = w.lidar_specs[0]
    a0, inc, _ = beam_layout(spec)
    angles = beam_angles(spec)
    params = params or load_params()
    trackers = [Tracker(params) for _ in range(w.n)]
    batch = TrackerBatch(w.n, params) if use_map else None   # needs the map
    if use_map:
        gm = occupancy_grid(sc.geometry, resolution=0.05, margin=MAP_MARGIN_M)
        shared = MapBackground(gm.data, gm.resolution, gm.origin,
                               params.background.occupied_threshold)
        for tr in trackers:
            tr.set_map(shared)
        batch.set_map(shared)
    observers = [Observer() for _ in range(w.n)]
    score = Score()
    for _ in range(steps):
        obs = w.observe()
        truth = w.scan()
        gt_vel = w.world_velocities
        if batch is not None:
            t0 = time.perf_counter()
            batch.step(obs.time, Scan(np.asarray(obs.scans, dtype=float), float(a0), float(inc),
                                      float(spec.range_min), float(spec.range_max)),
                       obs.poses, obs.velocities)
            score.batch_ms.append(1e3 * (time.perf_counter() - t0) / w.n)
        for i in range(w.n):
            t0 = time.perf_counter()
            scan = make_scan(obs.scans[i], a0, inc, spec.range_min, spec.range_max)
            res = trackers[i].step(obs.time, scan, obs.poses[i], obs.velocities[i])
            score.times_ms.append(1e3 * (time.perf_counter() - t0))
            gt = visible(w.poses, w.radius, truth[i], angles, i, spec.range_max)
            others = np.delete(np.arange(w.n), i)
            observers[i].score(score, res.tracks, gt, w.poses[gt, :2], gt_vel[gt],
                               w.poses[others, :2])
        if w.done:
            break
        w.step(goal_seeking(obs.poses, w.goals, obs.scans, angles, w.params.robot))
    return score


def run(long: bool = False, steps: int | None = None, seeds: int | None = None,
        per_scenario: bool = False) -> dict:
    """The ``tracker`` section of giant_bench: {"tracker": {mota, motp_m, ...}}."""
    steps = steps or (LONG_STEPS if long else DEFAULT_STEPS)
    seeds = seeds or (LONG_SEEDS if long else DEFAULT_SEEDS)
    total = Score()
    parts = {}
    for name, agents in SCENARIOS:
        s = Score()
        for seed in range(seeds):
            s.merge(evaluate(name, agents, seed, steps))
        parts[f"{name}_{agents}"] = {**s.summary(), **s.details()}
        total.merge(s)
    out = total.summary()
    if per_scenario:
        out["scenarios"] = parts
    return {"tracker": out}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--long", action="store_true",
                    help=f"{LONG_STEPS} steps x {LONG_SEEDS} seeds per scenario")
    ap.add_argument("--steps", type=int, help="control steps per scenario")
    ap.add_argument("--seeds", type=int, help="seeds per scenario")
    ap.add_argument("--per-scenario", action="store_true", help="add per-scenario figures")
    args = ap.parse_args(argv)
    print(json.dumps(run(args.long, args.steps, args.seeds, args.per_scenario), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
