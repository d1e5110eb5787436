#!/usr/bin/env python3
"""Interop checks of the dvl_gapfill node against real ROS 2 rclpy + rmw_fastrtps_cpp (Fast DDS).

Starts the node binary (remapped: ``--ros-args -r __node:=x -r __ns:=/y``, FluidPressure
depth input and Imu attitude input on) and runs one named check per function below, each with bounded waits.
rclpy, the message packages and dvl_gapfill_msgs (built from this repo's msg/ with rosidl)
come from ``scripts/ros2_setup.sh``; nothing needs a ROS install.

DDS must stay on loopback: run this INSIDE a private network namespace; it refuses to
start when an interface other than ``lo`` is visible (``--allow-network`` overrides)::

    bash scripts/ros2_setup.sh                       # outside the namespace (downloads wheels)
    unshare -n bash -c 'ip link set lo up; ip route add 224.0.0.0/4 dev lo;
        . target/ros2-venv/env.sh; python tests/peers/rclpy/rclpy_peer.py --node target/release/dvl_gapfill'

Options: ``--only NAME[,NAME]`` runs some checks (the exit code is then theirs), ``--list``,
``--strict`` counts known failures as failures, ``--json FILE`` writes the results.
The same checks run under pytest through ``test_rclpy_peer.py`` (known failures are
``xfail(strict=True)``). The domain is ``ROS_DOMAIN_ID`` if set, else a random one.

Result per check: PASS, FAIL, XFAIL (a known failure, tracked in an issue: ``KNOWN``
says why) or XPASS (a known failure that now passes: remove it from ``KNOWN``).
Exit code 0 when nothing FAILed or XPASSed; the last line is ``rclpy_peer: N passed, N failed``
(known failures are counted as skipped there and listed on the line before).
"""
import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

NODE_NAME = "x"
NAMESPACE = "/y"
FQN = f"{NAMESPACE}/{NODE_NAME}"
PEER_NAME = "rclpy_peer"
V = (1.0, 0.2, 0.05)  # body velocity the simulated DVL measures, m/s
TILT = math.radians(30.0)  # node defaults: geometry.tilt_deg 30, azimuths 45/135/225/315, signs +1
AZIMUTHS = [math.radians(a) for a in (45.0, 135.0, 225.0, 315.0)]
ANGULAR_VARIANCE = 1e6  # output.angular_variance default
RANGE_M = 11.5  # along-beam range the simulated DVL reports for beam 1 (beam i: + i), m
P_ATM, RHO, G = 101325.0, 1025.0, 9.80665  # depth.* defaults
REPO = Path(__file__).resolve().parents[3]
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"

# Checks expected to fail against the current node, and why (project issue #12).
KNOWN = {
    "no_stray_endpoints": ("ros2-client's /clock reader and the node's QoS-probe DataReader on the input topic "
                           "are in no node's ros_discovery_info entry (_NODE_NAME_UNKNOWN_)"),
}

CHECKS = []


def check(fn):
    CHECKS.append((fn.__name__.removeprefix("check_"), fn))
    return fn


def beams_for(v):
    """Along-beam velocities (positive along the beam unit vector) of a body velocity."""
    return [math.sin(TILT) * (math.cos(a) * v[0] + math.sin(a) * v[1]) + math.cos(TILT) * v[2] for a in AZIMUTHS]


def only_loopback():
    """Only `lo` in this network namespace (/proc/net/dev is per namespace; /sys/class/net may not be)."""
    try:
        lines = Path("/proc/net/dev").read_text().splitlines()[2:]
    except OSError:
        return False
    return sorted(line.split(":", 1)[0].strip() for line in lines) == ["lo"]


class Peer:
    """The node process and one rclpy node with every endpoint the checks use."""

    def __init__(self, node_bin, domain, startup_timeout=30.0):
        import rclpy
        import rclpy.context
        import rclpy.executors
        from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                               qos_profile_sensor_data)
        from diagnostic_msgs.msg import DiagnosticArray
        from dvl_gapfill_msgs.msg import DvlBeams, GapFillStatus
        from geometry_msgs.msg import TwistWithCovarianceStamped
        from marine_acoustic_msgs.msg import Dvl
        from rcl_interfaces.msg import Log
        from sensor_msgs.msg import FluidPressure, Imu

        self.rclpy = rclpy
        self.DvlBeams, self.GapFillStatus, self.FluidPressure, self.Imu = DvlBeams, GapFillStatus, FluidPressure, Imu
        self.node_bin = node_bin
        self.log = tempfile.NamedTemporaryFile(prefix="dvl_gapfill_node_", suffix=".log", delete=False)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), RUST_LOG=os.environ.get("RUST_LOG", "info"))
        self.proc = subprocess.Popen(
            [node_bin, "node", "--ros-args", "-r", f"__node:={NODE_NAME}", "-r", f"__ns:={NAMESPACE}",
             "-p", "depth.source:=fluid_pressure", "-p", "diagnostics.period_s:=0.5",
             "-p", "attitude.source:=imu", "-p", "attitude.world_frame:=ned"],
            stdout=self.log, stderr=subprocess.STDOUT, env=env)
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(PEER_NAME, context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.twists_sensor, self.twists_reliable, self.statuses, self.diagnostics, self.rosout = [], [], [], [], []
        self.completed_beams = []
        n = self.node
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        n.create_subscription(TwistWithCovarianceStamped, f"{NAMESPACE}/dvl/twist", self.twists_sensor.append,
                              qos_profile_sensor_data)
        n.create_subscription(TwistWithCovarianceStamped, f"{NAMESPACE}/dvl/twist", self.twists_reliable.append, reliable)
        n.create_subscription(GapFillStatus, f"{NAMESPACE}/dvl/gapfill_status", self.statuses.append, reliable)
        n.create_subscription(Dvl, f"{NAMESPACE}/dvl/beams_completed", self.completed_beams.append, reliable)
        n.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, reliable)
        n.create_subscription(Log, "/rosout", self.rosout.append,
                              QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                         durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.beams_pub = n.create_publisher(DvlBeams, f"{NAMESPACE}/dvl/beams", 10)
        self.pressure_pub = n.create_publisher(FluidPressure, f"{NAMESPACE}/pressure", 10)
        self.imu_pub = n.create_publisher(Imu, f"{NAMESPACE}/imu/data", 10)
        self.stamp = 1_700_000_000
        if not self.spin_until(lambda: self.node_in_graph() and self.beams_pub.get_subscription_count() > 0
                               and self.pressure_pub.get_subscription_count() > 0
                               and self.imu_pub.get_subscription_count() > 0, startup_timeout):
            raise RuntimeError(f"the node did not appear in {startup_timeout} s (graph: "
                               f"{n.get_node_names_and_namespaces()}){self.node_log_tail()}")
        self.spin_for(0.5)

    def node_in_graph(self):
        return (NODE_NAME, NAMESPACE) in self.node.get_node_names_and_namespaces()

    def spin_until(self, cond, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            if self.proc.poll() is not None:
                raise RuntimeError(f"the node exited with {self.proc.returncode}{self.node_log_tail()}")
            self.executor.spin_once(timeout_sec=0.05)
        return cond()

    def latest_gap_fill_status(self):
        """The newest `DVL gap fill` DiagnosticStatus received and its key/values ((None, {}) before any)."""
        for arr in reversed(self.diagnostics):
            for s in arr.status:
                if s.name.endswith("DVL gap fill"):
                    return s, {v.key: v.value for v in s.values}
        return None, {}

    def spin_for(self, seconds):
        self.spin_until(lambda: False, seconds)

    def node_log_tail(self, n=15):
        try:
            lines = Path(self.log.name).read_text(errors="replace").splitlines()[-n:]
        except OSError:
            return ""
        return "\nnode log (last lines):\n  " + "\n  ".join(lines) if lines else ""

    def call(self, srv_type, name, request, timeout=10.0):
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise AssertionError(f"service {name} not available in {timeout} s")
            future = client.call_async(request)
            if not self.spin_until(future.done, timeout):
                raise AssertionError(f"no answer from {name} in {timeout} s")
            return future.result()
        finally:
            self.node.destroy_client(client)

    def jump_stamps(self, seconds=10):
        """Leave a gap larger than window.max_gap_s so the node starts a fresh history."""
        self.stamp += seconds

    def publish_beams(self, valid_patterns, with_pressure_depth=None, period=0.05, with_attitude=False):
        """Publishes one DvlBeams per entry (a list of 4 valid flags), 1 s of header time apart;
        returns their stamps (s). With `with_pressure_depth` (m) a FluidPressure of that depth
        with the same stamp goes first; with `with_attitude` a level Imu orientation too."""
        stamps = []
        for valid in valid_patterns:
            self.stamp += 1
            if with_attitude:
                q = self.Imu()
                q.header.stamp.sec = self.stamp
                q.header.frame_id = "imu_link"
                q.orientation.w = 1.0
                self.imu_pub.publish(q)
            if with_pressure_depth is not None:
                p = self.FluidPressure()
                p.header.stamp.sec = self.stamp
                p.header.frame_id = "pressure_link"
                p.fluid_pressure = P_ATM + RHO * G * with_pressure_depth
                p.variance = 0.0
                self.pressure_pub.publish(p)
            m = self.DvlBeams()
            m.header.stamp.sec = self.stamp
            m.header.frame_id = "dvl_link"
            b = beams_for(V)
            m.velocity = [b[i] if valid[i] else 0.0 for i in range(4)]
            m.valid = list(valid)
            m.range = [RANGE_M + i if valid[i] else float("nan") for i in range(4)]
            m.velocity_variance = [0.0] * 4
            m.altitude = 10.0
            self.beams_pub.publish(m)
            stamps.append(self.stamp)
            self.spin_for(period)
        return stamps

    def wait_statuses(self, stamps, timeout=10.0):
        want = set(stamps)
        self.spin_until(lambda: want <= {s.header.stamp.sec for s in self.statuses}, timeout)
        return {s.header.stamp.sec: s for s in self.statuses if s.header.stamp.sec in want}

    def endpoints(self):
        """Every (kind, topic, TopicEndpointInfo) in the graph."""
        out = []
        for topic, _types in self.node.get_topic_names_and_types():
            for i in self.node.get_publishers_info_by_topic(topic):
                out.append(("publisher", topic, i))
            for i in self.node.get_subscriptions_info_by_topic(topic):
                out.append(("subscription", topic, i))
        return out

    def close(self):
        try:
            if self.proc.poll() is None:
                self.proc.send_signal(signal.SIGINT)
                try:
                    self.proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait(timeout=5)
        finally:
            try:
                self.executor.shutdown(timeout_sec=1)
                self.node.destroy_node()
                self.rclpy.shutdown(context=self.context)
            except Exception:  # noqa: BLE001 - best effort at exit
                pass
            self.log.close()


def assert_twist(t, stamp, tol=1e-9):
    """The twist of a ping of the constant velocity V; `tol` (m/s) leaves room for a fill."""
    lin = t.twist.twist.linear
    got = (lin.x, lin.y, lin.z)
    assert all(abs(a - b) < tol for a, b in zip(got, V)), f"twist at {stamp}: linear {got}, expected {V}"
    assert t.header.frame_id == "dvl_link", f"twist frame_id {t.header.frame_id!r}"
    cov = list(t.twist.covariance)
    assert [cov[i] for i in (21, 28, 35)] == [ANGULAR_VARIANCE] * 3, f"angular variances {cov[21]}, {cov[28]}, {cov[35]}"
    assert all(c > 0 for c in (cov[0], cov[7], cov[14])), f"linear variances {cov[0]}, {cov[7]}, {cov[14]}"


FULL = [True] * 4


# (a)
@check
def check_discovery_remapped(p):
    """The node shows in rclpy's graph as /y/x (remapped name and namespace) with its endpoints."""
    assert p.spin_until(p.node_in_graph, 20), f"{FQN} not in graph: {p.node.get_node_names_and_namespaces()}"
    names = p.node.get_node_names_and_namespaces()
    assert ("dvl_gapfill", "/") not in names, f"the default name is in the graph too: {names}"
    pubs = dict(p.node.get_publisher_names_and_types_by_node(NODE_NAME, NAMESPACE))
    subs = dict(p.node.get_subscriber_names_and_types_by_node(NODE_NAME, NAMESPACE))
    for topic, ty in [(f"{NAMESPACE}/dvl/twist", "geometry_msgs/msg/TwistWithCovarianceStamped"),
                      (f"{NAMESPACE}/dvl/gapfill_status", "dvl_gapfill_msgs/msg/GapFillStatus"),
                      (f"{NAMESPACE}/dvl/beams_completed", "marine_acoustic_msgs/msg/Dvl"),
                      ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")]:
        assert pubs.get(topic) == [ty], f"publishers of {FQN}: {pubs}"
    for topic, ty in [(f"{NAMESPACE}/dvl/beams", "dvl_gapfill_msgs/msg/DvlBeams"),
                      (f"{NAMESPACE}/pressure", "sensor_msgs/msg/FluidPressure")]:
        assert subs.get(topic) == [ty], f"subscriptions of {FQN}: {subs}"
    tw = p.node.get_publishers_info_by_topic(f"{NAMESPACE}/dvl/twist")
    assert [(i.node_name, i.node_namespace) for i in tw] == [(NODE_NAME, NAMESPACE)], \
        f"twist publishers: {[(i.node_name, i.node_namespace) for i in tw]}"


def twist_check(p, received, everything):
    p.jump_stamps()
    stamps = p.publish_beams([FULL] * 5)
    got = lambda: {t.header.stamp.sec for t in received} & set(stamps)  # noqa: E731
    p.spin_until(lambda: got() == set(stamps), 10)
    have = got()
    if everything:
        assert have == set(stamps), f"received {len(have)} of {len(stamps)} twists{p.node_log_tail()}"
    else:
        assert have, f"no twist received (of {len(stamps)}){p.node_log_tail()}"
    for t in received:
        if t.header.stamp.sec in stamps:
            assert_twist(t, t.header.stamp.sec)


# (b)
@check
def check_twist_sensor_data_qos(p):
    """A best-effort (qos_profile_sensor_data) subscription receives the twist."""
    twist_check(p, p.twists_sensor, everything=False)


@check
def check_twist_reliable_qos(p):
    """A reliable subscription receives every twist, values exact."""
    twist_check(p, p.twists_reliable, everything=True)


# (c)
@check
def check_diagnostics(p):
    """/diagnostics arrives with the node's DiagnosticStatus."""
    def ours():
        for arr in p.diagnostics:
            for s in arr.status:
                if s.name.endswith("DVL gap fill"):
                    return s
        return None
    assert p.spin_until(lambda: ours() is not None, 10), f"no DVL gap fill status in {len(p.diagnostics)} arrays"
    s = ours()
    kv = {v.key: v.value for v in s.values}
    assert s.hardware_id == f"{NAMESPACE}/dvl/beams", f"hardware_id {s.hardware_id!r}"
    assert kv.get("input topic") == f"{NAMESPACE}/dvl/beams", f"input topic {kv.get('input topic')!r}"
    assert kv.get("input type") == "dvl_gapfill_msgs/msg/DvlBeams", f"input type {kv.get('input type')!r}"


def declared_parameters():
    """(name, default) of every parameter in config/params.yaml, overridden as the peer starts the node."""
    import yaml
    doc = yaml.safe_load((REPO / "config" / "params.yaml").read_text())
    out = {}

    def walk(prefix, d):
        for k, v in d.items():
            if isinstance(v, dict):
                walk(f"{prefix}{k}.", v)
            else:
                out[f"{prefix}{k}"] = v
    walk("", doc["dvl_gapfill"]["ros__parameters"])
    out["depth.source"] = "fluid_pressure"
    out["diagnostics.period_s"] = 0.5
    out["attitude.source"] = "imu"
    out["attitude.world_frame"] = "ned"
    return out


# (d)
@check
def check_parameters_list(p):
    """list_parameters lists every parameter of config/params.yaml (and use_sim_time)."""
    from rcl_interfaces.srv import ListParameters
    res = p.call(ListParameters, f"{FQN}/list_parameters", ListParameters.Request())
    names = set(res.result.names)
    missing = sorted((set(declared_parameters()) | {"use_sim_time"}) - names)
    assert not missing, f"not listed: {missing} (listed {len(names)})"


@check
def check_parameters_get(p):
    """get_parameters returns the values the node runs with."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    want = declared_parameters()
    req = GetParameters.Request()
    req.names = sorted(want)
    res = p.call(GetParameters, f"{FQN}/get_parameters", req)
    assert len(res.values) == len(req.names), f"{len(res.values)} values for {len(req.names)} names"
    bad = []
    for name, value in zip(req.names, res.values):
        got = parameter_value_to_python(value)
        exp = want[name]
        if isinstance(exp, list):
            ok = list(got) == exp
        elif isinstance(exp, float):
            ok = isinstance(got, float) and got == exp
        else:
            ok = got == exp and type(got) is type(exp)
        if not ok:
            bad.append(f"{name}={got!r} (expected {exp!r})")
    assert not bad, "; ".join(bad)


@check
def check_parameters_describe(p):
    """describe_parameters gives real descriptions (not ros2-client's placeholder)."""
    from rcl_interfaces.srv import DescribeParameters
    req = DescribeParameters.Request()
    req.names = sorted(declared_parameters())
    res = p.call(DescribeParameters, f"{FQN}/describe_parameters", req)
    assert [d.name for d in res.descriptors] == req.names, "descriptor names differ from the request"
    bad = [f"{d.name}: {d.description!r}" for d in res.descriptors
           if not d.description.strip() or any(w in d.description.lower()
                                                for w in ("not implemented", "description missing", "unknown parameter"))]
    assert not bad, f"{len(bad)} of {len(req.names)} descriptions are placeholders, e.g. {bad[:3]}"


# (e)
@check
def check_fluid_pressure_depth(p):
    """sensor_msgs/FluidPressure on /y/pressure is taken as depth (diagnostics: fresh depth, counted)."""
    subs = p.node.get_subscriptions_info_by_topic(f"{NAMESPACE}/pressure")
    assert any(i.node_name == NODE_NAME and i.topic_type == "sensor_msgs/msg/FluidPressure" for i in subs), \
        f"no FluidPressure subscription of {FQN}: {[(i.node_name, i.topic_type) for i in subs]}"

    latest = p.latest_gap_fill_status
    p.spin_until(lambda: latest()[0] is not None, 10)
    before = int(latest()[1].get("depth messages", "0") or 0)
    p.jump_stamps()
    stamps = p.publish_beams([FULL] * 4, with_pressure_depth=12.5)
    p.wait_statuses(stamps)

    def fresh():
        s, kv = latest()
        if s is None:
            return False
        try:
            return (int(kv.get("depth messages", "0")) >= before + len(stamps)
                    and kv.get("last stamp [s]", "").startswith(str(stamps[-1]))
                    and abs(float(kv.get("depth age vs DVL stamp [s]") or "nan")) <= 0.5)
        except ValueError:
            return False
    ok = p.spin_until(fresh, 10)
    s, kv = latest()
    assert ok, (f"diagnostics do not show the depth: depth messages {kv.get('depth messages')!r} (before {before}), "
                f"depth age {kv.get('depth age vs DVL stamp [s]')!r}, message {s.message if s else None!r}")
    assert f"depth on {NAMESPACE}/pressure missing or stale" not in s.message, f"diagnostics: {s.message!r}"


@check
def check_imu_attitude(p):
    """sensor_msgs/Imu on /y/imu/data is the attitude (attitude.source imu): paired with each ping, counted."""
    subs = p.node.get_subscriptions_info_by_topic(f"{NAMESPACE}/imu/data")
    assert any(i.node_name == NODE_NAME and i.topic_type == "sensor_msgs/msg/Imu" for i in subs), \
        f"no Imu subscription of {FQN}: {[(i.node_name, i.topic_type) for i in subs]}"

    latest = p.latest_gap_fill_status
    p.spin_until(lambda: latest()[0] is not None, 10)
    kv0 = latest()[1]
    before, stale = int(kv0.get("attitude messages", "0") or 0), int(kv0.get("samples without attitude", "0") or 0)
    p.jump_stamps()
    # an attitude half a second before the first ping after the jump: messages on two topics may
    # arrive in either order, and the node does not wait for an attitude whose newest message is
    # more than its timeout (1 s) older than the newest ping (a stopped topic); without this the
    # first ping could come before its Imu and find the topic stopped 10 s back
    q = p.Imu()
    q.header.stamp.sec, q.header.stamp.nanosec = p.stamp, 500_000_000
    q.header.frame_id = "imu_link"
    q.orientation.w = 1.0
    p.imu_pub.publish(q)
    p.spin_for(0.3)
    stamps = p.publish_beams([FULL] * 4, with_pressure_depth=12.5, with_attitude=True)
    st = p.wait_statuses(stamps)
    assert set(st) == set(stamps), f"statuses for {len(st)} of {len(stamps)} samples{p.node_log_tail()}"

    def counted():
        s, kv = latest()
        try:
            return (s is not None and int(kv.get("attitude messages", "0")) >= before + len(stamps)
                    and kv.get("last stamp [s]", "").startswith(str(stamps[-1])))
        except ValueError:
            return False
    ok = p.spin_until(counted, 10)
    s, kv = latest()
    assert ok, f"diagnostics do not count the attitude: {kv.get('attitude messages')!r} (before {before}), {s.message if s else None!r}"
    assert int(kv.get("samples without attitude", "0")) == stale, f"pings without attitude: {kv.get('samples without attitude')!r} (before {stale})"
    assert kv.get("attitude messages refused", "").startswith("not finite 0, non-unit 0"), kv.get("attitude messages refused")


# (f)
@check
def check_dvl_beams_filled_twist(p):
    """DvlBeams from rclpy (rosidl-built type) in; filled twists and decoded GapFillStatus out."""
    GFS = p.GapFillStatus
    m2 = [True, False, True, True]
    m23 = [True, False, False, True]
    p.jump_stamps()
    stamps = p.publish_beams([FULL] * 4 + [m2] * 3 + [m23] * 2)
    st = p.wait_statuses(stamps)
    assert set(st) == set(stamps), f"statuses for {len(st)} of {len(stamps)} samples{p.node_log_tail()}"
    want = ([("full", [GFS.SOURCE_MEASURED] * 4, "measured", GFS.STATE_MEASURED)] * 4
            + [("m2", [0, GFS.SOURCE_FILLED, 0, 0], "measured", GFS.STATE_MEASURED)] * 3
            + [("m23", [0, GFS.SOURCE_FILLED, GFS.SOURCE_FILLED, 0], "hold", GFS.STATE_FILLED_HOLD)] * 2)
    # the shipped models load by default: two missing beams after a full window are
    # filled by the m23 model, else (no model file) by the hold
    filled = {("hold", GFS.STATE_FILLED_HOLD), ("model", GFS.STATE_FILLED_MODEL)}
    for stamp, (pattern, sources, fill, state) in zip(stamps, want):
        s = st[stamp]
        got = (s.pattern, [int(b) for b in s.beam_source], s.fill, int(s.state))
        ok = got == (pattern, sources, fill, state) or (
            fill == "hold" and got[:2] == (pattern, sources) and (got[2], got[3]) in filled)
        assert ok, f"status at {stamp}: {got}, expected {(pattern, sources, fill, state)} (or a model fill)"
        assert s.header.frame_id == "dvl_link"
        # the depth-rate row's use (the last field): no depth or attitude here, none used
        assert s.depth_row in ("not_needed", "no_depth", "no_attitude"), f"status at {stamp}: depth_row {s.depth_row!r}"
    hold = [st[t] for t in stamps[-2:]]
    assert all(s.outage_age > 0 and (s.reason or s.fill == "model") for s in hold), \
        f"filled statuses: {[(s.fill, s.reason, s.outage_age) for s in hold]}"
    p.spin_until(lambda: len({t.header.stamp.sec for t in p.twists_reliable} & set(stamps)) == len(stamps), 5)
    tw = {t.header.stamp.sec: t for t in p.twists_reliable if t.header.stamp.sec in stamps}
    assert set(tw) == set(stamps), f"twists for {sorted(tw)} of {stamps}"
    # full pings exact; filled ones within 5 mm/s of the constant velocity (a model fill keeps
    # its small bias on a motionless window: 1.1 mm/s for the 2026-12-18 bank's m23) and
    # within 3 sigma of the published covariance on every axis
    for i, stamp in enumerate(stamps):
        assert_twist(tw[stamp], stamp, 1e-9 if i < 4 else 5e-3)
        lin, cov = tw[stamp].twist.twist.linear, tw[stamp].twist.covariance
        for k, (a, b) in enumerate(zip((lin.x, lin.y, lin.z), V)):
            assert abs(a - b) <= 3 * cov[7 * k] ** 0.5 + 1e-9, f"twist at {stamp}: axis {k} off by {a - b} > 3 sigma"
    # the hold's covariance grows with the outage
    assert tw[stamps[-1]].twist.covariance[0] > tw[stamps[0]].twist.covariance[0]


def unit_vectors():
    """The default geometry's beam unit vectors (the node's beam_unit_vec)."""
    return [(math.sin(TILT) * math.cos(a), math.sin(TILT) * math.sin(a), math.cos(TILT)) for a in AZIMUTHS]


def assert_completed_beams(m, valid, tw, st):
    """One completed-beams message against the input's beams and the twist and status of its stamp."""
    import numpy as np
    stamp = m.header.stamp.sec
    f32 = lambda x: float(np.float32(x))  # noqa: E731
    assert m.header.frame_id == "dvl_link" and m.beam_velocities_valid, f"beams at {stamp}: header/valid"
    lin = tw.twist.twist.linear
    assert (m.velocity.x, m.velocity.y, m.velocity.z) == (lin.x, lin.y, lin.z), f"beams at {stamp}: velocity != twist's"
    assert list(m.velocity_covar) == [tw.twist.covariance[6 * r + c] for r in range(3) for c in range(3)], \
        f"beams at {stamp}: velocity_covar != the twist's linear block"
    assert m.num_good_beams == sum(valid), f"beams at {stamp}: num_good_beams {m.num_good_beams}"
    units, measured = unit_vectors(), beams_for(V)
    for i in range(4):
        u = m.beam_unit_vec[i]
        assert max(abs(a - b) for a, b in zip((u.x, u.y, u.z), units[i])) < 1e-12, f"beam {i + 1} unit vector {u}"
        if valid[i]:
            assert m.beam_velocity[i] == f32(measured[i]), f"beam {i + 1} at {stamp}: {m.beam_velocity[i]} != input"
            assert m.beam_quality[i] == 1.0 and m.range[i] == RANGE_M + i, f"beam {i + 1} at {stamp}: quality/range"
        else:
            projected = u.x * lin.x + u.y * lin.y + u.z * lin.z
            assert abs(m.beam_velocity[i] - projected) <= 1e-6, f"beam {i + 1} at {stamp}: not b.v"
            assert m.beam_quality[i] == 0.5 and math.isnan(m.range[i]), f"beam {i + 1} at {stamp}: quality/range"
        assert m.beam_velocity_covar[i] == f32(st.beam_covariance[5 * i]) and m.beam_velocity_covar[i] > 0, \
            f"beam {i + 1} at {stamp}: variance {m.beam_velocity_covar[i]} vs status {st.beam_covariance[5 * i]}"


# (f2)
@check
def check_completed_beams(p):
    """marine_acoustic_msgs/Dvl (rosidl-built) on dvl/beams_completed: one per sample, the beams as
    measured or as the twist's projection, the twist's velocity and covariance, the status's beam variances."""
    patterns = [FULL] * 4 + [[True, False, True, True]] * 2 + [[True, False, False, True]] * 2
    p.jump_stamps()
    stamps = p.publish_beams(patterns)
    st = p.wait_statuses(stamps)
    p.spin_until(lambda: set(stamps) <= {m.header.stamp.sec for m in p.completed_beams}
                 and set(stamps) <= {t.header.stamp.sec for t in p.twists_reliable}, 10)
    got = {m.header.stamp.sec: m for m in p.completed_beams if m.header.stamp.sec in stamps}
    tw = {t.header.stamp.sec: t for t in p.twists_reliable if t.header.stamp.sec in stamps}
    assert set(got) == set(stamps) == set(tw) == set(st), \
        f"beams for {len(got)}, twists for {len(tw)}, statuses for {len(st)} of {len(stamps)} samples{p.node_log_tail()}"
    for stamp, valid in zip(stamps, patterns):
        assert_completed_beams(got[stamp], valid, tw[stamp], st[stamp])


def own_type_hashes(p, types):
    """rclpy's own hash of each type name: from a local publisher of it."""
    import importlib
    out = {}
    for i, ty in enumerate(sorted(types)):
        pkg, _, name = ty.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
        topic = f"/rclpy_peer_typehash_probe_{i}"
        pub = p.node.create_publisher(cls, topic, 1)
        infos = [x for x in p.node.get_publishers_info_by_topic(topic) if x.node_name == PEER_NAME]
        out[ty] = str(infos[0].topic_type_hash) if infos else "?"
        p.node.destroy_publisher(pub)
    return out


# (g)
@check
def check_type_hashes(p):
    """Every endpoint of the node advertises the same RIHS01 type hash rclpy has for the type."""
    ours = [(k, t, i) for k, t, i in p.endpoints() if i.node_name == NODE_NAME and i.node_namespace == NAMESPACE]
    assert len(ours) >= 6, f"only {len(ours)} endpoints of {FQN} found"
    own = own_type_hashes(p, {i.topic_type for _, _, i in ours})
    bad = [f"{k} {t} [{i.topic_type}]: {i.topic_type_hash} != {own[i.topic_type]}"
           for k, t, i in ours if str(i.topic_type_hash) != own[i.topic_type]]
    assert not bad, f"{len(bad)} of {len(ours)} endpoints: " + "; ".join(bad[:4])


# (h)
@check
def check_rosout_startup_line(p):
    """/rosout carries the node's start-up line (logger y.x)."""
    logger = f"{NAMESPACE.strip('/')}.{NODE_NAME}".strip(".")
    def line():
        return next((m for m in p.rosout if m.name == logger and "dvl_gapfill" in m.msg), None)
    p.spin_until(lambda: line() is not None, 5)
    assert line() is not None, (f"no start-up line from {logger} on /rosout "
                                f"({len(p.rosout)} messages from {sorted({m.name for m in p.rosout})})")


# (i)
@check
def check_no_stray_endpoints(p):
    """The graph holds only the two nodes, and every endpoint belongs to a node."""
    names = set(p.node.get_node_names_and_namespaces())
    assert names == {(PEER_NAME, "/"), (NODE_NAME, NAMESPACE)}, f"nodes: {sorted(names)}"
    stray = sorted({f"{k} {t} [{i.topic_type}]" for k, t, i in p.endpoints()
                    if i.node_name in ("", UNKNOWN_NODE) or i.node_namespace.startswith("_NODE_NAMESPACE_UNKNOWN")})
    assert not stray, f"endpoints of no node: {stray}"


def run(node_bin, only=None, strict=False, json_out=None, domain=None, startup_timeout=30.0):
    chosen = [(n, f) for n, f in CHECKS if not only or n in only]
    unknown = set(only or []) - {n for n, _ in CHECKS}
    if unknown:
        print(f"rclpy_peer: unknown checks {sorted(unknown)}; --list shows them", file=sys.stderr)
        return 2
    domain = domain if domain is not None else int(os.environ.get("ROS_DOMAIN_ID") or random.randint(1, 200))
    print(f"rclpy_peer: node {node_bin}, domain {domain}, ROS_LOCALHOST_ONLY={os.environ.get('ROS_LOCALHOST_ONLY', '')}",
          file=sys.stderr)
    results = []
    peer = None
    try:
        t0 = time.monotonic()
        peer = Peer(node_bin, domain, startup_timeout)
        print(f"rclpy_peer: node up in {time.monotonic() - t0:.1f} s", file=sys.stderr)
        for name, fn in chosen:
            t = time.monotonic()
            try:
                fn(peer)
                ok, why = True, ""
            except AssertionError as e:
                ok, why = False, str(e) or traceback.format_exc(limit=2)
            except Exception as e:  # noqa: BLE001 - reported as this check's failure
                ok, why = False, f"{type(e).__name__}: {e}"
            known = name in KNOWN and not strict
            res = ("XPASS" if name in KNOWN else "PASS") if ok else ("XFAIL" if known else "FAIL")
            results.append({"check": name, "result": res, "seconds": round(time.monotonic() - t, 2),
                            "detail": why, "known": KNOWN.get(name, "")})
            print(f"{res:5} {name} ({time.monotonic() - t:.1f} s){': ' + why if why else ''}", flush=True)
    except Exception as e:  # noqa: BLE001 - setup failed: every chosen check fails
        for name, _ in chosen[len(results):]:
            results.append({"check": name, "result": "FAIL", "seconds": 0, "detail": f"setup: {e}", "known": ""})
            print(f"FAIL  {name}: setup: {e}", flush=True)
    finally:
        if peer is not None:
            peer.close()
    if json_out:
        Path(json_out).write_text(json.dumps(results, indent=1) + "\n")
    count = {r: sum(x["result"] == r for x in results) for r in ("PASS", "FAIL", "XFAIL", "XPASS")}
    xf = [x["check"] for x in results if x["result"] == "XFAIL"]
    if xf:
        print(f"known failures (issue #12): {', '.join(xf)}")
    if count["XPASS"]:
        print(f"now passing, remove from KNOWN: {', '.join(x['check'] for x in results if x['result'] == 'XPASS')}")
    print(f"rclpy_peer: {count['PASS']} passed, {count['FAIL'] + count['XPASS']} failed, {count['XFAIL']} skipped")
    return 0 if count["FAIL"] + count["XPASS"] == 0 else 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--node", default=os.environ.get("DVL_GAPFILL_NODE"), help="the dvl_gapfill binary")
    ap.add_argument("--only", help="comma-separated check names")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--strict", action="store_true", help="count known failures as failures")
    ap.add_argument("--json", help="write the results to this file")
    ap.add_argument("--domain", type=int)
    ap.add_argument("--startup-timeout", type=float, default=30.0)
    ap.add_argument("--timeout", type=float, default=300.0, help="overall limit, s")
    ap.add_argument("--allow-network", action="store_true", help="run although interfaces other than lo exist")
    a = ap.parse_args()
    if a.list:
        for name, fn in CHECKS:
            print(f"{name:28} {fn.__doc__.strip()}{'  [known failure: ' + KNOWN[name] + ']' if name in KNOWN else ''}")
        return 0
    if not a.node or not os.access(a.node, os.X_OK):
        print(f"rclpy_peer: --node (or DVL_GAPFILL_NODE) must be the dvl_gapfill binary, got {a.node!r}", file=sys.stderr)
        return 2
    if not only_loopback() and not a.allow_network:
        print("rclpy_peer: interfaces other than lo are visible: run inside `unshare -n` (see --help)", file=sys.stderr)
        return 2
    signal.signal(signal.SIGALRM, lambda *_: (_ for _ in ()).throw(TimeoutError(f"overall timeout {a.timeout} s")))
    signal.alarm(int(a.timeout))
    only = [x for x in (a.only or "").split(",") if x] or None
    return run(a.node, only, a.strict, a.json, a.domain, a.startup_timeout)


if __name__ == "__main__":
    sys.exit(main())
