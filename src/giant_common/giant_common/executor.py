"""How every GIANT node spins: rclpy's EventsExecutor where this rclpy has it.

rclpy's default SingleThreadedExecutor rebuilds its wait set in Python before every wait,
over every subscription, timer, service and QoS-event handler of the node; a node serving
many robots has dozens of subscriptions and a multi-robot step brings a burst of messages at
once, so that bookkeeping, not the node's work, dominated its CPU. The EventsExecutor (C++,
``rclpy.experimental`` in Jazzy's rclpy 7.1) dispatches from an event queue instead.
(Measurements: README, "Performance".)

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
