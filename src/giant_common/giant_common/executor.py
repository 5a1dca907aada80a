"""How every GIANT node spins: rclpy's EventsExecutor where this rclpy has it.

rclpy's default SingleThreadedExecutor rebuilds its wait set in Python before every wait,
over every subscription, timer, service and QoS-event handler of the node (local_nav_node
serving 10 robots has ~50 subscriptions and ~130 event handlers), and a 10-robot step
brings ~40 messages to each node at once. Profiled in ``giant_bench e2e`` (10 robots, this
2-core machine), that machinery was half of local_nav_node's CPU; the EventsExecutor
(C++, ``rclpy.experimental`` in Jazzy's rclpy 7.1) dispatches from an event queue instead.
``giant_bench e2e`` A/B on that machine while it was loaded by other work (load 9-11,
interleaved runs): local_nav CPU 19.9-23.1 -> 10.9-11.1 ms per 100 ms period and
scan-to-cmd_vel p50 31-40 -> 14-17 ms; p99 stayed at 63-90 ms, set by the load. Used by
local_nav_node (the only node in the scan-to-cmd_vel path that serves every robot and
depends on giant_sim; the planner and tracker packages may not import it).

``spin_once`` is always called with a timeout: a blocking ``spin()`` of this experimental
executor stalled the whole stack in a test, the timed loop did not. ``GIANT_EXECUTOR=
single_threaded`` selects rclpy's default executor (to compare, or should the experimental
one misbehave); an rclpy without ``rclpy.experimental`` falls back to it by itself.
"""

from __future__ import annotations

import os

ENV = "GIANT_EXECUTOR"
KINDS = ("events", "single_threaded")
SPIN_TIMEOUT_S = 0.1      # how often the loop checks that the context is still up


def executor_kind() -> str:
    kind = os.environ.get(ENV, "events").strip() or "events"
    if kind not in KINDS:
        raise ValueError(f"{ENV}={kind!r}: must be one of {list(KINDS)}")
    return kind


def make_executor(context):
    """The executor for ``context`` (see the module docstring)."""
    from rclpy.executors import SingleThreadedExecutor

    if executor_kind() == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            pass
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin(node) -> None:
    """``rclpy.spin(node)`` with :func:`make_executor`; returns when the context shuts down
    (Ctrl-C). Exceptions of callbacks propagate as with ``rclpy.spin``."""
    executor = make_executor(node.context)
    executor.add_node(node)
    try:
        while node.context.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    finally:
        executor.shutdown()
