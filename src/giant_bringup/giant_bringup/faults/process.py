"""Process faults in a running bringup: SIGKILL a child mid-episode and see what follows.

:func:`kill_during_episode` runs one episode of a :class:`~giant_bringup.stack.Bringup`
and, from a helper thread, SIGKILLs the named child (its whole process group) once the
simulator's clock has passed ``after_s``. The runner's own supervision (main thread) reports
the death and, with ``respawn.enabled``, restarts the child. Afterwards the episode's true
trajectory (``/episode_status``, every step) tells

* when the robots the victim served stood still (the simulator's cmd_vel watchdog for a
  dead local_nav_node, stale tracked_clusters for a dead tracker_node),
* when they drove again (the respawned child serving them), and
* whether the other robots kept driving meanwhile.

Shared by tests/test_faults_process.py and ``giant_bench faults`` (``kill_recovery_s``).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from giant_common.robot import shared_params
from giant_sim.world import ACTIVE

from giant_bringup.stack import Bringup, BringupConfig, BringupError, ExitCode

STILL_M = 1e-6
"""A robot whose true pose moved less than this in a step stood still (ground truth has no
noise: a stopped robot's pose repeats exactly)."""


@dataclass
class KillReport:
    """What happened around one SIGKILL (times are simulator seconds)."""

    victim: str
    robots: tuple[int, ...]                 # indices of the robots the victim served
    killed_at_s: float | None = None        # sim time of the kill
    died_event: dict | None = None          # the runner's report of the death
    respawned_event: dict | None = None
    stopped_at_s: float | None = None       # first step its robots all stood still
    resumed_at_s: float | None = None       # first step after that one of them drove
    others_moved_m: float = 0.0             # least distance a bystander drove meanwhile
    exit_code: int = 0
    reason: str = ""
    summary: dict = field(default_factory=dict)
    error: str = ""

    @property
    def recovery_s(self) -> float | None:
        """Kill to driving again (sim s; wall s too in real time at factor 1)."""
        if self.resumed_at_s is None or self.killed_at_s is None:
            return None
        return self.resumed_at_s - self.killed_at_s

    def to_dict(self) -> dict:
        return {"victim": self.victim, "robots": list(self.robots),
                "killed_at_s": self.killed_at_s, "stopped_at_s": self.stopped_at_s,
                "resumed_at_s": self.resumed_at_s, "recovery_s": self.recovery_s,
                "others_moved_m": round(self.others_moved_m, 3), "died": self.died_event,
                "respawned": self.respawned_event, "exit_code": self.exit_code,
                "reason": self.reason, "summary": self.summary, "error": self.error}


def _killer(b: Bringup, victim: str, after_s: float, report: KillReport,
            deadline_s: float) -> None:
    """Wait until the episode's clock passes ``after_s``, then SIGKILL ``victim``."""
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        watch = b.watch
        s = watch.status() if watch is not None else None
        if s is not None and not s.paused and s.time >= after_s:
            child = next((c for c in list(b.children) if c.name == victim), None)
            if child is not None and child.pid is not None:
                report.killed_at_s = round(s.time, 3)
                report.robots = tuple(int(ns.rsplit("_", 1)[1])
                                      for ns in child.spec.robots)  # type: ignore[attr-defined]
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(child.pid, signal.SIGKILL)
                return
        time.sleep(0.01)


def _analyse(report: KillReport, poses: np.ndarray, status: np.ndarray, dt: float) -> None:
    """Stop / resume times of the victim's robots and the bystanders' progress."""
    if report.killed_at_s is None or len(poses) < 2 or not report.robots:
        return
    step = np.linalg.norm(np.diff(poses[:, :, :2], axis=0), axis=2)      # (T, N)
    active = status[1:] == ACTIVE
    moving = (step > STILL_M) & active
    k0 = int(round(report.killed_at_s / dt))
    mine = list(report.robots)
    others = [i for i in range(poses.shape[1]) if i not in mine]
    stopped = None
    for k in range(k0, len(step)):
        if not moving[k, mine].any():
            stopped = k
            break
    if stopped is None:
        return
    report.stopped_at_s = round((stopped + 1) * dt, 3)
    resumed = next((k for k in range(stopped, len(step)) if moving[k, mine].any()), None)
    if resumed is not None:
        report.resumed_at_s = round((resumed + 1) * dt, 3)
    end = resumed if resumed is not None else len(step)
    if others:
        report.others_moved_m = float(min(step[k0:end, i].sum() for i in others))


def kill_during_episode(cfg: BringupConfig, victim: str, after_s: float, *,
                        env: dict[str, str] | None = None, echo=None) -> KillReport:
    """Run episode 0 of ``cfg``, SIGKILL child ``victim`` at sim time ``after_s``."""
    report = KillReport(victim, ())
    with Bringup(cfg, env=env, echo=echo) as b:
        t = threading.Thread(target=_killer, args=(b, victim, after_s, report,
                                                   cfg.timeouts.ready_s + cfg.timeouts.episode_s),
                             daemon=True)
        t.start()
        try:
            result = b.run_episode(0)
            if b.lost_children:            # keep_running: the episode went on without it
                report.exit_code = int(ExitCode.CHILD_DIED)
                report.reason = "; ".join(b.lost_children)
        except BringupError as e:
            result = b.last_result
            report.exit_code, report.reason = int(e.code), str(e)
        t.join(timeout=1.0)
        for ev in b.events:
            if ev.child == victim and ev.event == "died" and report.died_event is None:
                report.died_event = ev.to_dict()
            if ev.child == victim and ev.event == "respawned" and report.respawned_event is None:
                report.respawned_event = ev.to_dict()
    report.summary = dict(result.summary)
    report.error = result.error
    if result.trajectory is not None and result.statuses is not None:
        _analyse(report, result.trajectory, result.statuses, shared_params().robot.dt)
    return report
