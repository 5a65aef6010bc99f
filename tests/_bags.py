"""Writing ROS bags in tests with rosbags' own writers (ROS 1, ROS 2 sqlite3, ROS 2 MCAP).

Messages are built from the typestore of the bag's ROS version, so the bags are what a
recorder of that version writes (embedded definitions, CDR or ROS 1 serialization)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

#: the three storages a robot's recorder writes
KINDS = ("ros1", "sqlite3", "mcap")
#: an epoch offset as a real recording has (2023-11-14), ns
EPOCH_NS = 1_700_000_000_000_000_000


def typestore(kind: str):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)


def bag_path(folder: Path, kind: str, name: str = "rig") -> Path:
    """Where a bag of ``kind`` goes: a ``.bag`` file (ROS 1) or a ROS 2 bag folder."""
    return Path(folder) / (f"{name}.bag" if kind == "ros1" else f"{name}_{kind}")


def _writer(kind: str, path: Path):
    if kind == "ros1":
        from rosbags.rosbag1 import Writer

        return Writer(path)
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
    return Writer(path, version=9, storage_plugin=plugin)


def stamp(ts, ns: int):
    Time = ts.types["builtin_interfaces/msg/Time"]
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def header(ts, kind: str, ns: int, frame: str = "world"):
    H = ts.types["std_msgs/msg/Header"]
    if kind == "ros1":
        return H(seq=0, stamp=stamp(ts, ns), frame_id=frame)
    return H(stamp=stamp(ts, ns), frame_id=frame)


def float64(ts, kind, ns, value):
    return ts.types["std_msgs/msg/Float64"](data=float(value))


def pose(ts, kind, ns, y=0.0, z=0.0, x=0.0):
    T = ts.types
    return T["geometry_msgs/msg/PoseStamped"](
        header=header(ts, kind, ns),
        pose=T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z)),
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))


def joints(ts, kind, ns, names, position, effort=()):
    return ts.types["sensor_msgs/msg/JointState"](
        header=header(ts, kind, ns), name=list(names),
        position=np.asarray(position, dtype=float), velocity=np.zeros(0),
        effort=np.asarray(effort, dtype=float))


def write_bag(path: Path, kind: str, streams) -> Path:
    """Write ``streams``: ``[(topic, msgtype, receive_ns, messages)]`` (``messages`` a
    list of message objects from :func:`typestore`), interleaved by receive time."""
    ts = typestore(kind)
    ser = ts.serialize_ros1 if kind == "ros1" else ts.serialize_cdr
    items = []
    with _writer(kind, Path(path)) as w:
        for topic, msgtype, recv, msgs in streams:
            con = w.add_connection(topic, msgtype, typestore=ts)
            items += [(int(t), con, msgtype, m) for t, m in zip(recv, msgs)]
        items.sort(key=lambda it: it[0])
        for t, con, msgtype, m in items:
            w.write(con, t, ser(m, msgtype))
    return Path(path)


def stamps_ns(t) -> np.ndarray:
    """Times (s from the start of a log) as epoch stamps, ns (rounded to the ns)."""
    return EPOCH_NS + np.round(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def hop_bag(path: Path, kind: str, t, z, field: str = "data", topic: str = "/rig/height",
            receive_delay_ns: int = 0) -> Path:
    """A hop log as one topic: Float64 (``field="data"``, receive stamps), PoseStamped
    (``pose.position.z``, header stamps) or JointState (``position[boom]``)."""
    ts = typestore(kind)
    ns = stamps_ns(t)
    recv = ns + receive_delay_ns
    if field == "data":
        msgs, mt = [float64(ts, kind, a, b) for a, b in zip(ns, z)], "std_msgs/msg/Float64"
    elif field == "pose.position.z":
        msgs, mt = [pose(ts, kind, a, z=b) for a, b in zip(ns, z)], "geometry_msgs/msg/PoseStamped"
    else:
        msgs = [joints(ts, kind, a, ["hip", "boom"], [0.0, b]) for a, b in zip(ns, z)]
        mt = "sensor_msgs/msg/JointState"
    return write_bag(path, kind, [(topic, mt, recv, msgs)])


def run_bag(path: Path, kind: str, log, joint_t=None) -> Path:
    """A running log as a robot records it: ``/rig/pose`` (PoseStamped: y, z) and
    ``/rig/joints`` (JointState ``hip``, ``leg``: theta and tau as position/effort of
    ``hip``, rho as position of ``leg``), both with header stamps; the joint states at the
    log's times, or at ``joint_t`` (values interpolated linearly, which the reader must
    undo exactly for a linear signal)."""
    ts = typestore(kind)
    ns = stamps_ns(log.t)
    poses = [pose(ts, kind, a, y=y, z=z) for a, y, z in zip(ns, log.y, log.z)]
    jt = log.t if joint_t is None else np.asarray(joint_t)
    jns = stamps_ns(jt)
    th = np.interp(jt, log.t, log.theta)
    tau = np.interp(jt, log.t, log.tau)
    rho = np.interp(jt, log.t, log.rho)
    js = [joints(ts, kind, a, ["leg", "hip"], [r, h], [0.0, q]) for a, h, q, r in zip(jns, th, tau, rho)]
    contact = [float64(ts, kind, a, c) for a, c in zip(ns, log.contact)]
    return write_bag(path, kind, [("/rig/pose", "geometry_msgs/msg/PoseStamped", ns + 50_000, poses),
                                  ("/rig/joints", "sensor_msgs/msg/JointState", jns + 80_000, js),
                                  ("/rig/contact", "std_msgs/msg/Float64", ns, contact)])


RUN_FIELDS = {"y": "pose.position.y", "z": "pose.position.z", "theta": "/rig/joints:position[hip]",
              "tau": "/rig/joints:effort[hip]", "rho": "/rig/joints:position[leg]"}
