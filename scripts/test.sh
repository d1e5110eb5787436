#!/usr/bin/env bash
# The test command: installs what the tests need, then runs the whole test suite
# inside a private network namespace, so no DDS traffic (discovery multicast
# included) can leave loopback.
#
# 1. Setup, outside the namespace (which has no network); quick and idempotent,
#    it only installs what is missing:
#    - apt: iproute2 util-linux (ip, unshare), tmux (monitor tests),
#      libssl-dev pkg-config (the `security` feature), openssl (test keystore);
#      `apt-get update` runs only when one of them is missing;
#    - pip, pinned: the independent Python peers (rosbags, cyclonedds, numpy);
#    - `cargo fetch --locked`: every crate of Cargo.lock, test-only and
#      `security` crates included;
#    - scripts/ros2_setup.sh, when it exists (the ROS 2 Jazzy venv), and colcon in that venv,
#      pinned (COLCON_PINS, a few seconds), for scripts/colcon_check.py.
#    DVL_GAPFILL_SKIP_SETUP=1 skips this step; DVL_GAPFILL_SETUP_ONLY=1 stops after it.
# 2. Re-runs itself under `unshare -n` (`unshare -rn` when not root; needs root or
#    unprivileged user namespaces), brings up lo with multicast routed on it,
#    refuses to go on if any other interface is visible, builds the tests
#    (`cargo test --locked --workspace --features security --no-run`), runs them,
#    and prints one timing line: setup, build and test seconds. Before the build it runs
#    scripts/test_house_check.py (the house checker's own tests, a few seconds) and
#    scripts/house_check.py on this tree; a failure there fails the script too, after the
#    cargo tests have run. After a full run's cargo tests, scripts/colcon_check.py builds the
#    repository with `colcon build` in a temporary workspace (msg/ and ros_package/; cargo
#    offline on the tests' own build, so it mostly links; about 40 s) and checks the install
#    tree; its seconds are in the timing line. Only a run without arguments does it (not --quick,
#    not with cargo test arguments or DVL_GAPFILL_TEST_PACKAGES); DVL_GAPFILL_SKIP_COLCON=1 skips it.
#    DVL_GAPFILL_TEST_FEATURES="" builds without the feature (tests/it/security.rs is
#    then compiled out); DVL_GAPFILL_TEST_PACKAGES="a b" tests those packages only.
# Usage: scripts/test.sh [extra cargo test args]   the whole suite
#        scripts/test.sh --quick [args]             the inner loop: unit tests of every
#                                                   crate and the core's integration tests
set -euo pipefail
cd "$(dirname "$0")/.."

# pinned Python peers nobody here wrote: rosbags (wire format, bags; make_bags.py
# also imports numpy) and Cyclone DDS (live interop, tests/it/cyclone_peer.rs)
PIP_PINS=(rosbags==0.11.9 cyclonedds==11.0.1 numpy==2.4.6)
# colcon from PyPI for scripts/colcon_check.py, installed into the ROS 2 venv (its ament_cmake
# builds the packages): the top three and everything they pull in, pinned
COLCON_PINS=(colcon-core==0.21.3 colcon-ros==0.5.0 colcon-cmake==0.2.30
  colcon-library-path==0.2.1 colcon-pkg-config==0.1.0 colcon-python-setup-py==0.2.9
  colcon-recursive-crawl==0.2.3 colcon-test-result==0.3.8 coverage==7.18.0 distlib==0.4.5
  pytest-cov==7.1.0 pytest-repeat==0.9.4 pytest-rerunfailures==16.7)
ROS2_VENV_DIR=target/ros2-venv

say() { echo "scripts/test.sh: $*" >&2; }

# run as root, or through sudo when there is one
as_root() {
  if [ "$(id -u)" = "0" ]; then
    "$@"
  elif command -v sudo >/dev/null; then
    sudo "$@"
  else
    say "not root and no sudo: run as root: $*"
    return 1
  fi
}

# apt packages whose command (or library) is missing
missing_apt() {
  command -v ip >/dev/null || echo iproute2
  command -v unshare >/dev/null || echo util-linux
  command -v tmux >/dev/null || echo tmux
  command -v openssl >/dev/null || echo openssl
  if ! command -v pkg-config >/dev/null; then
    echo pkg-config
    echo libssl-dev
  elif ! pkg-config --exists openssl; then
    echo libssl-dev
  fi
}

# pip pins (arguments) that the interpreter $PY does not have at exactly that version
missing_pip() {
  "${PY:-python3}" - "$@" <<'EOF'
import sys
from importlib import metadata
for pin in sys.argv[1:]:
    name, version = pin.split("==")
    try:
        found = metadata.version(name)
    except metadata.PackageNotFoundError:
        found = None
    if found != version:
        print(pin)
EOF
}

setup() {
  local apt pip
  apt=$(missing_apt)
  if [ -n "$apt" ]; then
    # shellcheck disable=SC2086 # one package name per word
    set -- $apt
    say "installing" "$@"
    as_root apt-get update -qq
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@"
  fi
  if ! command -v python3 >/dev/null; then
    say "python3 is missing: the Python peers need Python 3 with pip"
    return 1
  fi
  pip=$(missing_pip "${PIP_PINS[@]}")
  if [ -n "$pip" ]; then
    # shellcheck disable=SC2086 # one pin per word
    set -- $pip
    say "installing" "$@"
    PIP_ROOT_USER_ACTION=ignore python3 -m pip install --quiet --disable-pip-version-check "$@"
  fi
  # the network namespace has no network: download the locked crates now
  cargo fetch --locked
  if [ -f scripts/ros2_setup.sh ]; then
    bash scripts/ros2_setup.sh
    pip=$(PY=$ROS2_VENV_DIR/bin/python missing_pip "${COLCON_PINS[@]}")
    if [ -n "$pip" ]; then
      # shellcheck disable=SC2086 # one pin per word
      set -- $pip
      say "installing into $ROS2_VENV_DIR" "$@"
      "$ROS2_VENV_DIR/bin/python" -m pip install --quiet --disable-pip-version-check --only-binary=:all: \
        -c "$ROS2_VENV_DIR/ros2-jazzy-lock.txt" "$@"
    fi
  fi
}

if [ "${DVL_GAPFILL_NETNS:-}" != "1" ]; then
  t_setup=$SECONDS
  if [ "${DVL_GAPFILL_SKIP_SETUP:-}" != "1" ]; then
    setup
  fi
  if [ "${DVL_GAPFILL_SETUP_ONLY:-}" = "1" ]; then
    exit 0
  fi
  if [ "$(id -u)" = "0" ]; then flags="-n"; else flags="-rn"; fi
  exec unshare "$flags" env DVL_GAPFILL_NETNS=1 DVL_GAPFILL_SETUP_S=$((SECONDS - t_setup)) bash scripts/test.sh "$@"
fi
ip link set lo up
ip route add 224.0.0.0/4 dev lo 2>/dev/null || true
# refuse to go on if any interface other than lo exists in this namespace
if ip -o link show | awk -F': ' '{print $2}' | grep -qv '^lo$'; then
  echo "scripts/test.sh: a non-loopback interface is visible; refusing to run DDS tests" >&2
  exit 1
fi
export ROS_LOCALHOST_ONLY=1
export RAYON_NUM_THREADS=1
features="${DVL_GAPFILL_TEST_FEATURES-security}"
if [ -n "$features" ]; then feat=(--features "$features"); else feat=(); fi
# --workspace: the root package is only the binary; the crates/ hold the libraries
# and their unit tests (a plain `cargo test` at the root would test the binary only);
# DVL_GAPFILL_TEST_PACKAGES="a b" tests those packages instead (the second pass of .ci/run)
scope=(--workspace)
if [ -n "${DVL_GAPFILL_TEST_PACKAGES:-}" ]; then
  scope=()
  for p in $DVL_GAPFILL_TEST_PACKAGES; do scope+=(-p "$p"); done
fi
quick=0
if [ "${1:-}" = "--quick" ]; then
  quick=1
  # the inner loop: every crate's unit tests and the core's integration tests
  # (no DDS peers, no recordings, no soak)
  shift
  run_tests() {
    cargo test --locked "${scope[@]}" "${feat[@]}" --lib --bins "$@" &&
      cargo test --locked -p dvl_gapfill_core --test it "$@"
  }
else
  run_tests() { cargo test --locked "${scope[@]}" "${feat[@]}" "$@"; }
fi
# the house checker's own tests (fixture trees, the circle of 7f6428c; no cargo), then the
# house rules on this tree (no import circle, no file over 600 lines, no core fn over 80)
house=0
python3 scripts/test_house_check.py || house=$?
python3 scripts/house_check.py > /dev/null || { house=$?; python3 scripts/house_check.py | grep -v "^ " >&2 || true; }
# build first, then run, so the timing line tells the two apart
t_build=$SECONDS
run_tests --no-run "$@"
build_s=$((SECONDS - t_build))
t_tests=$SECONDS
status=0
run_tests "$@" || status=$?
tests_s=$((SECONDS - t_tests))
# the repository as a ROS 2 workspace source: one colcon build, the install tree checked
colcon_s=0
if [ "$quick" = "0" ] && [ "$#" = "0" ] && [ -z "${DVL_GAPFILL_TEST_PACKAGES:-}" ] && [ "${DVL_GAPFILL_SKIP_COLCON:-}" != "1" ]; then
  t_colcon=$SECONDS
  colcon=0
  DVL_GAPFILL_COLCON_FEATURES="$features" bash -c ". '$ROS2_VENV_DIR/env.sh' && exec python scripts/colcon_check.py" || colcon=$?
  colcon_s=$((SECONDS - t_colcon))
  if [ "$colcon" != "0" ] && [ "$status" = "0" ]; then status=$colcon; fi
fi
say "timing: setup ${DVL_GAPFILL_SETUP_S:-0} s, build ${build_s} s, tests ${tests_s} s, colcon ${colcon_s} s (exit ${status})"
if [ "$house" != "0" ]; then
  say "scripts/test_house_check.py or scripts/house_check.py failed (exit ${house})"
  if [ "$status" = "0" ]; then status=$house; fi
fi
exit "$status"
