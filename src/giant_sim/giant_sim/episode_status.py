"""The simulator's ground truth of an episode on ``/episode_status`` (diagnostic_msgs).

sim_node publishes one ``diagnostic_msgs/DiagnosticArray`` per step on ``/episode_status``
(reliable, transient local: a late subscriber gets the latest state at once). It is for
evaluation only, like ``<ns>/ground_truth``: the bringup runner scores episodes from it with
the same definitions as the in-process evaluation (``giant_experiments.evaluation.metrics``).

Only common_interfaces types are used (custom messages do not build from the PyPI wheels),
so the content is key/value strings with a fixed layout:

* ``status[0]``, name ``episode``: ``time``, ``steps``, ``done`` (``true`` once every robot
  arrived or collided or the time limit passed), ``held`` (the simulator stopped stepping),
  ``paused``, ``scenario``, ``seed``, ``robots``, ``lockstep_timeouts`` (steps taken without
  every answer, in lockstep) and ``rejected_commands`` (non-finite cmd_vel).
* ``status[1 + i]``, name ``robot_<i>``: ``status`` (0 active, 1 arrived, 2 collided, as
  ``giant_sim.world``), ``event_time`` (s, ``nan`` while active), ``x``, ``y``, ``yaw`` (true
  pose), ``travel_steps`` (steps it was active for) and ``speed_sum`` (sum of its |v| over
  those steps), ``collided_with``. The two sums give the paper's average speed exactly as
  the in-process harness computes it (mean |v| over the steps travelled).

Floats are written with ``repr`` so that they read back bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

TOPIC = "/episode_status"
EPISODE = "episode"


@dataclass
class EpisodeStatus:
    """One decoded ``/episode_status`` message."""

    time: float
    steps: int
    done: bool
    held: bool
    paused: bool
    scenario: str
    seed: int
    status: np.ndarray                 # (N,) int: ACTIVE / ARRIVED / COLLIDED
    event_time: np.ndarray             # (N,) s, NaN while active
    poses: np.ndarray                  # (N, 3) true x, y, yaw
    travel_steps: np.ndarray           # (N,) int
    speed_sum: np.ndarray              # (N,) m/s summed over travel_steps
    collided_with: list[str] = field(default_factory=list)
    lockstep_timeouts: int = 0
    rejected_commands: int = 0

    @property
    def n(self) -> int:
        return len(self.status)

    def mean_speeds(self) -> np.ndarray:
        """Mean |v| of each robot over the steps it travelled (0 if it never did)."""
        steps = np.maximum(self.travel_steps, 1)
        return np.where(self.travel_steps > 0, self.speed_sum / steps, 0.0)


def _kv(**values) -> list[KeyValue]:
    return [KeyValue(key=k, value=repr(v) if isinstance(v, float) else str(v))
            for k, v in values.items()]


def to_msg(s: EpisodeStatus, stamp=None, hardware_id: str = "sim_node") -> DiagnosticArray:
    """Encode ``s``; ``stamp`` (builtin_interfaces/Time) goes into the header."""
    msg = DiagnosticArray()
    if stamp is not None:
        msg.header.stamp = stamp
    state = "done" if s.done else ("paused" if s.paused else "running")
    ep = DiagnosticStatus(level=DiagnosticStatus.OK, name=EPISODE, message=state,
                          hardware_id=hardware_id)
    ep.values = _kv(time=float(s.time), steps=int(s.steps), done=str(s.done).lower(),
                    held=str(s.held).lower(), paused=str(s.paused).lower(), scenario=s.scenario,
                    seed=int(s.seed), robots=s.n, lockstep_timeouts=int(s.lockstep_timeouts),
                    rejected_commands=int(s.rejected_commands))
    msg.status.append(ep)
    names = {0: "active", 1: "arrived", 2: "collided"}
    for i in range(s.n):
        st = int(s.status[i])
        other = s.collided_with[i] if i < len(s.collided_with) and s.collided_with[i] else ""
        r = DiagnosticStatus(level=DiagnosticStatus.ERROR if st == 2 else DiagnosticStatus.OK,
                             name=f"robot_{i}", hardware_id=hardware_id,
                             message=names.get(st, str(st)) + (f" ({other})" if other else ""))
        r.values = _kv(status=st, event_time=float(s.event_time[i]), x=float(s.poses[i, 0]),
                       y=float(s.poses[i, 1]), yaw=float(s.poses[i, 2]),
                       travel_steps=int(s.travel_steps[i]), speed_sum=float(s.speed_sum[i]),
                       collided_with=other)
        msg.status.append(r)
    return msg


def from_msg(msg: DiagnosticArray) -> EpisodeStatus:
    """Decode a message written by :func:`to_msg`; ValueError naming what is wrong."""
    if not msg.status or msg.status[0].name != EPISODE:
        raise ValueError(f"{TOPIC}: the first status must be named '{EPISODE}'")
    ep = {kv.key: kv.value for kv in msg.status[0].values}
    robots = [{kv.key: kv.value for kv in st.values} for st in msg.status[1:]]
    try:
        n = int(ep["robots"])
        if len(robots) != n:
            raise ValueError(f"{TOPIC}: {len(robots)} robot statuses for robots = {n}")
        return EpisodeStatus(
            time=float(ep["time"]), steps=int(ep["steps"]), done=ep["done"] == "true",
            held=ep["held"] == "true", paused=ep["paused"] == "true", scenario=ep["scenario"],
            seed=int(ep["seed"]),
            status=np.array([int(r["status"]) for r in robots], dtype=np.int8),
            event_time=np.array([float(r["event_time"]) for r in robots]),
            poses=np.array([[float(r["x"]), float(r["y"]), float(r["yaw"])]
                            for r in robots]).reshape(-1, 3),
            travel_steps=np.array([int(r["travel_steps"]) for r in robots], dtype=np.int64),
            speed_sum=np.array([float(r["speed_sum"]) for r in robots]),
            collided_with=[r.get("collided_with", "") for r in robots],
            lockstep_timeouts=int(ep.get("lockstep_timeouts", 0)),
            rejected_commands=int(ep.get("rejected_commands", 0)))
    except KeyError as e:
        raise ValueError(f"{TOPIC}: missing key {e}") from e
