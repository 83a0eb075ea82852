"""Pose bags for the reader tests: PoseStamped / Odometry topics in ROS 1 or ROS 2 (MCAP) bags, written with rosbags."""

from __future__ import annotations

import pathlib

import numpy as np


def write_pose_bag(path: pathlib.Path, topics: dict[str, tuple[str, np.ndarray, np.ndarray, np.ndarray]],
                   ros1: bool = True) -> pathlib.Path:
    """``topics``: name -> (msgtype, t_s (N,), p (N, 3), q_wxyz (N, 4)); stamps in the headers and as bag time."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    T = ts.types
    if ros1:
        from rosbags.rosbag1 import Writer

        writer = Writer(path)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)

    def header(t):
        ns = int(round(t * 1e9))
        stamp = T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        kw = {"seq": 0} if ros1 else {}
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id="world", **kw)

    def pose(p, q):
        return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=p[0], y=p[1], z=p[2]),
                                           orientation=T["geometry_msgs/msg/Quaternion"](x=q[1], y=q[2], z=q[3], w=q[0]))

    with writer:
        for topic, (msgtype, t_s, P, Q) in topics.items():
            conn = writer.add_connection(topic, msgtype, typestore=ts)
            for t, p, q in zip(t_s, np.asarray(P, float), np.asarray(Q, float)):
                if msgtype == "geometry_msgs/msg/PoseStamped":
                    msg = T[msgtype](header=header(t), pose=pose(p, q))
                else:
                    zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
                    msg = T["nav_msgs/msg/Odometry"](
                        header=header(t), child_frame_id="body",
                        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(p, q), covariance=np.zeros(36)),
                        twist=T["geometry_msgs/msg/TwistWithCovariance"](
                            twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)))
                data = ts.serialize_ros1(msg, msgtype) if ros1 else ts.serialize_cdr(msg, msgtype)
                writer.write(conn, int(round(t * 1e9)), data)
    return path


MAVROS_POSITION_TARGET = """std_msgs/Header header
uint8 coordinate_frame
uint16 type_mask
geometry_msgs/Point position
geometry_msgs/Vector3 velocity
geometry_msgs/Vector3 acceleration_or_force
float32 yaw
float32 yaw_rate
"""


def write_mavros_setpoint_bag(path: pathlib.Path, t_s: np.ndarray, p: np.ndarray, v: np.ndarray, yaw: np.ndarray,
                              topic: str = "/mavros/setpoint_raw/local") -> pathlib.Path:
    """A ROS 1 bag with mavros_msgs/PositionTarget setpoints (definition embedded, as mavros bags have)."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    name = "mavros_msgs/msg/PositionTarget"
    ts.register(get_types_from_msg(MAVROS_POSITION_TARGET, name))
    T = ts.types
    with Writer(path) as w:
        conn = w.add_connection(topic, name, typestore=ts)
        for t, pi, vi, yi in zip(t_s, p, v, yaw):
            ns = int(round(t * 1e9))
            h = T["std_msgs/msg/Header"](seq=0, stamp=T["builtin_interfaces/msg/Time"](
                sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id="map")
            vec = T["geometry_msgs/msg/Vector3"]
            msg = T[name](header=h, coordinate_frame=1, type_mask=0,
                          position=T["geometry_msgs/msg/Point"](x=pi[0], y=pi[1], z=pi[2]),
                          velocity=vec(x=vi[0], y=vi[1], z=vi[2]), acceleration_or_force=vec(x=0.0, y=0.0, z=0.0),
                          yaw=float(yi), yaw_rate=0.0)
            w.write(conn, ns, ts.serialize_ros1(msg, name))
    return path
