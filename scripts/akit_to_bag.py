#!/usr/bin/env python3
"""Convert one A-KIT trajectory folder (dvl.csv + gt.csv) into a rosbag2 MCAP bag.

Usage: python3 scripts/akit_to_bag.py TRAJECTORY_DIR OUT_BAG [--epoch S] [--overwrite]

TRAJECTORY_DIR holds `dvl.csv` and `gt.csv` of one A-KIT trajectory (the shared copy:
../shared/data/akit/trajectoryN, see its README.md). OUT_BAG is the rosbag2 directory to
create (storage MCAP, bag version 8); it must not exist unless --overwrite. Needs
`rosbags==0.11.9` and numpy (scripts/test.sh installs both). The data is only read: never copy
it into the repository.

Time: every header stamp is EPOCH + the row's `Time [s]` (EPOCH default 1654646400 s =
2022-06-08T00:00:00Z, the recording's day), in integer nanoseconds; every bag log time equals
its message's header stamp. The INS (gt.csv) rows are written at their own Time, unshifted:
the data set's one-row INS-to-DVL offset (README) is left in the data, for the node's
`depth.time_offset_s` / `attitude.time_offset_s` (fitted by `calibrate` or set from
scripts/akit_eval.py's fit) to handle. At equal stamps the gt topics are written BEFORE the DVL
message (pressure, imu, odometry, then beams), so a driver pairing aiding data at the DVL stamp
(+ an offset) already has it.

Topics written:

* `/dvl/beams`, `dvl_gapfill_msgs/msg/DvlBeams` (msg/msg/DvlBeams.msg), one message per
  dvl.csv row, in file order. The four along-beam velocities are synthesized from the DVL's own
  body-frame velocity v = (DVL X, DVL Y, DVL Z) as y = A·v in the Teledyne Workhorse geometry of
  config/presets/teledyne_workhorse.yaml: tilt θ = 30°, azimuths ψ = 45/135/225/315°, signs +1,
  row i b_i = [cos ψ_i sin θ, sin ψ_i sin θ, cos θ] (as MissBeamNet synthesized its beams; no
  noise is added, so the four-beam solve returns v exactly and one missing beam is exactly
  solvable). valid all true, range NaN, velocity_variance NaN (unknown), altitude NaN;
  frame_id "dvl". The DVL frame is the data's body frame (x forward, y right, z down: FRD).
* `/pressure`, `sensor_msgs/msg/FluidPressure`, one per gt.csv row: fluid_pressure =
  101325 + 1025·9.80665·depth Pa with depth = −Altitude (the node's default depth.p_atm_pa,
  depth.rho_kg_m3, depth.gravity_mps2, so the node reads the depth back), variance 0;
  frame_id "base_link".
* `/imu/data`, `sensor_msgs/msg/Imu`, one per gt.csv row: orientation per REP-103/REP-145,
  the rotation of the body frame FLU (x forward, y left, z up) into the world frame ENU,
  R_enu_flu = T·R_ned_frd·F with R_ned_frd = Rz(yaw)·Ry(pitch)·Rx(roll) from gt's NED roll,
  pitch, yaw (body FRD → NED), T = [[0,1,0],[1,0,0],[0,0,−1]] (NED → ENU) and
  F = diag(1,−1,−1) (FLU → FRD). orientation_covariance all 0 (a known orientation);
  angular_velocity and linear_acceleration zero with covariance[0] = −1 (not provided: the
  raw IMU is not in the data set); frame_id "base_link".
* `/ins/odometry`, `nav_msgs/msg/Odometry`, one per gt.csv row, all in NED (a truth for dead
  reckoning): header.frame_id "ned", child_frame_id "base_link_frd"; pose.position the local
  NED position in metres from the first gt row, from latitude/longitude/altitude with a
  flat-earth (local tangent plane) approximation at the first row (WGS-84 meridian and prime
  vertical radii there; under 1 mm error over these trajectories' few hundred metres);
  pose.orientation R_ned_frd (the same attitude as the Imu's, expressed in NED/FRD, the frames
  this message names); twist.linear the INS's NED velocity (V North/East/Down; note: the
  world frame, not the child frame of nav_msgs' convention), twist.angular 0; covariances 0
  (post-processed solution, no covariance given).

Errors (a missing file, a bad header, a row with the wrong column count or a non-number, no
rows, times going backwards, an existing OUT_BAG) print one line naming the file and exit 2.
Exit 0 ok, 1 an unexpected failure while writing.
"""

import argparse
import csv
import math
import shutil
import sys
from pathlib import Path

DVL_COLUMNS = ["Time [s]", "DVL X [m/s]", "DVL Y [m/s]", "DVL Z [m/s]"]
GT_COLUMNS = [
    "Time [s]", "Longitude [rad]", "Latitude [rad]", "Altitude [m]",
    "V North [m/s]", "V East [m/s]", "V Down [m/s]", "Roll [rad]", "Pitch [rad]", "Yaw [rad]",
]
# config/presets/teledyne_workhorse.yaml
TILT_DEG = 30.0
AZIMUTHS_DEG = (45.0, 135.0, 225.0, 315.0)
SIGNS = (1.0, 1.0, 1.0, 1.0)
# config/params.yaml depth.* defaults
P_ATM_PA = 101325.0
RHO_KG_M3 = 1025.0
GRAVITY_MPS2 = 9.80665
# WGS-84
WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3
DEFAULT_EPOCH_S = 1654646400  # 2022-06-08T00:00:00Z


class UsageError(Exception):
    """A problem with the input or the command line (exit 2)."""


def read_table(path: Path, columns):
    """Rows of the CSV `path` as lists of floats, after checking its header is `columns`."""
    if not path.is_file():
        raise UsageError(f"{path}: no such file")
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise UsageError(f"{path}: empty file (expected the header {','.join(columns)})")
    header = [c.strip() for c in rows[0]]
    if header != columns:
        raise UsageError(f"{path}: bad header {rows[0]!r}: expected {columns!r}")
    out = []
    for n, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(columns):
            raise UsageError(f"{path}:{n}: {len(row)} columns, expected {len(columns)}")
        try:
            vals = [float(c) for c in row]
        except ValueError:
            raise UsageError(f"{path}:{n}: not a number in {row!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise UsageError(f"{path}:{n}: non-finite value in {row!r}")
        out.append(vals)
    if not out:
        raise UsageError(f"{path}: no data rows")
    for n in range(1, len(out)):
        if out[n][0] < out[n - 1][0]:
            raise UsageError(f"{path}:{n + 2}: Time {out[n][0]} goes backwards (previous {out[n - 1][0]})")
    return out


def beam_matrix(np):
    """The 4x3 Workhorse beam matrix A (rows s_i·[cos ψ_i sin θ, sin ψ_i sin θ, cos θ])."""
    th = math.radians(TILT_DEG)
    return np.array([[s * math.cos(math.radians(a)) * math.sin(th), s * math.sin(math.radians(a)) * math.sin(th), s * math.cos(th)]
                     for a, s in zip(AZIMUTHS_DEG, SIGNS)])


def rot_ned_frd(np, roll, pitch, yaw):
    """R = Rz(yaw)·Ry(pitch)·Rx(roll): body FRD → NED."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def rot_enu_flu(np, r_ned_frd):
    """The same attitude as REP-103/145 use it: body FLU → world ENU."""
    t = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    f = np.diag([1.0, -1.0, -1.0])
    return t @ r_ned_frd @ f


def quaternion(m):
    """Unit quaternion (x, y, z, w), w >= 0, of the rotation matrix `m` (Shepperd's method)."""
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x, y, z = 0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2])
        w, x, y, z = (m[2][1] - m[1][2]) / s, 0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s
    elif m[1][1] > m[2][2]:
        s = 2.0 * math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2])
        w, x, y, z = (m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1])
        w, x, y, z = (m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    sign = -1.0 if w < 0.0 else 1.0
    return tuple(sign * c / n for c in (x, y, z, w))


def local_ned(lat0, lon0, alt0, lat, lon, alt):
    """Flat-earth NED offset (m) of (lat, lon, alt) from (lat0, lon0, alt0), radians and metres."""
    s2 = math.sin(lat0) ** 2
    r_n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * s2)  # prime vertical radius
    r_m = r_n * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2)  # meridian radius
    return ((lat - lat0) * (r_m + alt0), (lon - lon0) * (r_n + alt0) * math.cos(lat0), -(alt - alt0))


def make_store(repo: Path):
    """rosbags' ROS 2 Humble types plus this project's DvlBeams (msg/msg/DvlBeams.msg)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    msg = repo / "msg" / "msg" / "DvlBeams.msg"
    if not msg.is_file():
        raise UsageError(f"{msg}: no such file (the message definition this script registers)")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    ts.register(get_types_from_msg(msg.read_text(), "dvl_gapfill_msgs/msg/DvlBeams"))
    return ts


def stamp_ns(epoch_s: int, t: float) -> int:
    """Header stamp in integer nanoseconds: EPOCH + Time."""
    return epoch_s * 1_000_000_000 + int(round(t * 1e9))


def messages(ts, np, dvl_rows, gt_rows, epoch_s):
    """(log time ns, order, topic, type, message) of every message, in bag order."""
    T = ts.types

    def header(ns, frame):
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                                        frame_id=frame)

    v3 = T["geometry_msgs/msg/Vector3"]
    quat = T["geometry_msgs/msg/Quaternion"]
    a = beam_matrix(np)
    nan4 = np.full(4, float("nan"), dtype=np.float64)
    out = []
    for row in dvl_rows:
        ns = stamp_ns(epoch_s, row[0])
        y = a @ np.array(row[1:4], dtype=np.float64)
        msg = T["dvl_gapfill_msgs/msg/DvlBeams"](header=header(ns, "dvl"), velocity=y.astype(np.float64), valid=np.ones(4, dtype=np.bool_),
                                                 range=nan4.copy(), velocity_variance=nan4.copy(), altitude=float("nan"))
        out.append((ns, 1, "/dvl/beams", "dvl_gapfill_msgs/msg/DvlBeams", msg))
    lat0, lon0, alt0 = gt_rows[0][2], gt_rows[0][1], gt_rows[0][3]
    zeros9 = np.zeros(9, dtype=np.float64)
    unknown9 = np.zeros(9, dtype=np.float64)
    unknown9[0] = -1.0
    for t, lon, lat, alt, vn, ve, vd, roll, pitch, yaw in gt_rows:
        ns = stamp_ns(epoch_s, t)
        depth = -alt
        p = T["sensor_msgs/msg/FluidPressure"](header=header(ns, "base_link"), fluid_pressure=P_ATM_PA + RHO_KG_M3 * GRAVITY_MPS2 * depth,
                                               variance=0.0)
        out.append((ns, 0, "/pressure", "sensor_msgs/msg/FluidPressure", p))
        r_ned = rot_ned_frd(np, roll, pitch, yaw)
        qx, qy, qz, qw = quaternion(rot_enu_flu(np, r_ned))
        imu = T["sensor_msgs/msg/Imu"](header=header(ns, "base_link"), orientation=quat(x=qx, y=qy, z=qz, w=qw),
                                       orientation_covariance=zeros9.copy(), angular_velocity=v3(x=0.0, y=0.0, z=0.0),
                                       angular_velocity_covariance=unknown9.copy(), linear_acceleration=v3(x=0.0, y=0.0, z=0.0),
                                       linear_acceleration_covariance=unknown9.copy())
        out.append((ns, 0, "/imu/data", "sensor_msgs/msg/Imu", imu))
        n, e, d = local_ned(lat0, lon0, alt0, lat, lon, alt)
        ox, oy, oz, ow = quaternion(r_ned)
        pose = T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=n, y=e, z=d), orientation=quat(x=ox, y=oy, z=oz, w=ow)),
            covariance=np.zeros(36, dtype=np.float64))
        twist = T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=v3(x=vn, y=ve, z=vd), angular=v3(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36, dtype=np.float64))
        odom = T["nav_msgs/msg/Odometry"](header=header(ns, "ned"), child_frame_id="base_link_frd", pose=pose, twist=twist)
        out.append((ns, 0, "/ins/odometry", "nav_msgs/msg/Odometry", odom))
    # by stamp; at equal stamps gt (order 0) before the DVL (order 1); stable otherwise
    out.sort(key=lambda m: (m[0], m[1]))
    return out


def convert(src: Path, dst: Path, epoch_s: int, overwrite: bool) -> int:
    """Write the bag; returns the number of messages written."""
    try:
        import numpy as np
        from rosbags.rosbag2 import StoragePlugin, Writer
    except ImportError as exc:
        raise UsageError(f"rosbags or numpy is not importable ({exc}): run `python3 -m pip install rosbags==0.11.9 numpy`") from None
    if not src.is_dir():
        raise UsageError(f"{src}: not a directory (expected an A-KIT trajectory folder with dvl.csv and gt.csv)")
    dvl_rows = read_table(src / "dvl.csv", DVL_COLUMNS)
    gt_rows = read_table(src / "gt.csv", GT_COLUMNS)
    ts = make_store(Path(__file__).resolve().parent.parent)
    if dst.exists():
        if not overwrite:
            raise UsageError(f"{dst}: exists (pass --overwrite to replace it)")
        shutil.rmtree(dst) if dst.is_dir() else dst.unlink()
    msgs = messages(ts, np, dvl_rows, gt_rows, epoch_s)
    with Writer(dst, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for topic, typ in (("/dvl/beams", "dvl_gapfill_msgs/msg/DvlBeams"), ("/pressure", "sensor_msgs/msg/FluidPressure"),
                           ("/imu/data", "sensor_msgs/msg/Imu"), ("/ins/odometry", "nav_msgs/msg/Odometry")):
            conns[topic] = w.add_connection(topic, typ, typestore=ts)
        for ns, _, topic, typ, msg in msgs:
            w.write(conns[topic], ns, ts.serialize_cdr(msg, typ))
    return len(msgs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("trajectory", type=Path, help="A-KIT trajectory folder with dvl.csv and gt.csv")
    ap.add_argument("out", type=Path, help="rosbag2 directory to write (MCAP storage)")
    ap.add_argument("--epoch", type=int, default=DEFAULT_EPOCH_S,
                    help=f"stamp of Time = 0, integer s since 1970 (default {DEFAULT_EPOCH_S} = 2022-06-08T00:00:00Z)")
    ap.add_argument("--overwrite", action="store_true", help="replace OUT if it exists")
    ap.add_argument("--quiet", action="store_true", help="no summary line")
    a = ap.parse_args(argv)
    try:
        n = convert(a.trajectory, a.out, a.epoch, a.overwrite)
    except UsageError as exc:
        print(f"akit_to_bag.py: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001
        print(f"akit_to_bag.py: writing {a.out}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    if not a.quiet:
        print(f"akit_to_bag.py: wrote {a.out} ({n} messages) from {a.trajectory}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
