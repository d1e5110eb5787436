#!/usr/bin/env python3
"""Bags written and read by `rosbags` (an implementation nobody on this project wrote).

    make_bags.py --repo ROOT write OUT     # OUT/<type>_<storage>/ : rosbag2 dirs (version 8),
                                           # type in dvl_beams, marine_dvl, wl_dvl; storage in mcap, sqlite3
    make_bags.py --repo ROOT check FILE    # read an MCAP written by `dvl_gapfill replay`, deserialize
                                           # every message of every topic, print JSON counts per topic
    make_bags.py --repo ROOT pings JSON OUT --kind KIND --storage mcap|sqlite3
                                           # a rosbag2 dir OUT of the pings in JSON
                                           # ([{"stamp": s, "beams": [4], "valid": [4], "velocity": [3]}, ...])
                                           # as KIND messages on /dvl/beams (training tests)

Pings: 60 at 5 Hz (stamps 1000.0 + k/5 s), beams from a smooth velocity with the
MissBeamNet geometry sign pattern, beams 1 and 2 missing on pings 20..29, beam 3
on ping 40, all beams on ping 50 (no velocity then). A FluidPressure topic at
the same stamps. Exit 0 ok, 1 failure, 2 setup error.
"""

import argparse
import json
import math
import sys
from pathlib import Path

try:
    import numpy as np
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from typestore import make_store
except ImportError as exc:  # pragma: no cover
    print(f"rosbags is not importable ({exc}): run `pip install rosbags==0.11.9`", file=sys.stderr)
    sys.exit(2)

N = 60
RATE = 5.0
T0 = 1000.0


def missing(k):
    if 20 <= k < 30:
        return {0, 1}
    if k == 40:
        return {2}
    if k == 50:
        return {0, 1, 2, 3}
    return set()


def beams(k):
    t = k / RATE
    vx, vy, vz = 1.2 + 0.1 * math.sin(0.3 * t), 0.1 * math.cos(0.2 * t), 0.05
    s, c = math.sin(math.radians(30)), math.cos(math.radians(30))
    # four Janus beams at 30 deg, azimuths 45, 135, 225, 315 (any fixed geometry will do here)
    out = []
    for az in (45.0, 135.0, 225.0, 315.0):
        a = math.radians(az)
        out.append(s * math.cos(a) * vx + s * math.sin(a) * vy + c * vz)
    return out


def stamp(ts, k):
    t = T0 + k / RATE
    sec = int(t)
    return ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t - sec) * 1e9)))


def header(ts, k):
    return ts.types["std_msgs/msg/Header"](stamp=stamp(ts, k), frame_id="dvl_link")


def message(ts, kind, k):
    T = ts.types
    b = beams(k)
    miss = missing(k)
    if kind == "dvl_beams":
        return "dvl_gapfill_msgs/msg/DvlBeams", T["dvl_gapfill_msgs/msg/DvlBeams"](
            header=header(ts, k),
            velocity=np.array([0.0 if i in miss else b[i] for i in range(4)], dtype=np.float64),
            valid=np.array([i not in miss for i in range(4)], dtype=np.bool_),
            range=np.array([float("nan")] * 4, dtype=np.float64),
            velocity_variance=np.zeros(4, dtype=np.float64),
            altitude=20.0,
        )
    if kind == "marine_dvl":
        v3 = T["geometry_msgs/msg/Vector3"]
        return "marine_acoustic_msgs/msg/Dvl", T["marine_acoustic_msgs/msg/Dvl"](
            header=header(ts, k), velocity_mode=1, dvl_type=0, velocity=v3(x=0.0, y=0.0, z=0.0),
            velocity_covar=np.array([-1.0] * 9, dtype=np.float64), altitude=20.0, course_gnd=0.0, speed_gnd=0.0,
            num_good_beams=4 - len(miss), sound_speed=1500.0, beam_ranges_valid=False, beam_velocities_valid=True,
            beam_unit_vec=[v3(x=0.0, y=0.0, z=1.0)] * 4,
            range=np.array([float("nan")] * 4, dtype=np.float64), range_covar=np.zeros(4, dtype=np.float32),
            beam_quality=np.zeros(4, dtype=np.float32),
            beam_velocity=np.array([float("nan") if i in miss else b[i] for i in range(4)], dtype=np.float32),
            beam_velocity_covar=np.array([-1.0] * 4, dtype=np.float32),
        )
    if kind == "wl_dvl":
        v3 = T["geometry_msgs/msg/Vector3"]
        bs = [T["dvl_msgs/msg/DVLBeam"](id=i, velocity=0.0 if i in miss else b[i], distance=20.0, rssi=-40.0, nsd=-90.0,
                                       valid=i not in miss) for i in range(4)]
        return "dvl_msgs/msg/DVL", T["dvl_msgs/msg/DVL"](
            header=header(ts, k), time=0.0, velocity=v3(x=0.0, y=0.0, z=0.0), fom=0.0,
            covariance=np.zeros(9, dtype=np.float64), altitude=20.0, beams=bs, velocity_valid=len(miss) == 0,
            status=0, time_of_validity=0, time_of_transmission=0, form="json_v3")
    raise ValueError(kind)


def write(repo: Path, out: Path) -> int:
    ts = make_store(repo)
    for kind in ("dvl_beams", "marine_dvl", "wl_dvl"):
        for storage, plugin in (("mcap", StoragePlugin.MCAP), ("sqlite3", StoragePlugin.SQLITE3)):
            path = out / f"{kind}_{storage}"
            with Writer(path, version=8, storage_plugin=plugin) as w:
                typ, _ = message(ts, kind, 0)
                conn = w.add_connection("/dvl/beams", typ, typestore=ts)
                pconn = w.add_connection("/pressure", "sensor_msgs/msg/FluidPressure", typestore=ts)
                for k in range(N):
                    t_ns = int(round((T0 + k / RATE) * 1e9))
                    typ, msg = message(ts, kind, k)
                    w.write(conn, t_ns, ts.serialize_cdr(msg, typ))
                    p = ts.types["sensor_msgs/msg/FluidPressure"](header=header(ts, k), fluid_pressure=101325.0 + 1025 * 9.80665 * 15.0, variance=0.0)
                    w.write(pconn, t_ns + 1000, ts.serialize_cdr(p, "sensor_msgs/msg/FluidPressure"))
    return 0


def message_of_ping(ts, kind, ping):
    """One ping of a JSON list as a KIND message (the DVL's own velocity only when all four beams are valid)."""
    T = ts.types
    sec = int(ping["stamp"])
    hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((ping["stamp"] - sec) * 1e9)) % 1_000_000_000),
                                   frame_id="dvl_link")
    b, ok = ping["beams"], ping["valid"]
    v3 = T["geometry_msgs/msg/Vector3"]
    full = all(ok)
    vel = v3(x=ping["velocity"][0], y=ping["velocity"][1], z=ping["velocity"][2]) if full else v3(x=0.0, y=0.0, z=0.0)
    if kind == "dvl_beams":
        return "dvl_gapfill_msgs/msg/DvlBeams", T["dvl_gapfill_msgs/msg/DvlBeams"](
            header=hdr, velocity=np.array([b[i] if ok[i] else 0.0 for i in range(4)], dtype=np.float64),
            valid=np.array(ok, dtype=np.bool_), range=np.array([float("nan")] * 4, dtype=np.float64),
            velocity_variance=np.zeros(4, dtype=np.float64), altitude=20.0)
    if kind == "marine_dvl":
        return "marine_acoustic_msgs/msg/Dvl", T["marine_acoustic_msgs/msg/Dvl"](
            header=hdr, velocity_mode=1, dvl_type=0, velocity=vel,
            velocity_covar=np.array([-1.0] * 9, dtype=np.float64), altitude=20.0, course_gnd=0.0, speed_gnd=0.0,
            num_good_beams=sum(ok), sound_speed=1500.0, beam_ranges_valid=False, beam_velocities_valid=True,
            beam_unit_vec=[v3(x=0.0, y=0.0, z=1.0)] * 4,
            range=np.array([float("nan")] * 4, dtype=np.float64), range_covar=np.zeros(4, dtype=np.float32),
            beam_quality=np.zeros(4, dtype=np.float32),
            beam_velocity=np.array([b[i] if ok[i] else float("nan") for i in range(4)], dtype=np.float32),
            beam_velocity_covar=np.array([-1.0] * 4, dtype=np.float32))
    if kind == "wl_dvl":
        bs = [T["dvl_msgs/msg/DVLBeam"](id=i, velocity=b[i] if ok[i] else 0.0, distance=20.0, rssi=-40.0, nsd=-90.0, valid=bool(ok[i]))
              for i in range(4)]
        return "dvl_msgs/msg/DVL", T["dvl_msgs/msg/DVL"](
            header=hdr, time=0.0, velocity=vel, fom=0.0, covariance=np.zeros(9, dtype=np.float64), altitude=20.0, beams=bs,
            velocity_valid=full, status=0, time_of_validity=0, time_of_transmission=0, form="json_v3")
    raise ValueError(kind)


def pings(repo: Path, src: Path, out: Path, kind: str, storage: str) -> int:
    ts = make_store(repo)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    data = json.loads(src.read_text())
    with Writer(out, version=8, storage_plugin=plugin) as w:
        typ, _ = message_of_ping(ts, kind, data[0])
        conn = w.add_connection("/dvl/beams", typ, typestore=ts)
        for ping in data:
            typ, msg = message_of_ping(ts, kind, ping)
            w.write(conn, int(round(ping["stamp"] * 1e9)), ts.serialize_cdr(msg, typ))
    return 0


def check(repo: Path, file: Path) -> int:
    counts = {}
    first = {}
    with Reader(file) as r:
        ts = get_typestore(Stores.EMPTY)
        for c in r.connections:
            # every type from the bag's own embedded schema, as a third-party tool would
            ts.register(get_types_from_msg(c.msgdef.data, c.msgtype) if c.msgdef.data else {})
        for conn, t, raw in r.messages():
            msg = ts.deserialize_cdr(raw, conn.msgtype)
            counts.setdefault(conn.topic, 0)
            counts[conn.topic] += 1
            if conn.msgtype == "geometry_msgs/msg/TwistWithCovarianceStamped":
                first.setdefault(conn.topic, [repr(float(msg.twist.twist.linear.x)), repr(float(msg.twist.covariance[0]))])
            if conn.msgtype == "dvl_gapfill_msgs/msg/GapFillStatus":
                first.setdefault(conn.topic, msg.pattern)
            if conn.msgtype == "diagnostic_msgs/msg/DiagnosticArray":
                first.setdefault(conn.topic, msg.status[0].name)
        types = {c.topic: c.msgtype for c in r.connections}
    print(json.dumps({"counts": counts, "types": types, "first": first}))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repo", type=Path, required=True)
    ap.add_argument("cmd", choices=["write", "check", "pings"])
    ap.add_argument("path", type=Path)
    ap.add_argument("out", type=Path, nargs="?")
    ap.add_argument("--kind", choices=["dvl_beams", "marine_dvl", "wl_dvl"], default="dvl_beams")
    ap.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap")
    a = ap.parse_args()
    try:
        if a.cmd == "pings":
            return pings(a.repo, a.path, a.out, a.kind, a.storage)
        return write(a.repo, a.path) if a.cmd == "write" else check(a.repo, a.path)
    except Exception as exc:  # noqa: BLE001
        print(f"make_bags.py {a.cmd}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
