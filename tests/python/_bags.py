"""Small ROS bags for the tests, written with the rosbags writer: ROS 1
(.bag), ROS 2 sqlite3 and ROS 2 MCAP, from messages built with the rosbags
type stores."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from scipy.spatial.transform import Rotation

KINDS = ("ros1", "sqlite3", "mcap")
S = 1_000_000_000  # ns per s
T0 = 1_700_000_000 * S  # a plausible epoch


class BagBuilder:
    """Messages for one kind of bag, written by `write`."""

    def __init__(self, kind: str):
        self.kind = kind
        self.ts = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
        if "tf2_msgs/msg/TFMessage" not in self.ts.types:  # the ROS 1 store lacks it
            self.ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
        self.msgs: List[Tuple[str, str, int, Any]] = []

    def T(self, name: str) -> Any:
        return self.ts.types[name]

    def header(self, ns: int, frame: str) -> Any:
        stamp = self.T("builtin_interfaces/msg/Time")(sec=ns // S, nanosec=ns % S)
        if self.kind == "ros1":
            return self.T("std_msgs/msg/Header")(seq=0, stamp=stamp, frame_id=frame)
        return self.T("std_msgs/msg/Header")(stamp=stamp, frame_id=frame)

    def add(self, topic: str, msgtype: str, ns: int, msg: Any, log_ns: Optional[int] = None) -> None:
        self.msgs.append((topic, msgtype, ns if log_ns is None else log_ns, msg))

    def cloud(self, topic: str, ns: int, frame: str, fields: Sequence[Tuple[str, str]], values: dict,
              shape: Tuple[int, int], point_step: Optional[int] = None, row_pad: int = 0,
              bigendian: bool = False, dense: bool = True) -> None:
        """A PointCloud2 of the named fields (numpy dtype strings) with `values` per field."""
        codes = {"i1": 1, "u1": 2, "i2": 3, "u2": 4, "i4": 5, "u4": 6, "f4": 7, "f8": 8}
        offsets, off = [], 0
        for _, dt in fields:
            offsets.append(off)
            off += np.dtype(dt).itemsize
        step = point_step or off
        dtype = np.dtype({"names": [f for f, _ in fields], "formats": ["<" + dt for _, dt in fields],
                          "offsets": offsets, "itemsize": step})
        h, w = shape
        rec = np.zeros(h * w, dtype=dtype)
        for name, _ in fields:
            rec[name] = values[name]
        rows = rec.view(np.uint8).reshape(h, w * step)
        data = np.hstack([rows, np.zeros((h, row_pad), np.uint8)]).reshape(-1)
        PF = self.T("sensor_msgs/msg/PointField")
        pf = [PF(name=n, offset=o, datatype=codes[dt], count=1) for (n, dt), o in zip(fields, offsets)]
        msg = self.T("sensor_msgs/msg/PointCloud2")(
            header=self.header(ns, frame), height=h, width=w, fields=pf, is_bigendian=bigendian,
            point_step=step, row_step=w * step + row_pad, data=data, is_dense=dense)
        self.add(topic, "sensor_msgs/msg/PointCloud2", ns, msg)

    def xyz_cloud(self, topic: str, ns: int, pts: np.ndarray, frame: str = "lidar") -> None:
        self.cloud(topic, ns, frame, [("x", "f4"), ("y", "f4"), ("z", "f4")],
                   {"x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2]}, (1, len(pts)))

    def scan(self, topic: str, ns: int, ranges: np.ndarray, angle_min: float, inc: float, frame: str = "laser",
             range_min: float = 0.1, range_max: float = 30.0) -> None:
        msg = self.T("sensor_msgs/msg/LaserScan")(
            header=self.header(ns, frame), angle_min=angle_min, angle_max=angle_min + inc * (len(ranges) - 1),
            angle_increment=inc, time_increment=0.0, scan_time=0.1, range_min=range_min, range_max=range_max,
            ranges=np.asarray(ranges, np.float32), intensities=np.arange(len(ranges), dtype=np.float32))
        self.add(topic, "sensor_msgs/msg/LaserScan", ns, msg)

    def _tr(self, xyz: Sequence[float], yaw: float) -> Tuple[Any, Any]:
        q = Rotation.from_euler("z", yaw).as_quat()
        V = self.T("geometry_msgs/msg/Vector3")(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))
        P = self.T("geometry_msgs/msg/Point")(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))
        Q = self.T("geometry_msgs/msg/Quaternion")(x=q[0], y=q[1], z=q[2], w=q[3])
        return (V, P), Q

    def tf(self, ns: int, parent: str, child: str, xyz: Sequence[float], yaw: float, static: bool = False) -> None:
        (V, _), Q = self._tr(xyz, yaw)
        ts = self.T("geometry_msgs/msg/TransformStamped")(
            header=self.header(ns, parent), child_frame_id=child,
            transform=self.T("geometry_msgs/msg/Transform")(translation=V, rotation=Q))
        self.add("/tf_static" if static else "/tf", "tf2_msgs/msg/TFMessage", ns,
                 self.T("tf2_msgs/msg/TFMessage")(transforms=[ts]))

    def odom(self, topic: str, ns: int, parent: str, child: str, xyz: Sequence[float], yaw: float) -> None:
        (_, P), Q = self._tr(xyz, yaw)
        pose = self.T("geometry_msgs/msg/PoseWithCovariance")(
            pose=self.T("geometry_msgs/msg/Pose")(position=P, orientation=Q), covariance=np.zeros(36))
        V0 = self.T("geometry_msgs/msg/Vector3")(x=0.0, y=0.0, z=0.0)
        twist = self.T("geometry_msgs/msg/TwistWithCovariance")(
            twist=self.T("geometry_msgs/msg/Twist")(linear=V0, angular=V0), covariance=np.zeros(36))
        self.add(topic, "nav_msgs/msg/Odometry", ns, self.T("nav_msgs/msg/Odometry")(
            header=self.header(ns, parent), child_frame_id=child, pose=pose, twist=twist))

    def pose(self, topic: str, ns: int, parent: str, xyz: Sequence[float], yaw: float) -> None:
        (_, P), Q = self._tr(xyz, yaw)
        self.add(topic, "geometry_msgs/msg/PoseStamped", ns, self.T("geometry_msgs/msg/PoseStamped")(
            header=self.header(ns, parent), pose=self.T("geometry_msgs/msg/Pose")(position=P, orientation=Q)))

    def write(self, folder: Path, name: str = "rec") -> Path:
        if self.kind == "ros1":
            from rosbags.rosbag1 import Writer as W1

            path = folder / f"{name}.bag"
            with W1(path) as w:
                self._write_all(w, self.ts.serialize_ros1)
            return path
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as W2

        path = folder / name
        plugin = StoragePlugin.MCAP if self.kind == "mcap" else StoragePlugin.SQLITE3
        with W2(path, version=9, storage_plugin=plugin) as w:
            self._write_all(w, self.ts.serialize_cdr)
        return path

    def _write_all(self, w: Any, serialize: Any) -> None:
        """One connection per topic, then every message in stamp order (both writers' API)."""
        msgs = sorted(self.msgs, key=lambda m: m[2])
        conns: Dict[str, Any] = {}
        for topic, ty, _, _ in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, ty, typestore=self.ts)
        for topic, ty, ns, m in msgs:
            w.write(conns[topic], ns, serialize(m, ty))
