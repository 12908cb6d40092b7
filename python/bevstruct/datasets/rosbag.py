"""ROS recordings: ROS 1 ``.bag`` files and ROS 2 bags (a folder with
metadata.yaml, or one ``.db3`` (sqlite3) or ``.mcap`` file), read with the
``rosbags`` package (extra ``ros``; no ROS install needed).

Scans, one Frame per message of one topic:

- ``sensor_msgs/PointCloud2``: x, y, z as float32 or float64, at any offsets
  and point step, organized (height > 1) or not, with row padding; the
  optional ``intensity``, ``ring`` and per-point time (``t``, ``time``,
  ``timestamp`` or ``offset_time``) fields go to ``Frame.extras``. Points with
  a non-finite coordinate, and the exact origin (drivers mark a missing return
  of an organized cloud with x = y = z = 0), are dropped and counted in
  ``extras["dropped_nonfinite"]`` and ``extras["dropped_zero"]``. A big-endian
  cloud is rejected.
- ``sensor_msgs/LaserScan``: (N, 2) points in the scanner frame (a 2D scan,
  like a CARMEN log); beams outside [range_min, range_max] or non-finite are
  dropped and counted in ``extras["dropped_range"]``.

The topic is `topic`, else the PointCloud2 topic with the most messages,
else the LaserScan topic with the most messages.

Poses T_map_sensor, from the first of these present (``pose_source`` forces one):

1. ``tf`` / ``tf_static``: the chain from the scan's ``header.frame_id`` up to
   `map_frame`, else up to ``map``, else ``odom``;
2. ``nav_msgs/Odometry`` (the topic with the most messages): T_frame_child,
   times the transform from the sensor frame to ``child_frame_id`` when tf
   has one;
3. ``geometry_msgs/PoseStamped``: taken as the pose of the sensor frame,
   times the same transform when tf has one for its frame.

Each pose stream is interpolated at the scan's header stamp (linear in
translation, SLERP in rotation). A scan outside a stream's time range, or
between two of its samples more than `max_gap_s` apart, raises a DatasetError
that names the stream and the stamp (``out_of_range="skip"`` drops such scans
instead, and says how many and which, through a warning); a stream whose
consecutive samples imply a speed above `max_speed_m_s` raises one too (a
jump: an odometry reset, a relocalisation). No pose is ever extrapolated.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import MissingDependency
from ._base import DatasetError, Frame, PathLike, SequenceBase

POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
LASERSCAN = "sensor_msgs/msg/LaserScan"
TFMESSAGE = "tf2_msgs/msg/TFMessage"
ODOMETRY = "nav_msgs/msg/Odometry"
POSESTAMPED = "geometry_msgs/msg/PoseStamped"
SCAN_TYPES = (POINTCLOUD2, LASERSCAN)
POSE_SOURCES = ("auto", "tf", "odometry", "pose", "none")

#: PointField datatypes (sensor_msgs/PointField) -> numpy little-endian dtypes.
_FIELD_DTYPES = {1: "i1", 2: "u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 8: "<f8"}
#: Names of the per-point time field, first match wins.
_TIME_FIELDS = ("t", "time", "timestamp", "offset_time")
#: Root frames tried, in order, when no map_frame is given (REP-105).
_ROOT_FRAMES = ("map", "odom")


def _need_rosbags() -> Any:
    try:
        import rosbags.highlevel  # noqa: F401
        import rosbags.typesys  # noqa: F401
    except ImportError as e:
        raise MissingDependency(f"reading ROS bags needs the rosbags package: pip install 'bevstruct[ros]' ({e})") from e
    return rosbags


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _fmt_stamp(ns: int) -> str:
    """A stamp [ns] as seconds, exactly (a float would round the nanoseconds of an epoch stamp)."""
    sign, ns = ("-", -ns) if ns < 0 else ("", ns)
    return f"{sign}{ns // 1_000_000_000}.{ns % 1_000_000_000:09d} s"


def _rt_matrix(t: Any, q: Any) -> np.ndarray:
    """A 4x4 from a translation (x, y, z) and a Hamilton quaternion (x, y, z, w)."""
    from scipy.spatial.transform import Rotation

    quat = np.array([q.x, q.y, q.z, q.w], dtype=np.float64)
    n = float(np.linalg.norm(quat))
    if not (n > 0 and np.isfinite(n)):
        raise ValueError(f"the quaternion {quat.tolist()} has no rotation (zero or non-finite)")
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quat / n).as_matrix()
    T[:3, 3] = [t.x, t.y, t.z]
    if not np.all(np.isfinite(T)):
        raise ValueError(f"the translation {T[:3, 3].tolist()} is not finite")
    return T


# --------------------------------------------------------------------------- pose streams

@dataclass
class PoseTrack:
    """Timed poses T_parent_child of one stream, sorted by stamp.

    A static track (tf_static) holds one pose, valid at every stamp."""

    source: str              #: what the stream is (a topic, or "tf parent -> child"), for messages
    stamps_ns: np.ndarray    #: (K,) int64, strictly increasing
    T: np.ndarray            #: (K, 4, 4) float64
    static: bool = False

    @classmethod
    def build(cls, source: str, stamps_ns: Sequence[int], T: Sequence[np.ndarray], max_speed_m_s: Optional[float],
              static: bool = False) -> "PoseTrack":
        """Sorts, merges repeated stamps and checks for jumps.

        Raises DatasetError on an empty stream, on two different poses at one
        stamp, or on consecutive poses implying a speed above max_speed_m_s."""
        if not len(stamps_ns):
            raise DatasetError(f"{source}: the pose stream holds no pose")
        st = np.asarray(stamps_ns, dtype=np.int64)
        Ts = np.asarray(T, dtype=np.float64).reshape(-1, 4, 4)
        order = np.argsort(st, kind="stable")
        st, Ts = st[order], Ts[order]
        if static:
            return cls(source, st[-1:], Ts[-1:], static=True)
        same = np.diff(st) == 0
        if same.any():
            dup = same & (np.linalg.norm(Ts[1:, :3, 3] - Ts[:-1, :3, 3], axis=1) > 1e-6)
            if dup.any():
                k = int(np.argmax(dup))
                step = float(np.linalg.norm(Ts[k + 1, :3, 3] - Ts[k, :3, 3]))
                raise DatasetError(f"{source}: two poses {step:.3f} m apart at the same stamp {_fmt_stamp(int(st[k]))} "
                                   "(a jump)")
            keep = np.r_[True, ~same]
            st, Ts = st[keep], Ts[keep]
        if max_speed_m_s is not None and len(st) > 1:
            dist = np.linalg.norm(np.diff(Ts[:, :3, 3], axis=0), axis=1)
            speed = dist / (np.diff(st) / 1e9)
            bad = speed > max_speed_m_s
            if bad.any():
                k = int(np.argmax(bad))
                raise DatasetError(
                    f"{source}: the pose jumps {dist[k]:.2f} m between {_fmt_stamp(int(st[k]))} and "
                    f"{_fmt_stamp(int(st[k + 1]))} ({speed[k]:.1f} m/s, over max_speed_m_s={max_speed_m_s}); "
                    "a reset or a relocalisation? (loader option max_speed_m_s=... to allow it)")
        return cls(source, st, Ts)

    def check(self, stamps_ns: np.ndarray, max_gap_s: Optional[float]) -> np.ndarray:
        """Per stamp: "" where the track can give a pose, else the reason."""
        out = np.full(len(stamps_ns), "", dtype=object)
        if self.static:
            return out
        lo, hi = int(self.stamps_ns[0]), int(self.stamps_ns[-1])
        for i, t in enumerate(stamps_ns):
            t = int(t)
            if t < lo or t > hi:
                out[i] = (f"{self.source}: no pose at {_fmt_stamp(t)}, outside the stream's range "
                          f"{_fmt_stamp(lo)} .. {_fmt_stamp(hi)}")
            elif max_gap_s is not None:
                k = int(np.searchsorted(self.stamps_ns, t, side="right")) - 1
                if k < len(self.stamps_ns) - 1 and int(self.stamps_ns[k]) != t:
                    gap = (int(self.stamps_ns[k + 1]) - int(self.stamps_ns[k])) / 1e9
                    if gap > max_gap_s:
                        out[i] = (f"{self.source}: the stamp {_fmt_stamp(t)} falls in a {gap:.3f} s gap of the "
                                  f"stream ({_fmt_stamp(int(self.stamps_ns[k]))} .. "
                                  f"{_fmt_stamp(int(self.stamps_ns[k + 1]))}), over max_gap_s={max_gap_s}")
        return out

    def at(self, stamps_ns: np.ndarray) -> np.ndarray:
        """(M, 4, 4) poses at the stamps (which `check` accepted)."""
        from scipy.spatial.transform import Rotation, Slerp

        m = len(stamps_ns)
        if self.static or len(self.stamps_ns) == 1:
            return np.repeat(self.T[:1], m, axis=0)
        t = (np.asarray(stamps_ns, dtype=np.int64) - self.stamps_ns[0]) / 1e9
        knots = (self.stamps_ns - self.stamps_ns[0]) / 1e9
        out = np.tile(np.eye(4), (m, 1, 1))
        out[:, :3, :3] = Slerp(knots, Rotation.from_matrix(self.T[:, :3, :3]))(t).as_matrix()
        for a in range(3):
            out[:, a, 3] = np.interp(t, knots, self.T[:, a, 3])
        return out


class TfTree:
    """tf and tf_static edges: each child frame has one parent."""

    def __init__(self) -> None:
        self.parent: Dict[str, str] = {}
        self.tracks: Dict[str, PoseTrack] = {}   # child -> T_parent_child

    @classmethod
    def build(cls, dynamic: Dict[Tuple[str, str], Tuple[List[int], List[np.ndarray]]],
              static: Dict[Tuple[str, str], Tuple[List[int], List[np.ndarray]]], max_speed_m_s: Optional[float]) -> "TfTree":
        tree = cls()
        for edges, is_static in ((static, True), (dynamic, False)):
            for (parent, child), (st, Ts) in edges.items():
                if child in tree.parent and tree.parent[child] != parent:
                    raise DatasetError(f"tf: the frame {child!r} has two parents, {tree.parent[child]!r} and {parent!r}")
                tree.parent[child] = parent
                tree.tracks[child] = PoseTrack.build(f"tf {parent} -> {child}", st, Ts, max_speed_m_s, static=is_static)
        return tree

    def chain(self, frame: str, root: str) -> Optional[List[str]]:
        """The frames from `frame` up to `root` (both included), or None."""
        out, seen = [frame], {frame}
        while out[-1] != root:
            p = self.parent.get(out[-1])
            if p is None or p in seen:
                return None
            out.append(p)
            seen.add(p)
        return out

    def find_root(self, frame: str, roots: Sequence[str]) -> Optional[Tuple[str, List[str]]]:
        for r in roots:
            c = self.chain(frame, r)
            if c is not None:
                return r, c
        return None

    def check(self, chain: List[str], stamps_ns: np.ndarray, max_gap_s: Optional[float]) -> np.ndarray:
        out = np.full(len(stamps_ns), "", dtype=object)
        for child in chain[:-1]:
            why = self.tracks[child].check(stamps_ns, max_gap_s)
            out = np.where(out == "", why, out)
        return out

    def at(self, chain: List[str], stamps_ns: np.ndarray) -> np.ndarray:
        """(M, 4, 4) T_root_frame along `chain` (frame first, root last)."""
        T = np.tile(np.eye(4), (len(stamps_ns), 1, 1))
        for child in chain[:-1]:   # T_root_frame = ... T_grandparent_parent T_parent_frame
            T = self.tracks[child].at(stamps_ns) @ T
        return T


# --------------------------------------------------------------------------- message decoding

def pointcloud2_to_xyz(msg: Any, where: str) -> Tuple[np.ndarray, Dict[str, Any]]:
    """(points (N, 3) float32, extras) of a PointCloud2; `where` names the
    topic and stamp in errors."""
    if msg.is_bigendian:
        raise DatasetError(f"{where}: the PointCloud2 is big-endian (is_bigendian=true); only little-endian clouds "
                           "are read")
    fields = {f.name: f for f in msg.fields}
    missing = [c for c in "xyz" if c not in fields]
    if missing:
        raise DatasetError(f"{where}: the PointCloud2 has no {', '.join(missing)} field (fields: "
                           f"{', '.join(fields) or 'none'})")
    h, w, step, row_step = int(msg.height), int(msg.width), int(msg.point_step), int(msg.row_step)
    data = np.asarray(msg.data, dtype=np.uint8)
    n = h * w
    if n == 0:
        return np.zeros((0, 3), np.float32), {"dropped_nonfinite": 0, "dropped_zero": 0}
    if step <= 0 or row_step < w * step or len(data) < h * row_step:
        raise DatasetError(f"{where}: the PointCloud2's {len(data)} data bytes do not hold {h} x {w} points of "
                           f"point_step {step} and row_step {row_step} (truncated?)")
    names, formats, offsets = [], [], []
    for name in ("x", "y", "z", "intensity", "ring", *_TIME_FIELDS):
        f = fields.get(name)
        if f is None:
            continue
        dt = _FIELD_DTYPES.get(int(f.datatype))
        if dt is None:
            raise DatasetError(f"{where}: the PointCloud2 field {name!r} has the unknown datatype {f.datatype}")
        if name in "xyz" and dt not in ("<f4", "<f8"):
            raise DatasetError(f"{where}: the PointCloud2 field {name!r} is {dt}; x, y and z must be float32 or float64")
        if int(f.offset) + np.dtype(dt).itemsize > step:
            raise DatasetError(f"{where}: the PointCloud2 field {name!r} at offset {f.offset} does not fit the "
                               f"point_step {step}")
        names.append(name)
        formats.append(dt)
        offsets.append(int(f.offset))
    rec_dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    rows = data[: h * row_step].reshape(h, row_step)[:, : w * step]
    rec = np.ascontiguousarray(rows).view(rec_dtype).reshape(-1)
    xyz = np.stack([rec["x"], rec["y"], rec["z"]], axis=1).astype(np.float64)
    finite = np.all(np.isfinite(xyz), axis=1)
    zero = finite & np.all(xyz == 0.0, axis=1)
    keep = finite & ~zero
    extras: Dict[str, Any] = {"dropped_nonfinite": int((~finite).sum()), "dropped_zero": int(zero.sum()),
                              "organized_shape": (h, w), "is_dense": bool(msg.is_dense)}
    if "intensity" in names:
        extras["intensity"] = rec["intensity"][keep].astype(np.float32)
    if "ring" in names:
        extras["ring"] = rec["ring"][keep].astype(np.int32)
    tname = next((t for t in _TIME_FIELDS if t in names), None)
    if tname is not None:
        extras["point_time"] = rec[tname][keep].astype(np.float64)
        extras["point_time_field"] = tname
    return xyz[keep].astype(np.float32), extras


def laserscan_to_xy(msg: Any, where: str) -> Tuple[np.ndarray, Dict[str, Any]]:
    """(points (N, 2) float32, extras) of a LaserScan."""
    r = np.asarray(msg.ranges, dtype=np.float64)
    inc, a0 = float(msg.angle_increment), float(msg.angle_min)
    if not (math.isfinite(inc) and math.isfinite(a0)):
        raise DatasetError(f"{where}: the LaserScan's angle_min/angle_increment are not finite")
    a = a0 + np.arange(len(r)) * inc
    keep = np.isfinite(r) & (r >= float(msg.range_min)) & (r <= float(msg.range_max)) & (r > 0)
    pts = np.stack([r[keep] * np.cos(a[keep]), r[keep] * np.sin(a[keep])], axis=1)
    extras: Dict[str, Any] = {"dropped_range": int((~keep).sum()), "beams": len(r)}
    inten = np.asarray(msg.intensities, dtype=np.float32)
    if len(inten) == len(r):
        extras["intensity"] = inten[keep]
    return pts.astype(np.float32), extras


# --------------------------------------------------------------------------- the loader

@dataclass
class _PoseChoice:
    name: str                        #: "tf", "odometry", "pose" or "none"
    source: str                      #: a line for `info` and messages
    track: Optional[PoseTrack] = None
    chain: Optional[List[str]] = None          #: tf chain sensor -> root
    extrinsic_chain: Optional[List[str]] = None  #: tf chain sensor -> the stream's child frame


class BagFile:
    """One bag, opened with rosbags' AnyReader on first use; errors of the
    storage layers become DatasetErrors that name the file, topic and stamp."""

    def __init__(self, path: Path):
        self.path = path
        self._reader: Any = None

    def reader(self) -> Any:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore

        if self._reader is None:
            is_ros1 = self.path.suffix == ".bag"
            store = get_typestore(Stores.ROS1_NOETIC if is_ros1 else Stores.ROS2_HUMBLE)
            reader = AnyReader([self.path], default_typestore=store)
            try:
                reader.open()
            except (AnyReaderError, Exception) as e:  # the storage layers' own errors; a cut MCAP file raises
                # TypeError, a corrupt record length MemoryError (found by test_rosbag_fuzz)
                raise DatasetError(f"cannot read the bag {self.path}: {e or type(e).__name__} (truncated or not a "
                                   "bag?)") from e
            self._reader = reader
        return self._reader

    def topics(self) -> Dict[str, Tuple[str, int]]:
        """topic -> (message type, message count); DatasetError when there is none."""
        topics = {name: (str(info.msgtype), int(info.msgcount)) for name, info in self.reader().topics.items()}
        if not topics:
            raise DatasetError(f"{self.path}: the bag holds no topic (empty)")
        return topics

    def messages(self, topics: set, start: Optional[int] = None) -> Iterator[Tuple[str, int, Any, str]]:
        """(topic, log time [ns], message, "path topic at stamp") for the topics, in log order."""
        reader = self.reader()
        conns = [c for c in reader.connections if c.topic in topics]
        last = "the start"
        gen = reader.messages(connections=conns, start=start)
        while True:
            try:
                conn, log_ns, raw = next(gen)
            except StopIteration:
                return
            except Exception as e:  # the storage layers raise many kinds (struct, sqlite, lz4, mcap)
                raise DatasetError(f"{self.path}: the bag cannot be read after {last} ({type(e).__name__}: {e}); "
                                   "truncated?") from e
            where = f"{self.path} {conn.topic} at {_fmt_stamp(log_ns)}"
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as e:  # AnyReaderError, or a struct/index error of a cut message
                raise DatasetError(f"{where}: the {conn.msgtype} message cannot be decoded ({e}); truncated?") from e
            last = f"{conn.topic} at {_fmt_stamp(log_ns)}"
            yield conn.topic, log_ns, msg, where

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def __getstate__(self) -> Dict[str, Any]:
        return {"path": self.path, "_reader": None}

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


class RosBag(SequenceBase):
    """The scans of one topic of a ROS 1 or ROS 2 bag, with poses (see the module doc).

    Args:
        path: a .bag file, a ROS 2 bag folder, or a .db3 / .mcap file.
        topic: the scan topic (default: see the module doc).
        pose_source: "auto" (the first present), "tf", "odometry", "pose", or
            "none" (frames without poses).
        pose_topic: the Odometry or PoseStamped topic (default: the one with the most messages).
        map_frame: the tf root frame (default: "map", else "odom").
        out_of_range: "error" or "skip": what a scan without a pose does.
        max_gap_s: the longest pose-stream gap a scan may be interpolated across [s]; None: no limit.
        max_speed_m_s: the fastest motion between consecutive poses [m/s]; None: no limit.
    """

    name = "rosbag"

    def __init__(self, path: PathLike, topic: Optional[str] = None, pose_source: str = "auto",
                 pose_topic: Optional[str] = None, map_frame: Optional[str] = None, out_of_range: str = "error",
                 max_gap_s: Optional[float] = 1.0, max_speed_m_s: Optional[float] = 15.0):
        _need_rosbags()
        if pose_source not in POSE_SOURCES:
            raise DatasetError(f"pose_source={pose_source!r}: expected one of {', '.join(POSE_SOURCES)}")
        if out_of_range not in ("error", "skip"):
            raise DatasetError(f"out_of_range={out_of_range!r}: expected 'error' or 'skip'")
        self.path = Path(path)
        self.max_gap_s, self.max_speed_m_s = max_gap_s, max_speed_m_s
        self._bag = BagFile(self.path)
        self._gen: Optional[Iterator[Any]] = None
        self._gen_next = -1
        self.topics = self._bag.topics()
        self.topic = self._choose_topic(topic)
        self.msgtype = self.topics[self.topic][0]
        self.skipped: List[str] = []
        # one pass: the scans' stamps and frames, and every pose message
        self._log_ns: List[int] = []
        self._stamps: List[int] = []
        frames: List[str] = []
        zero = 0
        tf_dyn: Dict[Tuple[str, str], Tuple[List[int], List[np.ndarray]]] = {}
        tf_static: Dict[Tuple[str, str], Tuple[List[int], List[np.ndarray]]] = {}
        odo: Dict[str, Tuple[List[int], List[np.ndarray], List[str], List[str]]] = {}
        want_poses = pose_source != "none"
        types = {self.topic} | ({t for t, (ty, _) in self.topics.items() if ty in (TFMESSAGE, ODOMETRY, POSESTAMPED)}
                                if want_poses else set())
        for topic_name, log_ns, msg, where in self._bag.messages(types):
            ty = self.topics[topic_name][0]
            if topic_name == self.topic:
                self._log_ns.append(log_ns)
                st = _stamp_ns(msg.header)
                zero += st <= 0
                self._stamps.append(st if st > 0 else log_ns)
                frames.append(str(msg.header.frame_id))
            elif ty == TFMESSAGE:
                table = tf_static if "static" in topic_name else tf_dyn
                for tr in msg.transforms:
                    key = (str(tr.header.frame_id).lstrip("/"), str(tr.child_frame_id).lstrip("/"))
                    try:
                        T = _rt_matrix(tr.transform.translation, tr.transform.rotation)
                    except ValueError as e:
                        raise DatasetError(f"{where}: the transform {key[0]} -> {key[1]}: {e}") from None
                    table.setdefault(key, ([], []))
                    table[key][0].append(_stamp_ns(tr.header))
                    table[key][1].append(T)
            else:
                try:
                    T = _rt_matrix(msg.pose.pose.position if ty == ODOMETRY else msg.pose.position,
                                   msg.pose.pose.orientation if ty == ODOMETRY else msg.pose.orientation)
                except ValueError as e:
                    raise DatasetError(f"{where}: {e}") from None
                rec = odo.setdefault(topic_name, ([], [], [], []))
                rec[0].append(_stamp_ns(msg.header))
                rec[1].append(T)
                rec[2].append(str(msg.header.frame_id).lstrip("/"))
                rec[3].append(str(msg.child_frame_id).lstrip("/") if ty == ODOMETRY else "")
        if not self._log_ns:
            raise DatasetError(f"{self.path}: the topic {self.topic} holds no message")
        if zero:
            warnings.warn(f"{self.path}: {zero} messages of {self.topic} have a zero header stamp; their recording "
                          "time is used instead", RuntimeWarning, stacklevel=2)
        frame_ids = sorted({f.lstrip("/") for f in frames})
        if len(frame_ids) > 1:
            raise DatasetError(f"{self.path}: the topic {self.topic} has messages in several frames ({', '.join(frame_ids)})")
        self.frame_id = frame_ids[0]
        stamps = np.asarray(self._stamps, dtype=np.int64)
        self.tf = TfTree.build(tf_dyn, tf_static, max_speed_m_s) if want_poses else TfTree()
        self.pose = self._choose_poses(pose_source, pose_topic, map_frame, odo)
        self._poses: Optional[np.ndarray] = None
        self._keep = np.arange(len(stamps))
        if self.pose.name != "none":
            why = self._pose_check(stamps)
            bad = np.flatnonzero(why != "")
            if len(bad):
                if out_of_range == "error":
                    raise DatasetError(f"{self.path}: scan {int(bad[0])} of {self.topic} at "
                                       f"{_fmt_stamp(int(stamps[bad[0]]))}: {why[bad[0]]} ({len(bad)} of {len(stamps)} "
                                       "scans have no pose; loader option out_of_range=skip drops them)")
                self.skipped = [f"scan {int(i)} at {_fmt_stamp(int(stamps[i]))}: {why[i]}" for i in bad]
                warnings.warn(f"{self.path}: {len(bad)} of {len(stamps)} scans of {self.topic} have no pose and are "
                              f"skipped, the first: {self.skipped[0]}", RuntimeWarning, stacklevel=2)
                self._keep = np.flatnonzero(why == "")
            self._poses = self._pose_at(stamps[self._keep])

    def close(self) -> None:
        """Closes the bag (reopened on the next frame read)."""
        self._gen = None
        self._bag.close()

    def __getstate__(self) -> Dict[str, Any]:  # sweeps send datasets to worker processes
        state = dict(self.__dict__)
        state["_gen"], state["_gen_next"] = None, -1
        return state

    # -- choices

    def _choose_topic(self, topic: Optional[str]) -> str:
        scans = {t: v for t, v in self.topics.items() if v[0] in SCAN_TYPES}
        listing = ", ".join(f"{t} ({ty.split('/')[-1]}, {n})" for t, (ty, n) in sorted(self.topics.items()))
        if topic is not None:
            if topic not in self.topics:
                raise DatasetError(f"{self.path}: no topic {topic!r}; topics: {listing}")
            if self.topics[topic][0] not in SCAN_TYPES:
                raise DatasetError(f"{self.path}: the topic {topic} is a {self.topics[topic][0]}, not a PointCloud2 "
                                   f"or LaserScan")
            return topic
        for ty in SCAN_TYPES:
            cands = sorted(((n, t) for t, (tt, n) in scans.items() if tt == ty and n > 0), key=lambda v: (-v[0], v[1]))
            if cands:
                return cands[0][1]
        raise DatasetError(f"{self.path}: no PointCloud2 or LaserScan topic with messages; topics: {listing}")

    def _choose_poses(self, pose_source: str, pose_topic: Optional[str], map_frame: Optional[str],
                      odo: Dict[str, Tuple[List[int], List[np.ndarray], List[str], List[str]]]) -> _PoseChoice:
        if pose_source == "none":
            return _PoseChoice("none", "none (pose_source=none)")
        roots = (map_frame,) if map_frame else _ROOT_FRAMES
        tried: List[str] = []
        if pose_source in ("auto", "tf") and pose_topic is None:
            found = self.tf.find_root(self.frame_id, roots)
            if found is not None:
                root, chain = found
                return _PoseChoice("tf", f"tf {' -> '.join(reversed(chain))}", chain=chain)
            tried.append(f"tf has no chain from {self.frame_id!r} to {' or '.join(repr(r) for r in roots)}")
            if pose_source == "tf":
                raise DatasetError(f"{self.path}: pose_source=tf: {tried[-1]} (tf frames: "
                                   f"{', '.join(sorted(set(self.tf.parent) | set(self.tf.parent.values()))) or 'none'})")
        wanted = {"odometry": (ODOMETRY,), "pose": (POSESTAMPED,), "auto": (ODOMETRY, POSESTAMPED),
                  "tf": ()}[pose_source]
        if pose_topic is not None:
            if pose_topic not in odo:
                have = ", ".join(sorted(odo)) or "none"
                raise DatasetError(f"{self.path}: pose_topic={pose_topic!r} is no Odometry or PoseStamped topic "
                                   f"with messages (those: {have})")
            chosen: Optional[str] = pose_topic
        else:
            chosen = None
            for ty in wanted:
                cands = sorted(((len(v[0]), t) for t, v in odo.items() if self.topics[t][0] == ty),
                               key=lambda v: (-v[0], v[1]))
                if cands:
                    chosen = cands[0][1]
                    break
        if chosen is None:
            if pose_source != "auto":
                raise DatasetError(f"{self.path}: pose_source={pose_source}: the bag has no such topic with messages")
            tried.append("no Odometry or PoseStamped topic")
            return _PoseChoice("none", "none (" + "; ".join(tried) + ")")
        st, Ts, parents, children = odo[chosen]
        ty = self.topics[chosen][0]
        child = children[0] if ty == ODOMETRY and children[0] else self.frame_id
        track = PoseTrack.build(chosen, st, Ts, self.max_speed_m_s)
        name = "odometry" if ty == ODOMETRY else "pose"
        ext = None
        if child != self.frame_id:
            ext = self.tf.chain(self.frame_id, child)
            if ext is None:
                raise DatasetError(f"{self.path}: {chosen} gives the pose of {child!r}, but tf has no transform from "
                                   f"the scan frame {self.frame_id!r} to it (record tf_static, or "
                                   "pose_source=none)")
        src = f"{chosen} ({ty.split('/')[-1]}, {parents[0]} -> {child})" + (
            f" with tf {' -> '.join(reversed(ext))}" if ext else "")
        return _PoseChoice(name, src, track=track, extrinsic_chain=ext)

    def _pose_check(self, stamps: np.ndarray) -> np.ndarray:
        p = self.pose
        why = np.full(len(stamps), "", dtype=object)
        if p.track is not None:
            why = p.track.check(stamps, self.max_gap_s)
        chain = p.chain if p.chain is not None else p.extrinsic_chain
        if chain is not None:
            tf_why = self.tf.check(chain, stamps, self.max_gap_s)
            why = np.where(why == "", tf_why, why)
        return why

    def _pose_at(self, stamps: np.ndarray) -> np.ndarray:
        p = self.pose
        if p.chain is not None:
            return self.tf.at(p.chain, stamps)
        assert p.track is not None
        T = p.track.at(stamps)
        if p.extrinsic_chain is not None:
            T = T @ self.tf.at(p.extrinsic_chain, stamps)
        return T

    # -- the sequence

    @property
    def poses(self) -> Optional[np.ndarray]:
        """(F, 4, 4) T_map_sensor of the kept scans, or None without a pose source."""
        return self._poses

    @property
    def timestamps(self) -> np.ndarray:
        """(F,) header stamps of the kept scans [s]."""
        return np.asarray(self._stamps, dtype=np.int64)[self._keep] / 1e9

    def __len__(self) -> int:
        return len(self._keep)

    def _raw(self, j: int) -> Tuple[Any, str]:
        """The message at position j of the topic (all messages, kept or not)."""
        if self._gen is None or self._gen_next != j:
            t = self._log_ns[j]
            self._gen = self._bag.messages({self.topic}, start=t)
            first = self._log_ns.index(t)  # messages sharing the log time come in the same order
            for _ in range(j - first):
                next(self._gen)
        try:
            _, _, msg, where = next(self._gen)
        except StopIteration:
            raise DatasetError(f"{self.path}: the message {j} of {self.topic} is gone (the bag changed?)") from None
        self._gen_next = j + 1
        return msg, where

    def _get(self, i: int) -> Frame:
        j = int(self._keep[i])
        msg, where = self._raw(j)
        if self.msgtype == POINTCLOUD2:
            pts, extras = pointcloud2_to_xyz(msg, where)
        else:
            pts, extras = laserscan_to_xy(msg, where)
        extras["topic"] = self.topic
        return Frame(points=pts, pose=None if self._poses is None else self._poses[i],
                     timestamp=self._stamps[j] / 1e9, index=i, extras=extras)


def describe_bag(path: PathLike) -> List[str]:
    """Lines for ``bevstruct info``: every topic with its type, count, rate and
    frames, and the tf edges."""
    _need_rosbags()
    ds_topics: Dict[str, List[int]] = {}
    frames: Dict[str, set] = {}
    edges: Dict[Tuple[str, str], List[Any]] = {}
    bag = BagFile(Path(path))
    topics = bag.topics()
    for topic, log_ns, msg, _ in bag.messages(set(topics)):
        ds_topics.setdefault(topic, []).append(log_ns)
        ty = topics[topic][0]
        if ty == TFMESSAGE:
            for tr in msg.transforms:
                key = (str(tr.header.frame_id).lstrip("/"), str(tr.child_frame_id).lstrip("/"))
                edges.setdefault(key, [0, "static" in topic])[0] += 1
        elif ty in (POINTCLOUD2, LASERSCAN, ODOMETRY, POSESTAMPED):
            f = str(msg.header.frame_id)
            if ty == ODOMETRY:
                f += f" -> {msg.child_frame_id}"
            frames.setdefault(topic, set()).add(f)
    bag.close()
    out = []
    for t, (ty, n) in sorted(topics.items()):
        ts = ds_topics.get(t, [])
        rate = (len(ts) - 1) / ((ts[-1] - ts[0]) / 1e9) if len(ts) > 1 and ts[-1] > ts[0] else float("nan")
        fr = ", ".join(sorted(frames.get(t, ()))) or "-"
        rate_s = f"{rate:.2f} Hz" if math.isfinite(rate) else "- Hz"
        out.append(f"{t}: {ty}, {n} messages, {rate_s}, frame {fr}")
    for (parent, child), (n, static) in sorted(edges.items()):
        out.append(f"tf{'_static' if static else ''} {parent} -> {child}: {n} transforms")
    return out


def guess(p: Path) -> int:
    try:
        if p.is_dir():
            meta = p / "metadata.yaml"
            return 20 if meta.is_file() and "rosbag2_bagfile_information" in meta.read_text(errors="replace") else 0
        if not p.is_file():
            return 0
        suffix = p.suffix.lower()
        if suffix not in (".bag", ".mcap", ".db3"):
            return 0
        with open(p, "rb") as f:
            head = f.read(16)
        if suffix == ".bag":
            return 20 if head.startswith(b"#ROSBAG V2.0") else 5
        if suffix == ".mcap":
            return 20 if head.startswith(b"\x89MCAP") else 5
        return 20 if head.startswith(b"SQLite format 3") else 5
    except OSError:
        return 0
