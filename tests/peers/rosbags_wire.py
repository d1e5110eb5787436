#!/usr/bin/env python3
"""Independent CDR wire check of dvl_gapfill's messages with `rosbags`.

rosbags (https://gitlab.com/ternaris/rosbags) is a pure-Python ROS 2 bag
library with its own CDR implementation; nobody on this project wrote it.

    rosbags_wire.py --repo ROOT write DIR   # DIR/py/<name>.cdr: rosbags-serialized samples
    rosbags_wire.py --repo ROOT check DIR   # decode DIR/rs/<name>.cdr (written by Rust),
                                            # compare fields with the samples and the bytes
                                            # with rosbags' own serialization
    rosbags_wire.py --repo ROOT schemas DIR # parse DIR/schemas/<pkg>__msg__<Name>.msg (Rust's
                                            # `schema_text`, the bag-schema form) and compare
                                            # every type in it with rosbags' definition
    rosbags_wire.py --repo ROOT names       # print the sample names, one per line

Types: rosbags' built-in ROS 2 Humble store for std types, plus the .msg
texts of `ROOT/msg/msg/` (dvl_gapfill_msgs) and `ROOT/tests/data/msg_defs/`
(marine_acoustic_msgs, dvl_msgs). The sample values here are duplicated on
purpose in `tests/it/wire_rosbags.rs`; both sides must agree field by field.
Exit status 0 = everything matched, 1 = mismatch, 2 = usage/setup error.
"""

import argparse
import math
import sys
from pathlib import Path

try:
    import numpy as np
    from rosbags.typesys import get_types_from_msg
    from typestore import make_store
except ImportError as exc:  # pragma: no cover
    print(f"rosbags is not importable ({exc}): run `pip install rosbags`", file=sys.stderr)
    sys.exit(2)

NAN = float("nan")


def samples(ts):
    """name -> (typename, message). Keep in sync with tests/it/wire_rosbags.rs."""
    T = ts.types
    f64 = lambda xs: np.array(xs, dtype=np.float64)  # noqa: E731
    f32 = lambda xs: np.array(xs, dtype=np.float32)  # noqa: E731

    def time(sec, nanosec):
        return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)

    def header(sec, nanosec, frame):
        return T["std_msgs/msg/Header"](stamp=time(sec, nanosec), frame_id=frame)

    def vec3(x, y, z):
        return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    twist = T["geometry_msgs/msg/Twist"](linear=vec3(1.0, 2.0, 3.0), angular=vec3(-0.125, 0.25, -0.5))
    twist_cov = T["geometry_msgs/msg/TwistWithCovariance"](
        twist=twist, covariance=f64([i * 0.5 - 3.0 for i in range(36)])
    )
    kv = T["diagnostic_msgs/msg/KeyValue"]
    status = T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=1,
        name="dvl_gapfill: fill",
        message="hold",
        hardware_id="a50",
        values=[kv(key="pattern", value="m12"), kv(key="outage_age", value="2.5")],
    )
    status2 = T["diagnostic_msgs/msg/DiagnosticStatus"](
        level=3, name="x", message="", hardware_id="", values=[]
    )
    beam = T["dvl_msgs/msg/DVLBeam"]
    wl_beams = [
        beam(id=3, velocity=-0.4, distance=3.5, rssi=-30.5, nsd=-88.25, valid=True),
        beam(id=1, velocity=0.0, distance=-1.0, rssi=-90.0, nsd=-88.0, valid=True),
        beam(id=0, velocity=0.1, distance=3.25, rssi=-31.0, nsd=-89.0, valid=True),
        beam(id=2, velocity=0.3, distance=3.75, rssi=-29.0, nsd=-87.5, valid=False),
    ]
    return {
        "time": ("builtin_interfaces/msg/Time", time(-3, 999_999_999)),
        "header": ("std_msgs/msg/Header", header(1_700_000_000, 123_456_789, "odd_len")),
        "float64": ("std_msgs/msg/Float64", T["std_msgs/msg/Float64"](data=-12.75)),
        "vector3": ("geometry_msgs/msg/Vector3", vec3(1.0, -2.0, 3.5)),
        "twist": ("geometry_msgs/msg/Twist", twist),
        "twist_with_covariance": ("geometry_msgs/msg/TwistWithCovariance", twist_cov),
        "twist_with_covariance_stamped": (
            "geometry_msgs/msg/TwistWithCovarianceStamped",
            T["geometry_msgs/msg/TwistWithCovarianceStamped"](header=header(5, 6, "base_link"), twist=twist_cov),
        ),
        "fluid_pressure": (
            "sensor_msgs/msg/FluidPressure",
            T["sensor_msgs/msg/FluidPressure"](header=header(3, 4, "p"), fluid_pressure=201325.0, variance=25.0),
        ),
        "imu": (
            "sensor_msgs/msg/Imu",
            T["sensor_msgs/msg/Imu"](
                header=header(7, 8, "imu"),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.125, y=-0.25, z=0.5, w=0.8),
                orientation_covariance=f64([k * 0.5 for k in range(9)]),
                angular_velocity=vec3(0.01, 0.02, 0.03),
                angular_velocity_covariance=f64([-1.0] * 9),
                linear_acceleration=vec3(0.0, 0.0, 9.81),
                linear_acceleration_covariance=f64([2.0] * 9),
            ),
        ),
        "odometry": (
            "nav_msgs/msg/Odometry",
            T["nav_msgs/msg/Odometry"](
                header=header(1, 2, "odom"),
                child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=T["geometry_msgs/msg/Pose"](
                        position=T["geometry_msgs/msg/Point"](x=1.5, y=-2.5, z=30.0),
                        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.6, w=0.8),
                    ),
                    covariance=f64([k * 0.25 for k in range(36)]),
                ),
                twist=twist_cov,
            ),
        ),
        "key_value": ("diagnostic_msgs/msg/KeyValue", kv(key="k", value="value")),
        "diagnostic_status": ("diagnostic_msgs/msg/DiagnosticStatus", status),
        "diagnostic_array": (
            "diagnostic_msgs/msg/DiagnosticArray",
            T["diagnostic_msgs/msg/DiagnosticArray"](header=header(1, 1, ""), status=[status, status2]),
        ),
        "dvl_beams": (
            "dvl_gapfill_msgs/msg/DvlBeams",
            T["dvl_gapfill_msgs/msg/DvlBeams"](
                header=header(100, 250_000_000, "dvl"),
                velocity=f64([0.1, -0.2, 0.3, -0.4]),
                valid=np.array([True, False, True, True], dtype=np.bool_),
                range=f64([5.0, NAN, 5.2, 5.3]),
                velocity_variance=f64([1e-4, 0.0, -1.0, 4e-4]),
                altitude=4.5,
            ),
        ),
        "gap_fill_status": (
            "dvl_gapfill_msgs/msg/GapFillStatus",
            T["dvl_gapfill_msgs/msg/GapFillStatus"](
                header=header(10, 20, "dvl"),
                pattern="m12",
                beam_source=np.array([1, 1, 0, 2], dtype=np.uint8),
                fill="model",
                model_id="m12-v3",
                outage_age=1.5,
                error_velocity=NAN,
                state=1,
                reason="",
                exclusion="residual",
                method="adaptive_hold",
                method_is_prior=True,
                outage_guard=False,
                covariance_scale=1.25,
                score_evidence=42.5,
                score_rms=0.0125,
                hold_rms=NAN,
                beam_covariance=f64([k * 1e-6 for k in range(16)]),
                depth_row="no_attitude",
            ),
        ),
        "marine_dvl": (
            "marine_acoustic_msgs/msg/Dvl",
            T["marine_acoustic_msgs/msg/Dvl"](
                header=header(9, 1, "dvl"),
                velocity_mode=1,
                dvl_type=0,
                velocity=vec3(1.0, 0.0, 0.125),
                velocity_covar=f64([-1.0] * 9),
                altitude=10.0,
                course_gnd=0.0,
                speed_gnd=1.0,
                num_good_beams=3,
                sound_speed=1500.5,
                beam_ranges_valid=True,
                beam_velocities_valid=True,
                beam_unit_vec=[vec3(0.5, 0.0, 0.875), vec3(-0.5, 0.0, 0.875), vec3(0.0, 0.5, 0.875), vec3(0.0, -0.5, 0.875)],
                range=f64([11.0, 11.5, NAN, 12.5]),
                range_covar=f32([0.015625] * 4),
                beam_quality=f32([100.0, 90.0, 0.0, 80.0]),
                beam_velocity=f32([0.5, -0.5, 0.25, -0.25]),
                beam_velocity_covar=f32([0.0009765625, -1.0, 0.00390625, 0.0]),
            ),
        ),
        "wl_dvl_beam": ("dvl_msgs/msg/DVLBeam", wl_beams[0]),
        "wl_dvl": (
            "dvl_msgs/msg/DVL",
            T["dvl_msgs/msg/DVL"](
                header=header(7, 5, "dvl_a50"),
                time=12.5,
                velocity=vec3(0.4, -0.2, 0.1),
                fom=0.002,
                covariance=f64([1e-5, 0.0, 0.0, 0.0, 1e-5, 0.0, 0.0, 0.0, 4e-5]),
                altitude=3.4,
                beams=wl_beams,
                velocity_valid=True,
                status=0,
                time_of_validity=1_700_000_000_000_000,
                time_of_transmission=1_700_000_000_050_000,
                form="json_v3.1",
            ),
        ),
    }


def field_names(msg):
    """Field names in definition order. rosbags lists constants as dataclass
    fields too; ROS field names are lower case and constants upper case."""
    return [n for n in type(msg).__dataclass_fields__ if n != "__msgtype__" and not n.isupper()]


def diff(a, b, path, out):
    """Append to `out` every path where a and b differ (NaN == NaN)."""
    if hasattr(a, "__msgtype__"):
        for name in field_names(a):
            diff(getattr(a, name), getattr(b, name), f"{path}.{name}", out)
    elif isinstance(a, (list, tuple, np.ndarray)):
        a, b = list(a), list(b)
        if len(a) != len(b):
            out.append(f"{path}: length {len(a)} != {len(b)}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            diff(x, y, f"{path}[{i}]", out)
    elif isinstance(a, (float, np.floating)):
        fa, fb = float(a), float(b)
        if not ((math.isnan(fa) and math.isnan(fb)) or fa == fb):
            out.append(f"{path}: {fa!r} != {fb!r}")
    elif a != b:
        out.append(f"{path}: {a!r} != {b!r}")


def show(msg):
    if hasattr(msg, "__msgtype__"):
        return "{" + ", ".join(f"{n}={show(getattr(msg, n))}" for n in field_names(msg)) + "}"
    if isinstance(msg, (list, tuple, np.ndarray)):
        return "[" + ", ".join(show(x) for x in list(msg)) + "]"
    if isinstance(msg, (np.floating, float)):
        return repr(float(msg))
    if isinstance(msg, (np.integer, np.bool_)):
        return repr(msg.item())
    return repr(msg)


def check_schemas(ts, folder: Path):
    """Every type defined in each concatenated schema must equal the
    typestore's definition (fields, types, array sizes, constants)."""
    files = sorted(folder.glob("*.msg"))
    if not files:
        print(f"no schemas in {folder}")
        return 1
    failures = 0
    for f in files:
        top = f.stem.replace("__", "/")
        try:
            parsed = get_types_from_msg(f.read_text(), top)
        except Exception as exc:  # noqa: BLE001 - report any parse failure
            print(f"PARSE-FAILED {top}: {exc!r}")
            failures += 1
            continue
        bad = [name for name, fdef in parsed.items() if ts.fielddefs.get(name) != fdef]
        if top not in parsed or bad:
            failures += 1
            for name in bad:
                print(f"SCHEMA-MISMATCH {top}: {name}: rust {parsed[name]} != rosbags {ts.fielddefs.get(name)}")
        else:
            print(f"SCHEMA-OK {top} ({len(parsed)} types)")
    print(f"{len(files) - failures}/{len(files)} schemas match")
    return 1 if failures else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repo", type=Path, required=True, help="repository root")
    ap.add_argument("mode", choices=["write", "check", "schemas", "names"])
    ap.add_argument("dir", type=Path, nargs="?")
    args = ap.parse_args()
    ts = make_store(args.repo)
    smp = samples(ts)
    if args.mode == "names":
        print("\n".join(smp))
        return 0
    if args.dir is None:
        ap.error("DIR is required")
    if args.mode == "schemas":
        return check_schemas(ts, args.dir / "schemas")
    if args.mode == "write":
        (args.dir / "py").mkdir(parents=True, exist_ok=True)
        for name, (typename, msg) in smp.items():
            data = bytes(ts.serialize_cdr(msg, typename))
            (args.dir / "py" / f"{name}.cdr").write_bytes(data)
            # rosbags must read its own bytes back identically.
            problems = []
            diff(msg, ts.deserialize_cdr(data, typename), name, problems)
            if problems:
                print(f"SELF-CHECK FAILED {name}: {problems}", file=sys.stderr)
                return 1
        print(f"wrote {len(smp)} samples to {args.dir / 'py'}")
        return 0
    failures = 0
    for name, (typename, msg) in smp.items():
        path = args.dir / "rs" / f"{name}.cdr"
        if not path.exists():
            print(f"MISSING {name}: {path} not written by Rust")
            failures += 1
            continue
        data = path.read_bytes()
        try:
            decoded = ts.deserialize_cdr(data, typename)
        except Exception as exc:  # noqa: BLE001 - report any decode failure
            print(f"DECODE-FAILED {name} ({typename}): {exc!r}")
            failures += 1
            continue
        problems = []
        diff(msg, decoded, name, problems)
        ours = bytes(ts.serialize_cdr(msg, typename))
        if ours != data:
            problems.append(f"bytes differ: rosbags {ours.hex()} rust {data.hex()}")
        if problems:
            failures += 1
            print(f"MISMATCH {name} ({typename}):")
            for p in problems:
                print(f"    {p}")
        else:
            print(f"OK {name} ({typename}, {len(data)} bytes): {show(decoded)}")
    print(f"{len(smp) - failures}/{len(smp)} message types match")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
