#!/usr/bin/env python3
"""The repository as a ROS 2 workspace source (issue #41, item 1): one `colcon build` of it
in a temporary workspace, then the install tree is checked.

Usage (the ROS 2 venv of scripts/ros2_setup.sh sourced, colcon pinned in it by scripts/test.sh):
    . target/ros2-venv/env.sh && python scripts/colcon_check.py [--keep]

1. `colcon build --base-paths REPO` (colcon-core, colcon-ros, colcon-cmake from PyPI; ament_cmake
   from the venv) builds msg/ (dvl_gapfill_msgs, rosidl) and ros_package/ (dvl_gapfill, whose
   CMakeLists.txt runs cargo). Offline: cargo runs `--frozen` (the crates fetched beforehand by
   `cargo fetch --locked`) into CARGO_TARGET_DIR (default REPO/target), in the dev profile with
   the `security` feature, the build `cargo test` of scripts/test.sh already made, so it links at
   most (DVL_GAPFILL_COLCON_PROFILE / _FEATURES choose others).
2. The install tree: lib/dvl_gapfill/dvl_gapfill (where `ros2 run` looks), share/dvl_gapfill/
   {config,launch,models}, package.xml, the ament index markers of both packages.
3. `ament_index_python.get_package_share_directory('dvl_gapfill')` resolves, with install/setup.sh
   sourced.
4. The installed binary, run from another folder, loads the shipped banks from share/:
   `node --check` (no DDS) names the model folder it resolved and how many models loaded, for the
   default bank and for the A50 preset's (the preset read from share/ too); started as `ros2 run`
   does (`--ros-args` first) it is the node (a misspelt parameter: its refusal, exit 2, no DDS).
5. The installed launch files parse: the Python one is run (generate_launch_description) against
   stand-ins of `launch` / `launch_ros` (not on PyPI) recording what it builds: a Node of package
   and executable dvl_gapfill with share/ params files (FindPackageShare), chosen by default where
   installed; the XML one has the same node and, installed, from_package true.
Prints one line per check and the build's seconds; exits 1 on the first failure. Starts no DDS.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from launch_stubs import run_launch_file  # noqa: E402

PKG = "dvl_gapfill"


def fail(msg):
    print(f"colcon_check: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def ok(msg):
    print(f"colcon_check: ok: {msg}")


def colcon_build(ws):
    """One colcon build of the repository into `ws`; its seconds."""
    venv = os.environ.get("ROS2_VENV") or fail("ROS2_VENV unset: source target/ros2-venv/env.sh first")
    env = dict(os.environ)
    env.setdefault("CARGO_TARGET_DIR", str(REPO / "target"))
    env["CMAKE_PREFIX_PATH"] = venv
    # the venv's own copy of dvl_gapfill_msgs is not the one under test
    env["AMENT_PREFIX_PATH"] = venv
    cmd = ["colcon", "--log-base", str(ws / "log"), "build", "--base-paths", str(REPO),
           "--build-base", str(ws / "build"), "--install-base", str(ws / "install"),
           "--event-handlers", "console_direct-", "--cmake-args", "-DBUILD_TESTING=OFF",
           "-DCMAKE_POLICY_VERSION_MINIMUM=3.5", f"-DPython3_EXECUTABLE={venv}/bin/python",
           f"-DDVL_GAPFILL_CARGO_PROFILE={os.environ.get('DVL_GAPFILL_COLCON_PROFILE', 'dev')}",
           f"-DDVL_GAPFILL_CARGO_FEATURES={os.environ.get('DVL_GAPFILL_COLCON_FEATURES', 'security')}",
           "-DDVL_GAPFILL_CARGO_FLAGS=--frozen"]
    t0 = time.monotonic()
    r = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True)
    seconds = time.monotonic() - t0
    if r.returncode != 0:
        for log in sorted((ws / "log").glob("latest_build/*/stdout_stderr.log")):
            print(f"--- {log}\n{log.read_text()[-4000:]}", file=sys.stderr)
        fail(f"colcon build exited {r.returncode}:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    for name in ("dvl_gapfill_msgs", PKG):
        if f"Finished <<< {name}" not in r.stdout:
            fail(f"colcon did not build {name}:\n{r.stdout}")
    return seconds


def check_tree(prefix):
    """The files `ros2 run`, launch and the binary need under the package's prefix."""
    exe = prefix / "lib" / PKG / PKG
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        fail(f"no executable {exe}")
    share = prefix / "share" / PKG
    for rel in ["package.xml", "config/params.yaml", "config/presets/water_linked_a50.yaml",
                "launch/dvl_gapfill.launch.py", "launch/dvl_gapfill.launch.xml",
                "models/lstm_m12.safetensors", "models/water_linked_a50/lstm_m12.safetensors"]:
        if not (share / rel).is_file():
            fail(f"missing share/{PKG}/{rel}")
    marker = prefix / "share/ament_index/resource_index/packages" / PKG
    if not marker.is_file():
        fail(f"no ament index marker {marker}")
    ok(f"install tree: {exe.relative_to(prefix.parent)}, share/{PKG}/{{config,launch,models}}, package.xml, ament index")
    return exe, share


def sourced(ws, code):
    """`code` run by the venv's python with the workspace's install/setup.sh sourced."""
    script = f". '{ws / 'install/setup.sh'}' && exec python -c \"$0\""
    r = subprocess.run(["sh", "-c", script, code], capture_output=True, text=True, cwd=tempfile.gettempdir())
    if r.returncode != 0:
        fail(f"with install/setup.sh sourced: {r.stderr}")
    return r.stdout.strip()


def check_index(ws, share):
    code = ("from ament_index_python.packages import get_package_share_directory, get_package_prefix; "
            f"print(get_package_share_directory('{PKG}')); print(get_package_prefix('dvl_gapfill_msgs'))")
    found = sourced(ws, code).splitlines()
    if Path(found[0]).resolve() != share.resolve():
        fail(f"get_package_share_directory('{PKG}') = {found[0]}, expected {share}")
    ok(f"ament_index_python: share directory {found[0]}; dvl_gapfill_msgs at {found[1]}")


def check_banks(exe, share, elsewhere):
    """The installed binary, started in `elsewhere`, resolves `shipped` to share/ and loads the banks."""
    cases = [([], share / "models"),
             (["--params-file", str(share / "config/presets/water_linked_a50.yaml")], share / "models/water_linked_a50")]
    for extra, bank in cases:
        argv = [str(exe), "node", "--check", "--ros-args", "--params-file", str(share / "config/params.yaml"), *extra]
        r = subprocess.run(argv, cwd=elsewhere, capture_output=True, text=True)
        line = next((l for l in r.stdout.splitlines() if l.startswith("models: ")), "")
        want = f"models: {bank.resolve()} ("
        if r.returncode != 0 or not line.startswith(want) or " 0 loaded" in line:
            fail(f"{' '.join(argv)} (in {elsewhere}): exit {r.returncode}, `{line}`, expected `{want}N loaded)`\n{r.stderr}")
        ok(f"installed binary from {elsewhere}: {line}")
    # as `ros2 run dvl_gapfill dvl_gapfill --ros-args ...` starts it: a leading --ros-args is the node
    # (a bad parameter stops it before DDS)
    r = subprocess.run([str(exe), "--ros-args", "-p", "engine.metod:=hold"], cwd=elsewhere, capture_output=True, text=True)
    if r.returncode != 2 or "did you mean `engine.method`" not in r.stderr:
        fail(f"{exe} --ros-args -p engine.metod:=hold: exit {r.returncode}, not the node's refusal: {r.stderr}")
    ok("installed binary started as ros2 run does (--ros-args first) is the node")


def check_launch(share):
    """Both installed launch files name the package's executable and its share/ config."""
    made = run_launch_file(share / "launch/dvl_gapfill.launch.py")
    nodes = [a for a in made["actions"] if a["kind"] == "Node"]
    if len(nodes) != 1 or nodes[0]["package"] != PKG or nodes[0]["executable"] != PKG:
        fail(f"launch.py: expected one Node(package={PKG}, executable={PKG}), got {made['actions']}")
    params = " ".join(map(str, nodes[0]["parameters"]))
    if f"FindPackageShare({PKG})" not in params or "params.yaml" not in params:
        fail(f"launch.py: the Node's parameters do not come from FindPackageShare: {params}")
    if made["args"].get("from_package") != "true":
        fail(f"launch.py installed: from_package defaults to {made['args'].get('from_package')}, not true")
    root = ET.parse(share / "launch/dvl_gapfill.launch.xml").getroot()
    node = root.find("node")
    defaults = {a.get("name"): a.get("default") for a in root.findall("arg")}
    if node is None or node.get("pkg") != PKG or node.get("exec") != PKG or defaults.get("from_package") != "true":
        fail(f"launch.xml: no <node pkg={PKG} exec={PKG}> chosen by default: {ET.tostring(root)[:400]}")
    if not all("find-pkg-share dvl_gapfill" in p.get("from", "") for p in node.findall("param")):
        fail("launch.xml: the node's params files are not from find-pkg-share")
    src = ET.parse(REPO / "launch_scripts/dvl_gapfill.launch.xml").getroot()
    if {a.get("name"): a.get("default") for a in src.findall("arg")}.get("from_package") != "false":
        fail("launch_scripts/dvl_gapfill.launch.xml: the source tree's copy must default to the by-path form")
    ok("installed launch files: Node(package, executable) with FindPackageShare config, the default there")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", action="store_true", help="keep the temporary workspace (its path is printed)")
    a = ap.parse_args()
    ws = Path(tempfile.mkdtemp(prefix="dvl_gapfill_colcon_"))
    try:
        seconds = colcon_build(ws)
        ok(f"colcon build of {REPO} (dvl_gapfill_msgs, dvl_gapfill) in {seconds:.1f} s")
        exe, share = check_tree(ws / "install" / PKG)
        check_index(ws, share)
        check_banks(exe, share, ws / "log")
        check_launch(share)
    finally:
        if a.keep:
            print(f"colcon_check: workspace kept: {ws}")
        else:
            subprocess.run(["rm", "-rf", str(ws)], check=False)
    print("colcon_check: 6 passed, 0 failed")


if __name__ == "__main__":
    main()
