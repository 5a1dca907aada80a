"""Generic access to topics known only by name: discovery, QoS matching, tool settings.

Shared by ``giant_record`` and ``giant_topic``. The subscription QoS is adapted to what the
topic's publishers offer, as rosbag2 and ``ros2 topic echo`` do: reliable only if every
publisher is reliable (a reliable reader never matches a best-effort writer such as a
LaserScan on sensor-data QoS), transient local only if every publisher is (so the latched
``/map`` arrives however late the tool starts).
"""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from giant_common.config import ConfigError, config_dir, ros_parameters

RECORD_FILE = "record.yaml"
COMPRESSIONS = ("zstd", "lz4", "none")


@dataclass(frozen=True)
class RecordParams:
    """``giant_record`` settings (config/record.yaml)."""

    queue_depth: int
    discovery_period_s: float
    chunk_size_bytes: int
    flush_period_s: float
    compression: str
    drain_timeout_s: float

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise ConfigError(f"giant_record.compression = {self.compression!r}: must be one "
                              f"of {list(COMPRESSIONS)}")
        if min(self.queue_depth, self.chunk_size_bytes, self.discovery_period_s,
               self.flush_period_s) <= 0:
            raise ConfigError("giant_record: queue_depth, chunk_size_bytes, discovery_period_s "
                              "and flush_period_s must be positive")


@dataclass(frozen=True)
class TopicToolParams:
    """``giant_topic`` settings (config/record.yaml)."""

    queue_depth: int
    discovery_min_s: float
    discovery_quiet_s: float
    discovery_timeout_s: float
    truncate_length: int
    hz_window: int
    hz_print_period_s: float
    teardown_timeout_s: float


def _block(node: str, cls: type):
    path = config_dir() / RECORD_FILE
    block = ros_parameters(path, node)
    try:
        return cls(**block)
    except TypeError as e:
        raise ConfigError(f"{path}: '{node}' block: {e}") from e


def record_params() -> RecordParams:
    return _block("giant_record", RecordParams)


def topic_tool_params() -> TopicToolParams:
    return _block("giant_topic", TopicToolParams)


def graph_snapshot(node: Node) -> tuple:
    """What ``ros2 topic list`` / ``info`` can report, as one comparable value: the node
    names, the topics with their types and each topic's publisher and subscriber counts."""
    topics = sorted((name, tuple(types)) for name, types in node.get_topic_names_and_types())
    return (tuple(sorted(node.get_node_names_and_namespaces())),
            tuple((name, types, node.count_publishers(name), node.count_subscribers(name))
                  for name, types in topics))


def absolute(topic: str) -> str:
    """Topic names given on the command line are taken from the root namespace."""
    return topic if topic.startswith("/") else "/" + topic


def adapted_qos(node: Node, topic: str, depth: int) -> QoSProfile | None:
    """A subscription QoS every current publisher of ``topic`` matches; None if none yet."""
    infos = node.get_publishers_info_by_topic(topic)
    if not infos:
        return None
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _rmw_time(duration) -> dict:
    ns = int(duration.nanoseconds)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def offered_qos_yaml(node: Node, topic: str) -> str:
    """The publishers' QoS as rosbag2 stores it (MCAP channel metadata ``offered_qos_profiles``).

    Enums are written as their rmw integer values, the encoding rosbag2's MCAP plugin reads
    from a file without a rosbag2 metadata record; ``ros2 bag play`` offers the same QoS
    (e.g. a transient-local ``/map``) when it replays the file.
    """
    import yaml

    profiles = []
    for info in node.get_publishers_info_by_topic(topic):
        q = info.qos_profile
        profiles.append({
            "history": int(q.history), "depth": int(q.depth),
            "reliability": int(q.reliability), "durability": int(q.durability),
            "deadline": _rmw_time(q.deadline), "lifespan": _rmw_time(q.lifespan),
            "liveliness": int(q.liveliness),
            "liveliness_lease_duration": _rmw_time(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)})
    return yaml.safe_dump(profiles, sort_keys=False) if profiles else ""
