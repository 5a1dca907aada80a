"""``giant_topic``: watch topics live on the PyPI wheels, which have no ``ros2`` CLI.

``giant_topic list [-t]``, ``giant_topic info TOPIC [-v]``, ``giant_topic echo TOPIC [--once]
[--field a.b] [--no-arr] [--flow-style]`` and ``giant_topic hz TOPIC`` behave like their
``ros2 topic`` namesakes (same output format), so what a user learns here carries over to a
full ROS install where ``ros2 topic echo /robot_0/cmd_vel`` works the same. The subscription
QoS follows the publishers (best effort for a sensor-data scan, transient local for /map).
``list`` and ``info`` first listen to discovery until the graph has settled (see
:func:`_listen`, config/record.yaml), so that they answer as ``ros2 topic`` does with its
daemon; ``echo`` and ``hz`` wait for the topic to appear. Once the answer is out, a DDS
teardown that stalls cannot hold the terminal (see :func:`_teardown`).
"""

from __future__ import annotations

import argparse
import contextlib
import faulthandler
import math
import sys
import time
from collections import deque

from giant_bringup.msg_yaml import field_of, to_yaml
from giant_bringup.msgdefs import MessageTypeError, import_type
from giant_bringup.ros_graph import (
    TopicToolParams,
    absolute,
    adapted_qos,
    graph_snapshot,
    topic_tool_params,
)


class ToolError(RuntimeError):
    """A failure to report to the user (exit status 1)."""


_created: list = []     # (node, executor) of this invocation, destroyed by _teardown


def _node(name: str):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    rclpy.init()
    node = rclpy.create_node(name, start_parameter_services=False)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    _created.append((node, executor))
    return node, executor


def _teardown(timeout_s: float) -> None:
    """Flush the answer, then destroy the node and the DDS participant under a watchdog.

    A Fast DDS participant's deletion can stall on a loaded host, long after the answer was
    printed, and nothing the tool still has to do needs DDS. So once the output is flushed,
    faulthandler's watchdog -- a C thread that needs no GIL, which a stalled native call
    may hold -- is armed for the rest of the process's life, interpreter exit included:
    after ``timeout_s`` it prints every thread's stack to stderr and exits with status 1.
    """
    import rclpy

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(BrokenPipeError, ValueError):  # closed: nothing to deliver
            stream.flush()
    faulthandler.dump_traceback_later(timeout_s, exit=True)
    while _created:
        node, executor = _created.pop()
        executor.shutdown(timeout_sec=0)
        node.destroy_node()
    rclpy.try_shutdown()


def _listen(node, executor, p: TopicToolParams, seconds: float | None = None) -> None:
    """Listen to discovery: ``seconds`` if given, else until the graph has settled.

    No DDS event says that discovery is complete, and the answer must be the one the ros2
    daemon gives, which has been listening all along. Fast DDS announces every participant
    every 3 s, and a newcomer is not always answered at once (on a loaded host the first
    word from a running participant came up to 3.2 s late), so the graph counts as settled
    once the tool has listened ``discovery_min_s`` -- every participant that was up has been
    heard -- and nothing in it (node names, topics, types, endpoint counts) has changed for
    ``discovery_quiet_s``: a participant's endpoints and node names follow its announcement.
    ``discovery_timeout_s`` bounds a graph that never stops changing.
    """
    start = time.monotonic()
    end = start + (seconds if seconds is not None else p.discovery_timeout_s)
    seen, changed = None, start
    while (now := time.monotonic()) < end:
        if seconds is None:
            snapshot = graph_snapshot(node)
            if snapshot != seen:
                seen, changed = snapshot, now
            elif now - start >= p.discovery_min_s and now - changed >= p.discovery_quiet_s:
                return
        executor.spin_once(timeout_sec=min(0.05, max(end - now, 0.0)))


def _subscription_qos(node, executor, topic: str, depth: int, timeout: float | None):
    """(type name, QoS) once ``topic`` has a publisher; ToolError after ``timeout`` s."""
    start = time.monotonic()
    while True:
        types = dict(node.get_topic_names_and_types()).get(topic, [])
        qos = adapted_qos(node, topic, depth) if types else None
        if qos is not None:
            return types[0], qos
        if timeout is not None and time.monotonic() - start > timeout:
            raise ToolError(f"{topic}: no publisher within {timeout} s"
                            + (f" (known type {types[0]})" if types else ""))
        executor.spin_once(timeout_sec=0.1)


def _visible(node, include_hidden: bool) -> list[tuple[str, list[str]]]:
    """The graph's topics, sorted, without the hidden ones (a ``_`` name part) unless asked."""
    from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

    return sorted((name, types) for name, types in node.get_topic_names_and_types()
                  if include_hidden or not topic_or_service_is_hidden(name))


def cmd_list(args, p: TopicToolParams) -> int:
    node, executor = _node("giant_topic_list")
    _listen(node, executor, p, args.spin_time)
    topics = _visible(node, args.include_hidden_topics)
    if args.count_topics:
        print(len(topics))
        return 0
    for name, types in topics:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def cmd_info(args, p: TopicToolParams) -> int:
    node, executor = _node("giant_topic_info")
    topic = absolute(args.topic)
    _listen(node, executor, p)
    types = dict(_visible(node, include_hidden=True)).get(topic)
    if not types:
        raise ToolError(f"Unknown topic '{topic}'")
    end = "\n\n" if args.verbose else "\n"     # ros2 topic info's layout
    print(f"Type: {types[0] if len(types) == 1 else types}", end=end)
    print(f"Publisher count: {node.count_publishers(topic)}", end=end)
    if args.verbose:
        for info in node.get_publishers_info_by_topic(topic):
            print(info, end=end)
    print(f"Subscription count: {node.count_subscribers(topic)}", end=end)
    if args.verbose:
        for info in node.get_subscriptions_info_by_topic(topic):
            print(info, end=end)
    return 0


def cmd_echo(args, p: TopicToolParams) -> int:
    node, executor = _node("giant_topic_echo")
    topic = absolute(args.topic)
    if args.type:
        import_type(args.type)             # a typo in the type is an error before waiting
    type_name, qos = _subscription_qos(node, executor, topic, p.queue_depth, args.timeout)
    if args.type and args.type.replace("/msg/", "/") != type_name.replace("/msg/", "/"):
        raise ToolError(f"{topic} has type {type_name}, not {args.type}")
    truncate = None if args.full_length else (args.truncate_length or p.truncate_length)
    received = []

    def on_msg(msg) -> None:
        value = field_of(msg, args.field) if args.field else msg
        print(to_yaml(value, truncate, args.no_arr, args.no_str, args.flow_style))
        print("---", flush=True)
        received.append(1)

    node.create_subscription(import_type(type_name), topic, on_msg, qos)
    start = time.monotonic()
    while not (args.once and received):
        if args.once and args.timeout is not None and time.monotonic() - start > args.timeout:
            raise ToolError(f"{topic}: no message within {args.timeout} s")
        executor.spin_once(timeout_sec=0.1)
    return 0


class RateWindow:
    """Receive-time statistics of ``ros2 topic hz`` over the last ``window`` intervals."""

    def __init__(self, window: int) -> None:
        self.intervals: deque[float] = deque(maxlen=window)
        self.last: float | None = None
        self.new = 0

    def add(self, t: float) -> None:
        if self.last is not None:
            self.intervals.append(t - self.last)
        self.last = t
        self.new += 1

    def report(self) -> str:
        if self.new == 0 or not self.intervals:
            return "no new messages"
        self.new = 0
        n = len(self.intervals)
        mean = sum(self.intervals) / n
        std = math.sqrt(sum((x - mean) ** 2 for x in self.intervals) / n)
        rate = 1.0 / mean if mean > 0 else 0.0
        return (f"average rate: {rate:.3f}\n\tmin: {min(self.intervals):.3f}s max: "
                f"{max(self.intervals):.3f}s std dev: {std:.5f}s window: {n + 1}")


def cmd_hz(args, p: TopicToolParams) -> int:
    node, executor = _node("giant_topic_hz")
    topic = absolute(args.topic)
    type_name, qos = _subscription_qos(node, executor, topic, p.queue_depth, None)
    stats = RateWindow(args.window or p.hz_window)
    node.create_subscription(import_type(type_name), topic,
                             lambda _data: stats.add(time.monotonic()), qos, raw=True)
    next_print = time.monotonic() + p.hz_print_period_s
    while True:
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() >= next_print:
            print(stats.report(), flush=True)
            next_print += p.hz_print_period_s


def _positive(kind):
    def parse(text: str):
        value = kind(text)
        if not value > 0:
            raise argparse.ArgumentTypeError(f"{text}: must be > 0")
        return value
    return parse


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="giant_topic", description=(
        "List, inspect, echo and time ROS 2 topics (the PyPI wheels' stand-in for "
        "`ros2 topic`; same output)."))
    sub = ap.add_subparsers(dest="verb", required=True)
    ls = sub.add_parser("list", help="topics in the graph")
    ls.add_argument("-t", "--show-types", action="store_true", help="also print each type")
    ls.add_argument("-c", "--count-topics", action="store_true",
                    help="print only the number of topics")
    ls.add_argument("--include-hidden-topics", action="store_true",
                    help="also list hidden topics (a name part starting with '_')")
    ls.add_argument("--spin-time", type=_positive(float), help="seconds of discovery first")
    info = sub.add_parser("info", help="type, publishers and subscribers of a topic")
    info.add_argument("topic")
    info.add_argument("-v", "--verbose", action="store_true", help="every endpoint and its QoS")
    echo = sub.add_parser("echo", help="print messages as YAML")
    echo.add_argument("topic")
    echo.add_argument("type", nargs="?", help="message type (checked against the topic's)")
    echo.add_argument("--once", action="store_true", help="exit after the first message")
    echo.add_argument("--field", help="print only this field, e.g. twist.twist.linear")
    echo.add_argument("--timeout", type=_positive(float), metavar="S",
                      help="give up (exit 1) if no publisher / (with --once) no message in S s")
    echo.add_argument("--truncate-length", type=_positive(int), metavar="N",
                      help="cut arrays and strings after N items (default from config: 128)")
    echo.add_argument("--full-length", action="store_true", help="never cut arrays or strings")
    echo.add_argument("--no-arr", action="store_true", help="print array sizes, not contents")
    echo.add_argument("--no-str", action="store_true", help="print string sizes, not contents")
    echo.add_argument("--flow-style", action="store_true", help="YAML flow style (one line)")
    hz = sub.add_parser("hz", help="print the receive rate of a topic every second")
    hz.add_argument("topic")
    hz.add_argument("-w", "--window", type=_positive(int), help="intervals in the statistics")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from rclpy.executors import ExternalShutdownException

    verbs = {"list": cmd_list, "info": cmd_info, "echo": cmd_echo, "hz": cmd_hz}
    params = None
    try:
        params = topic_tool_params()
        return verbs[args.verb](args, params)
    except (ToolError, MessageTypeError, ValueError) as e:
        print(f"giant_topic {args.verb}: {e}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except BrokenPipeError:                 # `giant_topic echo ... | head`
        return 0
    finally:
        if params is not None:          # else no node was made: nothing to tear down
            _teardown(params.teardown_timeout_s)


if __name__ == "__main__":
    sys.exit(main())
