"""Laser logs with poses: CARMEN logs and ROS 1 / ROS 2 bags, to maps and place datasets."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .dataset import Dataset
from .errors import DatasetError, check_map_cells
from .grid import GridMap, local_grids, virtual_scan
from .mapping import OccupancyMapper

__all__ = [
    "LaserScan",
    "from_log",
    "map_from_scans",
    "read_bag",
    "read_carmen",
    "write_bag",
    "write_carmen",
]


@dataclass
class LaserScan:
    """One laser scan: ranges (m), beam angles relative to the sensor, sensor pose in the world."""

    ranges: np.ndarray
    angles: np.ndarray
    pose: tuple[float, float, float]
    time: float = 0.0
    max_range: float = 30.0


# --------------------------------------------------------------------------- CARMEN
def _carmen_angles(n: int) -> np.ndarray:
    # CARMEN front lasers: 180 degrees starting at -90; 180/181 beams at 1 degree, 360/361 at 0.5
    res = math.pi / 180 if n in (180, 181) else math.pi / 360 if n in (360, 361) else math.pi / (n - 1)
    return -math.pi / 2 + np.arange(n) * res


def read_carmen(path, max_range: float = 30.0) -> list[LaserScan]:
    """Read FLASER / RLASER / ROBOTLASER1 lines (with their corrected laser poses) of a CARMEN log."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"CARMEN log not found: {path}")
    scans: list[LaserScan] = []
    with path.open(encoding="utf-8", errors="strict") as fh:
        lines = _text_lines(fh, path, "a CARMEN log")
        for lineno, line in lines:
            tok = line.split()
            if not tok or tok[0].startswith("#"):
                continue
            try:
                if tok[0] in ("FLASER", "RLASER"):
                    n = int(tok[1])
                    if n < 2:
                        raise ValueError(f"{n} beams; a laser line needs at least 2")
                    ranges = np.asarray(tok[2: 2 + n], dtype=float)
                    x, y, th = (float(v) for v in tok[2 + n: 5 + n])
                    t = float(tok[8 + n]) if len(tok) > 8 + n else float(len(scans))
                    scans.append(LaserScan(ranges, _carmen_angles(n), (x, y, th), t, max_range))
                elif tok[0] == "ROBOTLASER1":
                    start, _fov, res, mrange = (float(v) for v in tok[2:6])
                    n = int(tok[8])
                    if n < 2:
                        raise ValueError(f"{n} beams; a laser line needs at least 2")
                    ranges = np.asarray(tok[9: 9 + n], dtype=float)
                    if len(ranges) != n:
                        raise ValueError(f"{len(ranges)} ranges for {n} beams")
                    k = 9 + n
                    n_rem = int(tok[k])
                    k += 1 + n_rem
                    x, y, th = (float(v) for v in tok[k: k + 3])
                    t = float(tok[k + 11]) if len(tok) > k + 11 else float(len(scans))
                    scans.append(LaserScan(ranges, start + np.arange(n) * res, (x, y, th), t,
                                           mrange if mrange > 0 else max_range))
                else:
                    continue
                _check_scan(scans[-1])
            except (ValueError, IndexError) as err:
                raise DatasetError(f"{path}:{lineno}: malformed {tok[0]} line ({err})") from None
    if not scans:
        raise DatasetError(f"{path}: no laser scans found (expected FLASER, RLASER or ROBOTLASER1 "
                         "lines with poses)")
    return scans


def _text_lines(fh, path: Path, what: str):
    lineno = 0
    try:
        for lineno, line in enumerate(fh, start=1):  # noqa: B007 - used in the message
            yield lineno, line
    except UnicodeDecodeError as err:
        raise DatasetError(f"{path}:{lineno + 1}: not {what} (a text file); byte "
                           f"{err.object[err.start:err.start + 1]!r} is not UTF-8") from None


def _check_scan(s: LaserScan) -> None:
    if not all(math.isfinite(v) for v in s.pose):
        raise ValueError(f"pose {s.pose} is not finite")
    if not (math.isfinite(s.max_range) and s.max_range > 0):
        raise ValueError(f"max range {s.max_range} must be a finite number > 0")
    if len(s.ranges) != len(s.angles) or len(s.ranges) < 2:
        raise ValueError(f"{len(s.ranges)} ranges for {len(s.angles)} beams")


def write_carmen(path, scans: list[LaserScan]) -> Path:
    """Write scans as ROBOTLASER1 lines (laser pose = robot pose)."""
    path = Path(path)
    lines = ["# CARMEN log written by spnkit_dgsm", ("# ROBOTLASER1 laser_type start_angle fov "
             "angular_res max_range accuracy remission_mode num_readings [ranges] num_remissions "
             "laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv fsafe ssafe turn "
             "timestamp host logger_timestamp")]
    for s in scans:
        a = np.asarray(s.angles)
        res = float(a[1] - a[0]) if len(a) > 1 else 0.0
        r = np.where(np.isfinite(s.ranges), s.ranges, s.max_range)
        x, y, th = s.pose
        lines.append(" ".join(
            ["ROBOTLASER1", "0", f"{a[0]:.6f}", f"{a[-1] - a[0]:.6f}", f"{res:.8f}",
             f"{s.max_range:.3f}", "0.01", "0", str(len(r))] + [f"{v:.3f}" for v in r] +
            ["0"] + [f"{x:.4f}", f"{y:.4f}", f"{th:.6f}"] * 2 +
            ["0", "0", "0", "0", "0", f"{s.time:.6f}", "sim", f"{s.time:.6f}"]))
    path.write_text("\n".join(lines) + "\n")
    return path


# --------------------------------------------------------------------------- ROS bags
def _yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def _stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


class _TfTree:
    """Planar transforms parent <- child over time (latest at or before the query time)."""

    def __init__(self) -> None:
        self.edges: dict[str, tuple[str, list[float], list[tuple[float, float, float]]]] = {}

    def add(self, parent: str, child: str, t: float, x: float, y: float, yaw: float) -> None:
        parent, child = parent.lstrip("/"), child.lstrip("/")
        e = self.edges.setdefault(child, (parent, [], []))
        e[1].append(t)
        e[2].append((x, y, yaw))

    def lookup(self, fixed: str, frame: str, t: float) -> tuple[float, float, float] | None:
        x, y, th = 0.0, 0.0, 0.0
        frame = frame.lstrip("/")
        seen = 0
        while frame != fixed:
            if frame not in self.edges or seen > 50:
                return None
            parent, times, vals = self.edges[frame]
            i = int(np.searchsorted(np.asarray(times), t, side="right")) - 1
            px, py, pth = vals[max(i, 0)]
            # pose of the current frame in parent = parent->child transform composed with (x, y, th)
            x, y = px + math.cos(pth) * x - math.sin(pth) * y, py + math.sin(pth) * x + math.cos(pth) * y
            th = pth + th
            frame = parent
            seen += 1
        return x, y, th


def read_bag(path, scan_topic: str | None = None, pose_topic: str | None = None,
             fixed_frame: str = "odom", laser_offset=(0.0, 0.0, 0.0)) -> list[LaserScan]:
    """Read ``sensor_msgs/LaserScan`` with poses from a ROS 1 ``.bag`` or ROS 2 bag directory.

    Poses come from ``nav_msgs/Odometry`` on ``pose_topic`` (the latest odometry
    at or before each scan; ``laser_offset`` is the laser pose on the robot), or,
    when no odometry topic exists (or ``pose_topic='tf'``), from ``/tf`` and
    ``/tf_static`` chains from the scan's frame to ``fixed_frame``.
    """
    import rosbags.highlevel  # noqa: F401 - a missing optional dependency is an ImportError

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"bag not found: {path}")
    try:
        raw, odom_t, odom_p, tree, use_tf = _read_bag_messages(path, scan_topic, pose_topic)
    except DatasetError:
        raise
    except Exception as err:  # noqa: BLE001 - rosbags raises many types on garbage input
        raise DatasetError(f"{path}: not a readable ROS bag ({type(err).__name__}: "
                           f"{str(err)[:200]})") from None
    return _bag_scans(path, raw, odom_t, odom_p, tree, use_tf, fixed_frame, laser_offset)


def _read_bag_messages(path: Path, scan_topic, pose_topic):
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        conns = reader.connections
        scans_c = [c for c in conns if c.msgtype == "sensor_msgs/msg/LaserScan" and
                   (scan_topic is None or c.topic == scan_topic)]
        if not scans_c:
            topics = sorted({f"{c.topic} ({c.msgtype})" for c in conns})
            raise DatasetError(f"{path}: no sensor_msgs/LaserScan messages"
                               f"{' on ' + scan_topic if scan_topic else ''}; topics: {topics}")
        odom_c = [c for c in conns if c.msgtype == "nav_msgs/msg/Odometry" and
                  (pose_topic in (None, c.topic))]
        tf_c = [c for c in conns if c.msgtype == "tf2_msgs/msg/TFMessage"]
        use_tf = pose_topic == "tf" or not odom_c
        if use_tf and not tf_c:
            raise DatasetError(f"{path}: no poses: need nav_msgs/Odometry or /tf messages")
        odom_t, odom_p = [], []
        tree = _TfTree()
        raw = []
        wanted = scans_c + (tf_c if use_tf else odom_c)
        for conn, _ts, data in reader.messages(connections=wanted):
            msg = reader.deserialize(data, conn.msgtype)
            if conn.msgtype == "sensor_msgs/msg/LaserScan":
                raw.append(msg)
            elif conn.msgtype == "nav_msgs/msg/Odometry":
                p = msg.pose.pose
                odom_t.append(_stamp(msg.header))
                odom_p.append((p.position.x, p.position.y, _yaw(p.orientation)))
            else:
                static = conn.topic.endswith("tf_static")
                for tr in msg.transforms:
                    tt = -np.inf if static else _stamp(tr.header)
                    q = tr.transform.rotation
                    tree.add(tr.header.frame_id, tr.child_frame_id, tt, tr.transform.translation.x,
                             tr.transform.translation.y, _yaw(q))
    return raw, odom_t, odom_p, tree, use_tf


def _bag_scans(path, raw, odom_t, odom_p, tree, use_tf, fixed_frame, laser_offset):
    order = np.argsort(odom_t) if odom_t else None
    ot = np.asarray(odom_t)[order] if odom_t else None
    op = np.asarray(odom_p)[order] if odom_p else None
    out: list[LaserScan] = []
    lx, ly, lth = (float(v) for v in laser_offset)
    for m in raw:
        t = _stamp(m.header)
        n = len(m.ranges)
        angles = m.angle_min + np.arange(n) * m.angle_increment
        ranges = np.asarray(m.ranges, dtype=float)
        ranges[(ranges < m.range_min)] = np.nan
        if use_tf:
            pose = tree.lookup(fixed_frame, m.header.frame_id, t)
            if pose is None:
                continue
        else:
            i = int(np.searchsorted(ot, t, side="right")) - 1
            if i < 0:
                continue
            x, y, th = op[i]
            pose = (x + math.cos(th) * lx - math.sin(th) * ly,
                    y + math.sin(th) * lx + math.cos(th) * ly, th + lth)
        scan = LaserScan(ranges, angles, pose, t, float(m.range_max))
        try:
            _check_scan(scan)
        except ValueError as err:
            raise DatasetError(f"{path}: scan at t={t:.3f}: {err}") from None
        out.append(scan)
    if not out:
        raise DatasetError(f"{path}: laser scans found but none has a pose (check pose_topic / "
                         f"fixed_frame={fixed_frame!r})")
    return out


def write_bag(path, scans: list[LaserScan], ros_version: int = 2, scan_topic: str = "/scan",
              odom_topic: str = "/odom", frame_id: str = "base_laser",
              poses: str = "odom") -> Path:
    """Write scans (LaserScan) and their poses to a ROS 1 ``.bag`` or ROS 2 bag.

    ``poses="odom"`` writes ``nav_msgs/Odometry`` (laser frame = robot frame);
    ``poses="tf"`` writes ``/tf`` odom -> base_link and ``/tf_static`` base_link -> laser.
    """
    if poses not in ("odom", "tf"):
        raise ValueError(f"poses must be 'odom' or 'tf', got {poses!r}")
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    store = get_typestore(Stores.ROS2_HUMBLE if ros_version == 2 else Stores.ROS1_NOETIC)
    T = store.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Scan, Odom = T["sensor_msgs/msg/LaserScan"], T["nav_msgs/msg/Odometry"]
    Pose, PoseCov = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/PoseWithCovariance"]
    Point, Quat = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    Twist, TwistCov = T["geometry_msgs/msg/Twist"], T["geometry_msgs/msg/TwistWithCovariance"]
    Vec = T["geometry_msgs/msg/Vector3"]
    def transform(t: float, parent: str, child: str, x: float, y: float, th: float):
        q = Quat(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))
        Stamped, Transform = T["geometry_msgs/msg/TransformStamped"], T["geometry_msgs/msg/Transform"]
        return Stamped(header=header(t, parent), child_frame_id=child,
                       transform=Transform(translation=Vec(x=x, y=y, z=0.0), rotation=q))

    def header(t: float, frame: str):
        sec = math.floor(t)
        stamp = Time(sec=sec, nanosec=round((t - sec) * 1e9))
        if ros_version == 2:
            return Header(stamp=stamp, frame_id=frame)
        return Header(seq=0, stamp=stamp, frame_id=frame)

    if ros_version == 2:
        from rosbags.rosbag2 import Writer

        writer = Writer(path, version=8)
        ser = store.serialize_cdr
    else:
        from rosbags.rosbag1 import Writer

        writer = Writer(path)
        ser = store.serialize_ros1
    with writer:
        cs = writer.add_connection(scan_topic, Scan.__msgtype__, typestore=store)
        if poses == "tf":
            if "tf2_msgs/msg/TFMessage" not in T:
                raise ValueError("this ROS type store has no tf2_msgs/TFMessage; use poses='odom'")
            TFMsg = T["tf2_msgs/msg/TFMessage"]
            ct = writer.add_connection("/tf", TFMsg.__msgtype__, typestore=store)
            cst = writer.add_connection("/tf_static", TFMsg.__msgtype__, typestore=store)
            t0 = scans[0].time if scans else 0.0
            static = TFMsg(transforms=[transform(t0, "base_link", frame_id, 0.0, 0.0, 0.0)])
            writer.write(cst, round(t0 * 1e9), ser(static, TFMsg.__msgtype__))
        else:
            co = writer.add_connection(odom_topic, Odom.__msgtype__, typestore=store)
        for s in scans:
            ns = round(s.time * 1e9)
            x, y, th = s.pose
            if poses == "tf":
                tfm = TFMsg(transforms=[transform(s.time, "odom", "base_link", x, y, th)])
                writer.write(ct, ns, ser(tfm, TFMsg.__msgtype__))
                writer.write(cs, ns + 1, ser(_scan_msg(Scan, header(s.time, frame_id), s),
                                             Scan.__msgtype__))
                continue
            q = Quat(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))
            odom = Odom(header=header(s.time, "odom"), child_frame_id="base_link",
                        pose=PoseCov(pose=Pose(position=Point(x=x, y=y, z=0.0), orientation=q),
                                     covariance=np.zeros(36)),
                        twist=TwistCov(twist=Twist(linear=Vec(x=0.0, y=0.0, z=0.0),
                                                   angular=Vec(x=0.0, y=0.0, z=0.0)),
                                       covariance=np.zeros(36)))
            writer.write(co, ns, ser(odom, Odom.__msgtype__))
            writer.write(cs, ns + 1, ser(_scan_msg(Scan, header(s.time, frame_id), s),
                                         Scan.__msgtype__))
    return path


def _scan_msg(Scan, header, s: LaserScan):
    a = np.asarray(s.angles)
    r = np.where(np.isfinite(s.ranges), s.ranges, s.max_range + 1.0).astype(np.float32)
    return Scan(header=header, angle_min=float(a[0]), angle_max=float(a[-1]),
                angle_increment=float(a[1] - a[0]), time_increment=0.0, scan_time=0.1,
                range_min=0.05, range_max=float(s.max_range), ranges=r,
                intensities=np.zeros(0, np.float32))


# --------------------------------------------------------------------------- logs -> data
def _bounds(scans: list[LaserScan], margin: float) -> tuple[float, float, float, float]:
    p = np.asarray([s.pose[:2] for s in scans])
    return p[:, 0].min() - margin, p[:, 1].min() - margin, p[:, 0].max() + margin, \
        p[:, 1].max() + margin


def map_from_scans(scans: list[LaserScan], resolution: float = 0.05,
                   max_range: float | None = None, max_cells: int | None = None) -> GridMap:
    """Integrate all scans into one occupancy map (log-odds, known poses).

    A map above ``max_cells`` cells (default :data:`~spnkit_dgsm.data.errors.MAX_MAP_CELLS`)
    is refused with :class:`DatasetError` before it is allocated.
    """
    mapper = _mapper(scans, resolution, max_range, max_cells, "scans")
    for s in scans:
        mapper.integrate(s.ranges, s.angles, s.pose, max_range or s.max_range)
    return mapper.map()


def _mapper(scans, resolution, max_range, max_cells=None, where="log") -> OccupancyMapper:
    if not (isinstance(resolution, (int, float)) and math.isfinite(resolution)
            and resolution > 0):
        raise ValueError(f"resolution: expected metres per cell > 0, got {resolution!r}")
    reach = max_range or max(s.max_range for s in scans)
    x0, y0, x1, y1 = _bounds(scans, min(reach, 30.0) + 1.0)
    check_map_cells((y1 - y0) / resolution, (x1 - x0) / resolution,
                    f"{where} (poses span x {x0:.1f}..{x1:.1f} m, y {y0:.1f}..{y1:.1f} m at "
                    f"{resolution} m per cell)", max_cells)
    return OccupancyMapper(resolution, (x1 - x0, y1 - y0), (x0, y0))


def from_log(path, rooms_json=None, label_map=None, fmt: str = "auto", resolution: float = 0.05,
             place_step: float = 0.5, online: bool = True, max_range: float | None = None,
             scan_max_range: float = 10.0, floor: int = 0, max_cells: int | None = None,
             **bag_options) -> Dataset:
    """Places along a logged trajectory (CARMEN log or ROS bag).

    Scans are integrated into a log-odds map; every ``place_step`` metres of
    travel a place is observed from the map as it was at that time
    (``online=True``) or from the final map. Places are labelled by the room
    outlines file if given (polygon containing the place, doorways first),
    otherwise left unlabelled (``''``).
    """
    path = Path(path)
    if fmt == "auto":
        fmt = "bag" if path.is_dir() or path.suffix in (".bag", ".db3", ".mcap") else "carmen"
    if fmt == "carmen":
        scans = read_carmen(path)
    elif fmt == "bag":
        scans = read_bag(path, **bag_options)
    else:
        raise ValueError(f"fmt must be 'auto', 'carmen' or 'bag', got {fmt!r}")
    if not (isinstance(place_step, (int, float)) and place_step > 0):
        raise ValueError(f"place_step: expected metres > 0, got {place_step!r}")
    mapper = _mapper(scans, resolution, max_range, max_cells, str(path))
    polar, cart, scan_out = [], [], []
    travelled = np.inf
    prev = None
    picks = []
    for i, s in enumerate(scans):
        mapper.integrate(s.ranges, s.angles, s.pose, max_range or s.max_range)
        if prev is not None:
            travelled += math.hypot(s.pose[0] - prev[0], s.pose[1] - prev[1])
        prev = s.pose
        if travelled >= place_step:
            travelled = 0.0
            picks.append(i)
            if online:
                w = mapper.window(s.pose[0], s.pose[1], max(scan_max_range, 5.1) + 0.2)
                p, c = local_grids(w, x=s.pose[0], y=s.pose[1])
                polar.append(p)
                cart.append(c)
                scan_out.append(virtual_scan(w, x=s.pose[0], y=s.pose[1],
                                             max_range=scan_max_range))
    px = np.asarray([scans[i].pose[0] for i in picks])
    py = np.asarray([scans[i].pose[1] for i in picks])
    pth = np.asarray([scans[i].pose[2] for i in picks])
    if not online:
        final = mapper.map()
        polar, cart = local_grids(final, x=px, y=py)
        scan_out = virtual_scan(final, x=px, y=py, max_range=scan_max_range)
    labels = np.full(len(picks), "", dtype=object)
    room_id = np.full(len(picks), -1)
    meta = {"source": "log", "log": str(path), "format": fmt, "resolution": resolution,
            "scan_max_range": float(scan_max_range), "n_scans": len(scans)}
    keep = np.ones(len(picks), dtype=bool)
    if rooms_json is not None:
        from .rosmap import label_points, read_rooms_json
        from .sources import resolve_labels

        labels, room_id = label_points(read_rooms_json(rooms_json), px, py)
        inside = labels != ""
        mapped, keep_l, classes = resolve_labels(labels[inside], label_map)
        labels = labels.astype(object)
        labels[inside] = mapped
        keep[np.nonzero(inside)[0][~keep_l]] = False
        meta.update(classes)
        meta["unlabelled_places"] = int((~inside).sum())
    sel = keep
    return Dataset(polar=np.asarray(polar).reshape(-1, *np.shape(polar)[1:])[sel],
                   cartesian=np.asarray(cart)[sel], scan=np.asarray(scan_out)[sel],
                   label=np.asarray(labels, dtype=str)[sel], floor=np.full(int(sel.sum()), floor),
                   x=px[sel], y=py[sel], theta=pth[sel], room_id=np.asarray(room_id)[sel],
                   metadata=meta)
