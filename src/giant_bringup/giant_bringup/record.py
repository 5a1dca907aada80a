"""``giant_record``: every topic of the ROS graph into an MCAP file (Foxglove, ``ros2 bag``).

The recorder polls the graph for topics (``get_topic_names_and_types``) and subscribes to
each new one as soon as it has a publisher, with a QoS adapted to the publishers
(:func:`giant_bringup.ros_graph.adapted_qos`). Subscriptions are raw: the CDR bytes delivered by
DDS are written unchanged, so nothing is deserialised or re-encoded and the file holds
exactly what was on the wire. The file follows the MCAP ``ros2`` profile as rosbag2's MCAP
plugin writes it: one schema per type with encoding ``ros2msg`` and the complete message
definition (:mod:`giant_bringup.msgdefs`), channels with message encoding ``cdr`` and the
publishers' QoS in ``offered_qos_profiles``; ``log_time`` is the reception time and
``publish_time`` the publisher's source timestamp (both system clock, ns).

Writing uses the ``mcap`` package's Writer, the one that mcap-ros2-support's own Writer
wraps: that wrapper only adds encoding of Python objects, which raw recording does not
need. mcap-ros2-support's decoder checks every schema when it is registered, so a schema
that the readers could not parse is reported at once rather than discovered in Foxglove.

Stopping is safe: Ctrl-C or SIGTERM only sets a flag; the recorder then takes the messages
already delivered to it (``drain_timeout_s``), writes the last chunk and the summary, and
renames ``PATH.part`` to ``PATH``. Chunks are closed and written every ``flush_period_s``,
so a recording killed hard (SIGKILL, power loss) leaves ``PATH.part`` with everything but
the last second; ``mcap recover`` rebuilds its index.

Use it standalone (``giant_record run.mcap``), from Python with :func:`start_recorder`
(a child process, e.g. for the bringup runner), or in-process with :class:`McapRecorder` on
a node you spin yourself.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Schema
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory

from giant_bringup.msgdefs import MessageTypeError, full_definition, import_type
from giant_bringup.ros_graph import (
    RecordParams,
    absolute,
    adapted_qos,
    offered_qos_yaml,
    record_params,
)
from giant_common.config import ConfigError

PART_SUFFIX = ".part"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


class RecordError(RuntimeError):
    """The recording could not be started or finished; the message says why."""


@dataclass
class TopicRecord:
    """What was recorded on one topic."""

    type_name: str
    channel_id: int
    count: int = 0
    bytes: int = 0


@dataclass
class RecordSummary:
    """Result of a finished recording."""

    path: Path
    topics: dict[str, TopicRecord] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)   # topic -> reason

    @property
    def messages(self) -> int:
        return sum(t.count for t in self.topics.values())

    def table(self) -> str:
        """A ``ros2 bag info``-like listing (one line per topic)."""
        width = max([len(t) for t in self.topics] + [5])
        lines = [f"{self.path}: {self.messages} messages on {len(self.topics)} topics"]
        for name in sorted(self.topics):
            t = self.topics[name]
            lines.append(f"  {name:<{width}}  {t.count:>7}  {t.type_name}")
        for name, why in sorted(self.skipped.items()):
            lines.append(f"  {name:<{width}}  skipped: {why}")
        return "\n".join(lines)


class McapRecorder:
    """Subscribes to the graph's topics on ``node`` and writes them to ``path`` (MCAP).

    ``topics`` limits the recording to these names (absolute; default: every topic). The
    caller spins ``node``; discovery runs on a timer of that node. Call :meth:`drain` (with
    the executor) and :meth:`close` to finish; only then does ``path`` exist.
    """

    def __init__(self, node, path: str | os.PathLike, topics: list[str] | None = None,
                 params: RecordParams | None = None) -> None:
        self.node = node
        self.params = params or record_params()
        self.path = Path(path)
        if self.path.is_dir():
            raise RecordError(f"{self.path} is a directory: give a file name such as run.mcap")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.part = self.path.with_name(self.path.name + PART_SUFFIX)
        self.only = {absolute(t) for t in topics} if topics else None
        self.summary = RecordSummary(self.path)
        self.received = 0
        self._schemas: dict[str, int] = {}
        self._subs: list = []
        self._closed = False
        self._file = open(self.part, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, chunk_size=self.params.chunk_size_bytes,
                              compression=_COMPRESSION[self.params.compression])
        self._writer.start(profile=Profile.ROS2, library="giant_record (mcap python)")
        self._unflushed = 0
        self._timers = [node.create_timer(self.params.discovery_period_s, self.discover),
                        node.create_timer(self.params.flush_period_s, self._flush)]
        self.discover()

    # ---------------------------------------------------------------- discovery
    def discover(self) -> None:
        """Subscribe to every wanted topic that has appeared (and has a publisher) since."""
        if self._closed:
            return
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.summary.topics or topic in self.summary.skipped:
                continue
            if self.only is not None and topic not in self.only:
                continue
            qos = adapted_qos(self.node, topic, self.params.queue_depth)
            if qos is None:          # only subscribers so far: wait for a publisher's QoS
                continue
            if len(types) != 1:
                self.node.get_logger().warning(f"{topic}: several types {types}; recording "
                                               f"{types[0]} only")
            try:
                self._subscribe(topic, types[0], qos)
            except (MessageTypeError, ValueError) as e:
                self._skip(topic, str(e))

    def _skip(self, topic: str, why: str) -> None:
        self.summary.skipped[topic] = why
        self.node.get_logger().warning(f"{topic}: {why}")

    def _schema_id(self, type_name: str) -> int:
        sid = self._schemas.get(type_name)
        if sid is None:
            text = full_definition(type_name)
            # Parse it the way the readers will; a broken schema fails here, not in Foxglove.
            probe = Schema(id=0, name=type_name, encoding=SchemaEncoding.ROS2, data=text.encode())
            DecoderFactory().decoder_for(MessageEncoding.CDR, probe)
            sid = self._writer.register_schema(type_name, SchemaEncoding.ROS2, text.encode())
            self._schemas[type_name] = sid
        return sid

    def _subscribe(self, topic: str, type_name: str, qos) -> None:
        msg_type = import_type(type_name)
        cid = self._writer.register_channel(
            topic, MessageEncoding.CDR, self._schema_id(type_name),
            metadata={"offered_qos_profiles": offered_qos_yaml(self.node, topic)})
        rec = self.summary.topics[topic] = TopicRecord(type_name, cid)
        self._subs.append(self.node.create_subscription(
            msg_type, topic, lambda data, info: self._on_message(rec, data, info), qos,
            raw=True))
        self.node.get_logger().info(f"recording {topic} ({type_name})")

    # ---------------------------------------------------------------- writing
    def _on_message(self, rec: TopicRecord, data: bytes, info: dict) -> None:
        if self._closed:
            return
        log_time = int(info.get("received_timestamp") or time.time_ns())
        publish_time = int(info.get("source_timestamp") or log_time)
        self._writer.add_message(rec.channel_id, log_time=log_time, data=data,
                                 publish_time=publish_time, sequence=rec.count)
        rec.count += 1
        rec.bytes += len(data)
        self.received += 1
        self._unflushed += 1

    def _flush(self) -> None:
        """Close the current chunk and hand it to the OS: a hard kill loses at most a period."""
        if self._unflushed and not self._closed:
            self._writer.flush()
            self._unflushed = 0

    def drain(self, executor) -> None:
        """Take what DDS has already delivered, until a pass brings nothing (bounded)."""
        deadline = time.monotonic() + self.params.drain_timeout_s
        while time.monotonic() < deadline and self.node.context.ok():
            before = self.received
            executor.spin_once(timeout_sec=0.02)
            if self.received == before:
                break

    def close(self) -> RecordSummary:
        """Finish the MCAP file (last chunk, indexes, summary) and move it to ``path``."""
        if self._closed:
            return self.summary
        self._closed = True
        with contextlib.suppress(Exception):      # the context may already be shut down
            for timer in self._timers:
                timer.cancel()
            for sub in self._subs:
                self.node.destroy_subscription(sub)
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        os.replace(self.part, self.path)
        return self.summary


# -------------------------------------------------------------------- child process API
class RecorderProcess:
    """A ``giant_record`` child process; :meth:`stop` finishes the file and waits for it."""

    def __init__(self, proc: subprocess.Popen, path: Path, log) -> None:
        self.proc, self.path, self._log = proc, path, log

    def running(self) -> bool:
        return self.proc.poll() is None

    def wait_started(self, timeout: float = 30.0) -> None:
        """Return once the file is open (the child is up); RecordError if it died."""
        part = self.path.with_name(self.path.name + PART_SUFFIX)
        deadline = time.monotonic() + timeout
        while not part.exists():
            if self.proc.poll() is not None:
                raise RecordError(f"giant_record exited with status {self.proc.returncode} "
                                  "before it started recording")
            if time.monotonic() > deadline:
                raise RecordError(f"giant_record did not start within {timeout} s")
            time.sleep(0.05)

    def stop(self, timeout: float = 30.0) -> int:
        """SIGINT, then wait for the finished file; SIGKILL only past ``timeout``."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._log is not None:
            self._log.close()
            self._log = None
        return self.proc.returncode


def start_recorder(path: str | os.PathLike, topics: list[str] | None = None,
                   duration_s: float | None = None, env: dict[str, str] | None = None,
                   log: str | os.PathLike | None = None) -> RecorderProcess:
    """Start ``giant_record PATH`` as a child process (its own DDS participant and CPU time).

    ``env`` is added to this process's environment (e.g. ROS_DOMAIN_ID). Start it before
    the nodes and stop it after them, so that it sees every topic from the first message
    to the nodes' last (a topic is recorded from the moment its subscription matched,
    like ``ros2 bag record``; latched topics such as /map are always complete).
    """
    path = Path(path)
    # A .part left by an earlier killed recording to the same path would pass for this
    # recorder having started (wait_started); the new recording overwrites it anyway.
    path.with_name(path.name + PART_SUFFIX).unlink(missing_ok=True)
    args = [sys.executable, "-m", "giant_bringup.record", str(path)]
    if topics:
        args += ["--topics", *topics]
    if duration_s is not None:
        args += ["--duration", str(duration_s)]
    setpriv = shutil.which("setpriv")
    if setpriv:      # SIGTERM (the file is finished) if the starting process dies first
        args = [setpriv, "--pdeathsig", "TERM", "--", *args]
    full_env = dict(os.environ)
    full_env.update(env or {})
    out = open(log, "w") if log else None  # noqa: SIM115 - closed by RecorderProcess.stop
    # Own session: a Ctrl-C in the terminal reaches only the caller, which stops the
    # recorder when it chooses (after the nodes, so that their last messages are in).
    proc = subprocess.Popen(args, env=full_env, stdout=out or subprocess.DEVNULL,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)
    return RecorderProcess(proc, path, out)


# -------------------------------------------------------------------- CLI
def _duration(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"--duration {text}: must be a positive number of s")
    return value


def main(argv: list[str] | None = None) -> int:
    """``giant_record PATH [--topics T ...] [--duration S]``: exit 0 once the file is final."""
    ap = argparse.ArgumentParser(prog="giant_record", description=(
        "Record every topic of the ROS 2 graph (or --topics) to an MCAP file that Foxglove "
        "and `ros2 bag` open. Stops on Ctrl-C, SIGTERM or after --duration."))
    ap.add_argument("path", help="output file, e.g. run.mcap (written as PATH.part until done)")
    ap.add_argument("--topics", nargs="+", metavar="TOPIC", help="record only these topics")
    ap.add_argument("--duration", type=_duration, metavar="S", help="stop after S seconds")
    args, ros_args = ap.parse_known_args(argv)
    if args.path.endswith(PART_SUFFIX):
        ap.error(f"{args.path}: the name must not end in {PART_SUFFIX} (used while writing)")

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()
    # Our own handlers: Ctrl-C must not raise inside a write or shut the context down
    # before the last messages are taken.
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    rclpy.init(args=[sys.argv[0], *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("giant_record")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    code = 0
    recorder = None
    try:
        recorder = McapRecorder(node, args.path, topics=args.topics)
        print(f"giant_record: recording to {recorder.part} (Ctrl-C to stop)", flush=True)
        end = time.monotonic() + args.duration if args.duration else float("inf")
        while not stop.is_set() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
        recorder.drain(executor)
    except (RecordError, ConfigError, OSError) as e:
        print(f"giant_record: error: {e}", file=sys.stderr)
        code = 2
    finally:
        if recorder is not None:
            summary = recorder.close()
            print(summary.table(), flush=True)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
