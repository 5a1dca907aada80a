"""local_nav_node's per-robot state on ``/diagnostics`` (diagnostic_msgs, the ROS convention).

Every ``diagnostics_period_s`` and whenever a robot's inputs change from missing to present,
the node publishes one ``DiagnosticStatus`` per robot, named ``local_nav/<robot>``: level OK
while it drives or stands at its goal, WARN while it is stopped for a reason, ERROR after a
policy failure; ``message`` is the controller's status (``ok``, ``no_plan``, ...). The values
say what the robot has received and which of its topics are matched over DDS; the bringup
runner starts an episode only once :func:`unready_reason` is empty for every robot, which
is its readiness signal for the whole chain (sim -> planner -> local_nav, tracker ->
local_nav, local_nav -> sim). ``shield_slowed`` counts the robot's commands that the LiDAR collision
shield (``shield``) slowed down: a robot whose count keeps rising is pressing against
something; ``recoveries`` and ``recovery_phase`` show the deadlock recovery (``recovery``)
backing it off. Viewers such as rqt_robot_monitor show the same messages.
"""

from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

TOPIC = "/diagnostics"
PREFIX = "local_nav/"


@dataclass(frozen=True)
class RobotDiagnostics:
    """What the node knows about one robot."""

    robot: str
    status: str              # the controller's last status value, "" before the first scan
    level: bytes             # DiagnosticStatus.OK / WARN / ERROR (a ROS byte)
    goal: bool
    plan_points: int | None  # None: no plan received
    odom: bool
    scan_publishers: int
    clusters_publishers: int | None   # None: neighbours not used
    cmd_vel_subscribers: int
    shield_slowed: int = 0   # commands the collision shield slowed down so far
    recoveries: int = 0      # deadlock recoveries begun so far
    recovering: str = ""     # the recovery phase now (normal, turn, retreat, wait); "" = off


def to_msg(robots: list[RobotDiagnostics], stamp=None) -> DiagnosticArray:
    msg = DiagnosticArray()
    if stamp is not None:
        msg.header.stamp = stamp
    for r in robots:
        st = DiagnosticStatus(level=r.level, name=PREFIX + r.robot, hardware_id=r.robot,
                              message=r.status or "no_scan")
        values = {"robot": r.robot, "goal": str(r.goal).lower(),
                  "plan": "none" if r.plan_points is None else str(r.plan_points),
                  "odom": str(r.odom).lower(), "scan_publishers": str(r.scan_publishers),
                  "clusters_publishers": ("unused" if r.clusters_publishers is None
                                          else str(r.clusters_publishers)),
                  "cmd_vel_subscribers": str(r.cmd_vel_subscribers),
                  "shield_slowed": str(r.shield_slowed),
                  "recoveries": str(r.recoveries),
                  "recovery_phase": r.recovering or "off"}
        st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        msg.status.append(st)
    return msg


def robot_values(status: DiagnosticStatus) -> tuple[str, dict[str, str]] | None:
    """(robot, values) of one of this node's statuses; None for anybody else's."""
    if not status.name.startswith(PREFIX):
        return None
    values = {kv.key: kv.value for kv in status.values}
    return values.get("robot", status.name[len(PREFIX):]), values


def unready_reason(values: dict[str, str]) -> str:
    """Why the robot cannot start yet ('' = ready): inputs missing or topics not matched."""
    def count(key: str) -> int:
        try:
            return int(values.get(key, "0"))
        except ValueError:
            return 0

    if values.get("goal") != "true":
        return "no goal_pose yet"
    if values.get("plan", "none") == "none":
        return "no plan yet"
    if values.get("odom") != "true":
        return "no odom yet"
    if count("scan_publishers") < 1:
        return "scan not matched"
    if values.get("clusters_publishers") != "unused" and count("clusters_publishers") < 1:
        return "tracked_clusters not matched"
    if count("cmd_vel_subscribers") < 1:
        return "cmd_vel not matched"
    return ""
