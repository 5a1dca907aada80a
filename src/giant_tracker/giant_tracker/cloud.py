"""Binary layout of ``tracked_clusters`` (sensor_msgs/PointCloud2), without rclpy.

One point per published dynamic track, little endian, 40 bytes, fields in this order:

====== ======= ====== ===============================================================
offset name    type   meaning
====== ======= ====== ===============================================================
0      x       f32    the cluster's return closest to the robot, odometry frame (m)
4      y       f32
8      z       f32    always 0
12     vx      f32    the track's linear velocity in that frame (m/s)
16     vy      f32
20     omega   f32    turn rate (rad/s)
24     id      u32    stable track id
28     age_s   f32    time since the track's birth (confirmation), s
32     pos_std f32    sqrt of the mean diagonal of the position covariance (m)
36     vel_std f32    sqrt of the mean diagonal of the velocity covariance (m/s)
====== ======= ====== ===============================================================

Kept apart from the node so that a consumer (giant_local_nav, a test) can decode the cloud
with numpy alone, and so that the layout is written down exactly once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# sensor_msgs/PointField datatype codes (fixed by the message definition).
UINT32, FLOAT32 = 6, 7

CLOUD_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("vx", "<f4"), ("vy", "<f4"),
                        ("omega", "<f4"), ("id", "<u4"), ("age_s", "<f4"), ("pos_std", "<f4"),
                        ("vel_std", "<f4")])
POINT_STEP = CLOUD_DTYPE.itemsize  # 40
# (name, offset, datatype, count) as PointField wants them.
FIELDS = [(name, CLOUD_DTYPE.fields[name][1],
           UINT32 if CLOUD_DTYPE.fields[name][0].kind == "u" else FLOAT32, 1)
          for name in CLOUD_DTYPE.names]


def pack(tracks: Sequence) -> np.ndarray:
    """Structured array (CLOUD_DTYPE) of :class:`giant_tracker.tracker.TrackOutput` items."""
    out = np.zeros(len(tracks), dtype=CLOUD_DTYPE)
    for k, tr in enumerate(tracks):
        out[k] = (tr.point[0], tr.point[1], 0.0, tr.velocity[0], tr.velocity[1], tr.omega,
                  tr.id, tr.age_s, tr.pos_std, tr.vel_std)
    return out


def unpack(data: bytes | bytearray | memoryview | Sequence[int], width: int,
           point_step: int = POINT_STEP, names: Sequence[str] | None = None,
           offsets: Sequence[int] | None = None) -> np.ndarray:
    """Decode ``width`` points of a cloud in this layout into a CLOUD_DTYPE array.

    ``names``/``offsets`` (from the message's fields), when given, are checked against the
    layout, so a cloud from an incompatible publisher is refused rather than misread.
    """
    if names is not None and list(names) != list(CLOUD_DTYPE.names):
        raise ValueError(f"fields: expected {list(CLOUD_DTYPE.names)}, got {list(names)}")
    if offsets is not None and list(offsets) != [f[1] for f in FIELDS]:
        raise ValueError(f"field offsets: expected {[f[1] for f in FIELDS]}, got {list(offsets)}")
    if point_step != POINT_STEP:
        raise ValueError(f"point_step: expected {POINT_STEP}, got {point_step}")
    buf = bytes(data)
    if len(buf) != width * POINT_STEP:
        raise ValueError(f"data: {len(buf)} bytes for width {width} x {POINT_STEP}")
    return np.frombuffer(buf, dtype=CLOUD_DTYPE, count=width).copy()
