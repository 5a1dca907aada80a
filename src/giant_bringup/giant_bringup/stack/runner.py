"""The bringup runner: the whole stack as separate processes over DDS, episode by episode.

Per episode the runner

1. starts ``sim_node`` (paused at step 0, holding at the episode's end) and the planner,
   tracker and local_nav children (:mod:`.layout`), each in its own process group, with
   ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``;
2. waits until every node is ready -- the simulator's ``/episode_status``, every robot's
   plan, local_nav_node's ``/diagnostics`` saying that each robot has goal, plan and
   odometry and that its scan, tracked_clusters and cmd_vel topics are matched, the
   trackers' scan subscriptions discovered -- then calls ``/sim_node/start``;
3. supervises: a child that dies is reported (which, when, how) and either respawned
   (``respawn.enabled``; not sim_node, whose death ends the world) or ends the run;
4. when the simulator holds (every robot arrived or collided, or the time limit), scores
   the episode from ``/episode_status`` with giant_eval's definitions (:mod:`.results`),
   stops every child (SIGINT, SIGTERM, SIGKILL; :mod:`.processes`) and writes the results.

Every episode gets fresh processes: the planner's, tracker's and policy's state (tracks,
scan history, goal hysteresis) starts clean exactly as in the in-process evaluation, and a
broken episode cannot poison the next. Starting the children costs about a second.

Use :class:`Bringup` from Python (the CLI in :mod:`.cli` is a thin wrapper)::

    cfg = load_config(overrides={"scenario": "doorway_eval", "agents": 5, "episodes": 3})
    with Bringup(cfg) as b:
        run = b.run()                  # all episodes, results written; run.exit_code

or one episode at a time (``launch`` / ``wait_ready`` / ``begin`` / ``wait_done`` /
``stop``), e.g. to measure the running system from your own node between ``begin`` and
``wait_done``. :meth:`Bringup.request_stop` (from a signal handler) makes every wait raise
:class:`StopRequestedError`; the children are stopped in any case by :meth:`stop` / ``close``.
"""

from __future__ import annotations

import enum
import json
import os
import re
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from giant_common.atomic import write_text
from giant_local_nav.models import ModelError, resolve_model
from giant_sim.scenarios import ScenarioError, load_scenario

from giant_bringup.stack import results as res
from giant_bringup.stack.config import BringupConfig
from giant_bringup.stack.layout import SIM, ChildSpec, child_specs, params_document
from giant_bringup.stack.processes import Child, describe_status, find_executable, stop_children
from giant_common.config import ConfigError

POLL_S = 0.05
"""Supervision period of the main loop (children, signals, readiness, episode end)."""


class ExitCode(enum.IntEnum):
    """Exit status of ``giant_bringup`` (README "Bringup")."""

    OK = 0                  # every episode ran to its end
    INTERNAL = 1            # an unexpected error in the runner itself
    CONFIG = 2              # bad configuration or command line (nothing was started)
    STARTUP = 3             # a child exited before its episode began, or not ready in time
    CHILD_DIED = 4          # a child died during an episode (no respawn, or out of restarts)
    EPISODE_TIMEOUT = 5     # an episode did not end within timeouts.episode_s
    SIGINT = 128 + signal.SIGINT      # 130: Ctrl-C
    SIGTERM = 128 + signal.SIGTERM    # 143


class BringupError(RuntimeError):
    """A failure with the exit code that reports it."""

    def __init__(self, code: ExitCode, message: str) -> None:
        super().__init__(message)
        self.code = code


class StopRequestedError(BringupError):
    """SIGINT / SIGTERM arrived (``request_stop``)."""

    def __init__(self, signum: int) -> None:
        name = signal.Signals(signum).name
        super().__init__(ExitCode(128 + signum), f"interrupted by {name}")
        self.signum = signum


@dataclass
class ChildEvent:
    """Something that happened to a child: it died, was respawned or was stopped."""

    t_s: float          # seconds since the run started
    episode: int
    child: str
    pid: int | None
    event: str          # died | respawned | stopped
    detail: str
    sim_time_s: float | None = None

    def to_dict(self) -> dict:
        return {"t_s": round(self.t_s, 3), "episode": self.episode, "child": self.child,
                "pid": self.pid, "event": self.event, "detail": self.detail,
                "sim_time_s": self.sim_time_s}


@dataclass
class RunResult:
    """What ``Bringup.run`` did."""

    exit_code: ExitCode
    reason: str
    episodes: list[res.EpisodeResult]
    metrics: dict
    events: list[ChildEvent] = field(default_factory=list)
    files: dict = field(default_factory=dict)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")


class Bringup:
    """Bring up, run and tear down episodes of ``cfg`` (see the module docstring)."""

    def __init__(self, cfg: BringupConfig, *, env: dict[str, str] | None = None,
                 echo=None) -> None:
        self.cfg = cfg
        self.echo = echo or (lambda text: print(f"giant_bringup: {text}", file=sys.stderr,
                                                flush=True))
        try:
            self.scenario0 = load_scenario(cfg.scenario, agents=cfg.agents or None,
                                           seed=cfg.seed)
            if cfg.model:
                resolve_model(cfg.model, cfg.variant)
            self.executables = {s.kind.executable: find_executable(s.kind.package,
                                                                   s.kind.executable)
                                for s in child_specs(cfg, self.scenario0.n, cfg.seed)}
        except (ConfigError, ScenarioError, ModelError, FileNotFoundError) as e:
            raise BringupError(ExitCode.CONFIG, str(e)) from e
        self.n = self.scenario0.n
        self.robots = [f"robot_{i}" for i in range(self.n)]
        self.env = dict(os.environ)
        self.env.update(env or {})
        self.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"   # one host: loopback only
        self.env.setdefault("PYTHONUNBUFFERED", "1")
        from giant_common.config import config_dir
        self.env["GIANT_CONFIG_DIR"] = str(config_dir())   # every child reads the same YAML
        # This process's own participant must stay on loopback too (read at rclpy.init).
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        domain = self.env.get("ROS_DOMAIN_ID", "")
        self.domain_id = int(domain) if domain.strip().isdigit() else None
        self.out = cfg.output
        self.t0 = time.monotonic()
        self.children: list[Child] = []
        self.events: list[ChildEvent] = []
        self.episode_index = -1
        self.scenario = self.scenario0
        self.watch = None
        self._monitor = None
        self._signal: int | None = None
        self._phase = "idle"        # idle | starting | running
        self._respawn_due: dict[str, float] = {}
        self._lost: dict[str, str] = {}   # children lost for good this episode (keep_running)
        self.lost_children: list[str] = []   # every loss of the run, for the exit status
        self._recorder = None

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> Bringup:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def monitor(self):
        if self._monitor is None:
            from giant_bringup.stack.monitor import Monitor  # rclpy only once something runs
            self._monitor = Monitor(self.domain_id)
        return self._monitor

    def request_stop(self, signum: int = signal.SIGINT) -> None:
        """Ask every wait to end with :class:`StopRequestedError` (safe in a signal handler)."""
        if self._signal is None:
            self._signal = signum

    def close(self) -> None:
        """Stop every child (and the recorder) and the monitor; idempotent."""
        self.stop()
        self._release_watch()
        self.stop_recording()
        if self._monitor is not None:
            self._monitor.close()
            self._monitor = None

    # ------------------------------------------------------------------ recording
    def start_recording(self, path: str | Path) -> None:
        """Record every topic to an MCAP file with giant_bringup.record (a child process)."""
        try:
            from giant_bringup.record import start_recorder
        except ImportError as e:
            raise BringupError(ExitCode.CONFIG, f"--record: recording is not available ({e})"
                               ) from e
        log = self.out / "logs" / "giant_record.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        self._recorder = start_recorder(path, env=self.env, log=log)
        try:
            self._recorder.wait_started()
        except Exception as e:
            raise BringupError(ExitCode.STARTUP, f"--record {path}: {e}") from e
        self.echo(f"recording every topic to {path}")

    def stop_recording(self) -> None:
        if self._recorder is not None:
            rec, self._recorder = self._recorder, None
            code = rec.stop()
            self.echo(f"recording stopped ({describe_status(code)}): {rec.path}")

    # ------------------------------------------------------------------ one episode
    def launch(self, index: int) -> list[Child]:
        """Start the children of episode ``index`` (seed ``cfg.seed + index``)."""
        if self.children:
            raise RuntimeError("launch: the previous episode's children are still running")
        if self._signal is not None:     # asked to stop between episodes: start nothing
            raise StopRequestedError(self._signal)
        self.episode_index = index
        seed = self.cfg.seed + index
        try:
            self.scenario = load_scenario(self.cfg.scenario, agents=self.n, seed=seed)
        except ScenarioError as e:
            raise BringupError(ExitCode.CONFIG, str(e)) from e
        specs = child_specs(self.cfg, self.n, seed)
        per_robot_scan_readers = 1 + (self.cfg.neighbours == "tracker")   # local_nav, tracker
        self.watch = self.monitor.watch(self.robots, scan_subscribers=per_robot_scan_readers)
        logs = self.out / "logs" / f"ep{index:03d}"
        self.children = [self._child(s, logs) for s in specs]
        self._phase = "starting"
        self._respawn_due.clear()
        self._lost.clear()
        for c in self.children:
            c.start()
        self._write_children()
        self.echo(f"episode {index} (seed {seed}): started {len(self.children)} processes "
                  f"({'per package' if self.cfg.per_package(self.n) else 'per robot'}, "
                  f"{self.n} robots, clock {self.cfg.clock}); logs in {logs}")
        return self.children

    def _child(self, spec: ChildSpec, logs: Path) -> Child:
        params = logs / "params" / f"{_safe(spec.name)}.yaml"
        write_text(params, params_document(spec))
        cmd = [self.executables[spec.kind.executable], *spec.ros_args(str(params))]
        return Child(spec.name, cmd, self.env, logs / f"{_safe(spec.name)}.log", spec=spec)

    def _write_children(self) -> None:
        """``logs/children.json``: who runs now (pids = process groups), for tools and tests."""
        doc = {"runner_pid": os.getpid(), "episode": self.episode_index,
               "children": [{"name": c.name, "pid": c.pid, "pgid": c.pid,
                             "role": c.spec.kind.role,
                             "restarts": c.restarts, "log": str(c.log_path)}
                            for c in self.children]}
        write_text(self.out / "logs" / "children.json", json.dumps(doc, indent=2) + "\n")

    def wait_ready(self) -> float:
        """Block until every node is ready; seconds it took. BringupError(STARTUP) if a
        child exits first or ``timeouts.ready_s`` passes (naming what was missing)."""
        start = time.monotonic()
        deadline = start + self.cfg.timeouts.ready_s
        missing: dict[str, str] = {}
        while True:
            self._supervise()
            missing = self.watch.unready()
            if not missing:
                return time.monotonic() - start
            if time.monotonic() > deadline:
                shown = "; ".join(f"{k}: {v}" for k, v in list(missing.items())[:8])
                raise BringupError(ExitCode.STARTUP, f"not ready within "
                                   f"{self.cfg.timeouts.ready_s} s: {shown}")
            time.sleep(POLL_S)

    def begin(self) -> None:
        """Start the episode (the simulator's ~/start)."""
        self._supervise()
        try:
            self.watch.call_start(self.cfg.timeouts.start_call_s)
        except RuntimeError as e:
            raise BringupError(ExitCode.STARTUP, str(e)) from e
        self._phase = "running"

    def wait_done(self):
        """Block until the simulator holds at the episode's end; its final EpisodeStatus."""
        deadline = time.monotonic() + self.cfg.timeouts.episode_s
        while True:
            self._supervise()
            s = self.watch.status()
            if s is not None and s.held:
                return s
            if time.monotonic() > deadline:
                raise BringupError(ExitCode.EPISODE_TIMEOUT, f"episode {self.episode_index} "
                                   f"did not end within {self.cfg.timeouts.episode_s} s "
                                   f"(sim time {s.time if s else 0.0:.1f} s)")
            time.sleep(POLL_S)

    def stop(self) -> None:
        """Stop every child of the current episode (all gone within 5 s) and forget them."""
        if not self.children:
            return
        self._phase = "stopping"
        for c in self.children:
            c.poll()
        t0 = time.monotonic()
        stop_children(self.children, self.cfg.timeouts.stop_sigint_s,
                      self.cfg.timeouts.stop_sigterm_s)
        left = [(c.name, c.leftovers()) for c in self.children if c.leftovers()]
        how = sorted({c.stopped_by for c in self.children if c.stopped_by})
        self.echo(f"stopped {len(self.children)} processes in {time.monotonic() - t0:.2f} s "
                  f"({', '.join(how) or 'all had exited'})")
        for c in self.children:
            if c.stopped_by == "SIGKILL":
                self._event(c, "stopped", f"did not stop on SIGINT/SIGTERM: {c.stopped_by}")
        if left:   # cannot happen short of an unkillable process; say so loudly
            self.echo(f"WARNING: processes left after SIGKILL: {left}")
        self.children = []
        self._phase = "idle"

    def _release_watch(self) -> None:
        if self.watch is not None and self._monitor is not None:
            self._monitor.release(self.watch)
        self.watch = None

    # ------------------------------------------------------------------ supervision
    def _event(self, c: Child, event: str, detail: str) -> None:
        s = self.watch.status() if self.watch is not None else None
        ev = ChildEvent(time.monotonic() - self.t0, self.episode_index, c.name, c.pid, event,
                        detail, None if s is None else round(s.time, 3))
        self.events.append(ev)
        sim = f", sim time {ev.sim_time_s:.1f} s" if ev.sim_time_s is not None else ""
        self.echo(f"{c.name} (pid {c.pid}) {event} at {ev.t_s:.1f} s (episode "
                  f"{self.episode_index}{sim}): {detail}")

    def _supervise(self) -> None:
        """One supervision pass: signals, dead children, due respawns."""
        if self._signal is not None:
            raise StopRequestedError(self._signal)
        now = time.monotonic()
        for c in self.children:
            if c.name in self._respawn_due:
                if now >= self._respawn_due[c.name]:
                    del self._respawn_due[c.name]
                    c.restarts += 1
                    c.start()
                    self._write_children()     # before the report: whoever reads it sees the pid
                    self._event(c, "respawned", f"restart {c.restarts} of "
                                f"{self.cfg.respawn.max_restarts}; log {c.log_path}")
                continue
            if c.name in self._lost:
                continue
            code = c.poll()
            if code is None:
                continue
            spec: ChildSpec = c.spec
            detail = f"{describe_status(code)} after {c.exited_wall - c.started_wall:.1f} s; " \
                     f"log {c.log_path}"
            can = (self.cfg.respawn.enabled and self._phase == "running" and spec.respawnable
                   and c.restarts < self.cfg.respawn.max_restarts)
            self._event(c, "died", detail + ("; respawning" if can else ""))
            if can:
                self._respawn_due[c.name] = now + self.cfg.respawn.delay_s
                continue
            if (self._phase == "running" and self.cfg.respawn.keep_running
                    and spec.kind.role != SIM):
                self._lost[c.name] = describe_status(code)
                self.lost_children.append(f"{c.name} (episode {self.episode_index}): "
                                          f"{describe_status(code)}")
                self.echo(f"{c.name} lost for good: its robots stop (cmd_vel watchdog), the "
                          "others go on (respawn.keep_running)")
                continue
            if self._phase == "running":
                why = ("the simulator holds the world: it cannot be respawned"
                       if spec.kind.role == SIM else
                       "respawn disabled" if not self.cfg.respawn.enabled else
                       f"out of restarts ({self.cfg.respawn.max_restarts})")
                raise BringupError(ExitCode.CHILD_DIED, f"{c.name} died during episode "
                                   f"{self.episode_index}: {describe_status(code)} ({why})")
            raise BringupError(ExitCode.STARTUP, f"{c.name} exited before episode "
                               f"{self.episode_index} began: {describe_status(code)}; see "
                               f"{c.log_path}")

    # ------------------------------------------------------------------ whole runs
    def run_episode(self, index: int) -> res.EpisodeResult:
        """Launch, wait until ready, start, run to the end, score and stop one episode.

        On failure or interruption the children are stopped, the partial result is kept in
        ``self.last_result`` (outcome interrupted / failed) and the error is raised."""
        seed = self.cfg.seed + index
        result = self.last_result = res.EpisodeResult(index, seed)
        t_start = time.monotonic()
        try:
            self.launch(index)
            result.ready_s = self.wait_ready()
            self.begin()
            self.echo(f"episode {index}: ready in {result.ready_s:.1f} s; running")
            self.wait_done()
            result.outcome = res.COMPLETE
        except StopRequestedError as e:
            result.outcome, result.error = res.INTERRUPTED, str(e)
            raise
        except BringupError as e:
            result.outcome, result.error = res.FAILED, str(e)
            raise
        finally:
            result.wall_s = time.monotonic() - t_start
            self._collect(result)
            self.stop()
            self._release_watch()
        return result

    def _collect(self, result: res.EpisodeResult) -> None:
        """Score whatever the episode reached (also when it was cut short)."""
        if self.watch is None:
            return
        final = self.watch.status()
        result.final = final
        result.trajectory, result.statuses = self.watch.trajectory()
        result.plans = self.watch.plan_list()
        if final is not None and final.steps > 0:
            result.records = res.score(final, self.scenario, self.cfg.max_time_s)
            result.summary = res.aggregate(result.records)
            result.goal_distance = np.hypot(*(final.poses[:, :2] - self.scenario.goals).T)

    def run(self) -> RunResult:
        """Every episode of the config, results written after each; never raises for a
        failure of the system under test (the exit code says what happened)."""
        cfg, episodes = self.cfg, []
        code, reason = ExitCode.OK, "all episodes ran to their end"
        try:
            if cfg.record:
                self.start_recording(cfg.record)
            for k in range(cfg.episodes):
                try:
                    episodes.append(self.run_episode(k))
                finally:
                    if self.last_result not in episodes:
                        episodes.append(self.last_result)
                e = episodes[-1]
                self.echo(f"episode {k}: " + ", ".join(
                    f"{m} {e.summary[m]:.2f}" for m in ("success_rate", "collision_rate",
                                                        "stuck_rate") if m in e.summary)
                    + f" (sim {e.final.time if e.final else 0:.1f} s in {e.wall_s:.1f} s "
                    f"wall, {e.final.lockstep_timeouts if e.final else 0} lockstep timeouts)")
                self._write(episodes, None, "running")
        except BringupError as e:
            code, reason = e.code, str(e)
            self.echo(f"stopping: {reason}")
        finally:
            self.close()
        if code == ExitCode.OK and self.lost_children:
            code, reason = ExitCode.CHILD_DIED, ("children died and were not restarted "
                                                 "(the episodes went on without them): "
                                                 + "; ".join(self.lost_children))
        files = self._write(episodes, code, reason, final=True)
        return RunResult(code, reason, episodes, res.summary_of(episodes), list(self.events),
                         files)

    def _write(self, episodes: list[res.EpisodeResult], code: ExitCode | None, reason: str,
               final: bool = False) -> dict:
        """``<output>/<name>.json`` (and at the end the pictures), atomically."""
        cfg, files = self.cfg, {}
        base = self.out / cfg.output_name
        if final and episodes and episodes[0].trajectory is not None:
            sc0 = load_scenario(cfg.scenario, agents=self.n, seed=episodes[0].seed)
            try:
                files.update(res.render(episodes[0], sc0,
                                        base.with_suffix(".png") if cfg.render.png else None,
                                        base.with_suffix(".gif") if cfg.render.gif else None))
                if cfg.render.every_episode:
                    for e in episodes[1:]:
                        sc = load_scenario(cfg.scenario, agents=self.n, seed=e.seed)
                        res.render(e, sc, self.out / "episodes" / f"ep{e.index:03d}.png", None)
            except Exception as e:  # noqa: BLE001 - a picture must not lose the metrics
                self.echo(f"WARNING: rendering failed: {type(e).__name__}: {e}")
        doc = {
            "tool": "giant_bringup", "status": "finished" if final else "running",
            "exit_code": None if code is None else int(code), "exit_reason": reason,
            "method": cfg.variant, "scenario": cfg.scenario, "agents": self.n,
            "seed": cfg.seed, "clock": cfg.clock,
            "grouping": "per_package" if cfg.per_package(self.n) else "per_robot",
            "neighbours": cfg.neighbours, "metrics": res.summary_of(episodes),
            "episodes": [e.to_dict() for e in episodes], "events": [
                ev.to_dict() for ev in self.events], "files": files, "config": cfg.to_dict()}
        files["results"] = str(res.write_results(base.with_suffix(".json"), doc))
        return files
