#!/usr/bin/env bash
# Runs the whole test suite inside a private network namespace, so no DDS
# traffic (discovery multicast included) can leave loopback. Needs root or
# unprivileged user namespaces (`unshare -rn` is tried when not root).
# Builds with the `security` feature (DDS Security, needs libssl-dev and
# pkg-config) so tests/security.rs runs too; DVL_GAPFILL_TEST_FEATURES=""
# builds without it (tests/security.rs is then compiled out).
# Usage: scripts/test.sh [extra cargo test args]
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${DVL_GAPFILL_NETNS:-}" != "1" ]; then
  if [ "$(id -u)" = "0" ]; then flags="-n"; else flags="-rn"; fi
  exec unshare $flags env DVL_GAPFILL_NETNS=1 bash "$0" "$@"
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
if [ -n "$features" ]; then
  cargo test --locked --features "$features" "$@"
else
  cargo test --locked "$@"
fi
