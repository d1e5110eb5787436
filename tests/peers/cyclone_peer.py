#!/usr/bin/env python3
"""A real third-party DDS peer for the dvl_gapfill node: Eclipse Cyclone DDS (Python).

Publishes DVL input messages read from a JSON file and records the node's
twists and statuses to a JSON file. Types mirror the ROS .msg definitions
(CDR has no field names: field order and types are what matter; cyclonedds 11
needs the explicit @dataclass on each IdlStruct), with the
ROS 2 DDS type names `pkg::msg::dds_::Name_` and topic prefix `rt/`.
ros2-client (RustDDS) speaks XCDR1 only, so every reader and writer uses
`Policy.DataRepresentation(use_cdrv0_representation=True)`.

Loopback only: run with CYCLONEDDS_URI restricting Cyclone to 127.0.0.1
(the Rust test sets it; see `loopback_config()` for the XML).

    pip install cyclonedds
    python3 tests/peers/cyclone_peer.py --domain 17 --type beams --inputs in.json --out out.json

Input JSON: {"topic": "rt/dvl/beams", "twist_topic": ..., "status_topic": ...,
"period_s": 0.01, "messages": [{"sec", "nanosec", "frame_id", "velocity": [4],
"valid": [4], "altitude"}, ...]}. A beam with valid=false is sent the way each
type marks it (DvlBeams/DVL: valid flag; marine_acoustic_msgs/Dvl: NaN).
Output JSON: {"matched": bool, "published": n, "twists": [...], "statuses": [...]};
twist floats are written as IEEE-754 bit patterns (u64) for an exact comparison.
"""
import argparse
import json
import math
import struct
import sys
import time
from dataclasses import dataclass

try:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import array, float32, float64, int32, int64, sequence, uint8, uint32
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration
except ImportError as e:  # pragma: no cover - reported to the Rust test
    print(f"cyclone_peer: cannot import cyclonedds ({e}); install it with `pip install cyclonedds`", file=sys.stderr)
    sys.exit(3)


def loopback_config(domain: int) -> str:
    """CYCLONEDDS_URI XML: 127.0.0.1 only, unicast discovery to local peers."""
    return (
        f'<CycloneDDS><Domain Id="{domain}"><General><Interfaces>'
        '<NetworkInterface address="127.0.0.1"/></Interfaces>'
        '<AllowMulticast>false</AllowMulticast></General>'
        '<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>'
        '<Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>'
    )


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class DvlBeams(IdlStruct, typename="dvl_gapfill_msgs::msg::dds_::DvlBeams_"):
    header: Header
    velocity: array[float64, 4]
    valid: array[bool, 4]
    range: array[float64, 4]
    velocity_variance: array[float64, 4]
    altitude: float64


@dataclass
class MarineDvl(IdlStruct, typename="marine_acoustic_msgs::msg::dds_::Dvl_"):
    header: Header
    velocity_mode: uint8
    dvl_type: uint8
    velocity: Vector3
    velocity_covar: array[float64, 9]
    altitude: float64
    course_gnd: float64
    speed_gnd: float64
    num_good_beams: uint8
    sound_speed: float32
    beam_ranges_valid: bool
    beam_velocities_valid: bool
    beam_unit_vec: array[Vector3, 4]
    range: array[float64, 4]
    range_covar: array[float32, 4]
    beam_quality: array[float32, 4]
    beam_velocity: array[float32, 4]
    beam_velocity_covar: array[float32, 4]


@dataclass
class DVLBeam(IdlStruct, typename="dvl_msgs::msg::dds_::DVLBeam_"):
    id: int64
    velocity: float64
    distance: float64
    rssi: float64
    nsd: float64
    valid: bool


@dataclass
class DVL(IdlStruct, typename="dvl_msgs::msg::dds_::DVL_"):
    header: Header
    time: float64
    velocity: Vector3
    fom: float64
    covariance: sequence[float64]
    altitude: float64
    beams: sequence[DVLBeam]
    velocity_valid: bool
    status: int64
    time_of_validity: int64
    time_of_transmission: int64
    form: str


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
class TwistWithCovarianceStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovarianceStamped_"):
    header: Header
    twist: TwistWithCovariance


@dataclass
class GapFillStatus(IdlStruct, typename="dvl_gapfill_msgs::msg::dds_::GapFillStatus_"):
    header: Header
    pattern: str
    beam_source: array[uint8, 4]
    fill: str
    model_id: str
    outage_age: float64
    error_velocity: float64
    state: uint8
    reason: str
    exclusion: str
    method: str
    method_is_prior: bool
    outage_guard: bool
    covariance_scale: float64
    score_evidence: float64
    score_rms: float64
    hold_rms: float64
    beam_covariance: array[float64, 16]
    depth_row: str


def header(m):
    return Header(stamp=Time(sec=m["sec"], nanosec=m["nanosec"]), frame_id=m["frame_id"])


def build(kind, m):
    v, ok = m["velocity"], m["valid"]
    if kind == "beams":
        return DvlBeams(header=header(m), velocity=[v[i] if ok[i] else 0.0 for i in range(4)], valid=list(ok),
                        range=[math.nan] * 4, velocity_variance=[0.0] * 4, altitude=m["altitude"])
    if kind == "marine":
        zero = Vector3(x=0.0, y=0.0, z=0.0)
        return MarineDvl(header=header(m), velocity_mode=1, dvl_type=0, velocity=zero, velocity_covar=[-1.0] * 9,
                         altitude=m["altitude"], course_gnd=0.0, speed_gnd=0.0, num_good_beams=sum(ok),
                         sound_speed=1500.0, beam_ranges_valid=False, beam_velocities_valid=True,
                         beam_unit_vec=[zero] * 4, range=[math.nan] * 4, range_covar=[0.0] * 4,
                         beam_quality=[0.0] * 4,
                         beam_velocity=[v[i] if ok[i] else math.nan for i in range(4)],
                         beam_velocity_covar=[-1.0] * 4)
    if kind == "wl":
        beams = [DVLBeam(id=i, velocity=v[i] if ok[i] else 0.0, distance=m["altitude"], rssi=-40.0, nsd=-90.0,
                         valid=bool(ok[i])) for i in range(4)]
        return DVL(header=header(m), time=0.0, velocity=Vector3(x=0.0, y=0.0, z=0.0), fom=0.0,
                   covariance=[0.0] * 9, altitude=m["altitude"], beams=beams, velocity_valid=sum(ok) >= 3,
                   status=0, time_of_validity=0, time_of_transmission=0, form="json_v3")
    raise ValueError(kind)


TYPES = {"beams": DvlBeams, "marine": MarineDvl, "wl": DVL}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--type", choices=sorted(TYPES), required=True)
    ap.add_argument("--inputs", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--match-timeout", type=float, default=30.0)
    ap.add_argument("--recv-timeout", type=float, default=20.0)
    a = ap.parse_args()
    spec = json.load(open(a.inputs))
    qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(1000),
              Policy.DataRepresentation(use_cdrv0_representation=True))
    dp = DomainParticipant(a.domain)
    writer = DataWriter(dp, Topic(dp, spec["topic"], TYPES[a.type]), qos=qos)
    tw_reader = DataReader(dp, Topic(dp, spec["twist_topic"], TwistWithCovarianceStamped), qos=qos)
    st_reader = DataReader(dp, Topic(dp, spec["status_topic"], GapFillStatus), qos=qos)
    deadline = time.monotonic() + a.match_timeout
    matched = False
    while time.monotonic() < deadline:
        if writer.get_matched_subscriptions() and tw_reader.get_matched_publications() and st_reader.get_matched_publications():
            matched = True
            break
        time.sleep(0.05)
    out = {"matched": matched, "published": 0, "twists": [], "statuses": []}
    if matched:
        time.sleep(0.3)
        n = len(spec["messages"])
        for m in spec["messages"]:
            writer.write(build(a.type, m))
            out["published"] += 1
            time.sleep(spec.get("period_s", 0.01))
            drain(tw_reader, st_reader, out)
        deadline = time.monotonic() + a.recv_timeout
        while len(out["statuses"]) < n and time.monotonic() < deadline:
            drain(tw_reader, st_reader, out)
            time.sleep(0.02)
        time.sleep(0.2)
        drain(tw_reader, st_reader, out)
    json.dump(out, open(a.out, "w"))
    return 0 if matched else 4


def bits(xs):
    """f64 values as their IEEE-754 bit patterns (u64), so the Rust side compares exactly."""
    return [struct.unpack("<Q", struct.pack("<d", x))[0] for x in xs]


def drain(tw_reader, st_reader, out):
    for t in tw_reader.take(N=1000):
        lin = t.twist.twist.linear
        out["twists"].append({"sec": t.header.stamp.sec, "nanosec": t.header.stamp.nanosec,
                              "frame_id": t.header.frame_id, "linear": bits([lin.x, lin.y, lin.z]),
                              "covariance": bits(t.twist.covariance)})
    for s in st_reader.take(N=1000):
        out["statuses"].append({"sec": s.header.stamp.sec, "nanosec": s.header.stamp.nanosec,
                                "pattern": s.pattern, "fill": s.fill, "state": s.state, "reason": s.reason,
                                "beam_source": list(s.beam_source)})


if __name__ == "__main__":
    sys.exit(main())
