#!/usr/bin/env bash
# The core crate on aarch64: cross-builds its model tests for aarch64-unknown-linux-gnu and runs them
# under qemu-user (for the bits, not for speed): the fused pass against the plain LSTM bit for bit,
# the paired pass against two single ones, the shipped models against their golden output bits
# (written on x86-64), and an engine with reused and paired passes against one running every pass.
# Then counts the vector instructions of the pass's inner loop in the aarch64 build.
# Needs (once): rustup target add aarch64-unknown-linux-gnu; apt-get install gcc-aarch64-linux-gnu qemu-user.
# Usage: scripts/aarch64_check.sh [TARGET_DIR]   (default /tmp/dvl_gapfill_aarch64; about 5 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
target_dir=${1:-/tmp/dvl_gapfill_aarch64}
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu"
export CARGO_TARGET_DIR=$target_dir
args=(--release -p dvl_gapfill_core --target aarch64-unknown-linux-gnu)
cargo test "${args[@]}" --lib model::
cargo test "${args[@]}" --test it -- model_bits pass_reuse
bin=$(ls "$target_dir"/aarch64-unknown-linux-gnu/release/deps/it-* | grep -v '\.d$' | head -1)
range=$(aarch64-linux-gnu-nm "$bin" | awk '/FusedLstm10forward_on/ {a=$1} /FusedLstm12forward_pair/ {b=$1} END {print a, b}')
read -r start stop <<< "$range"
aarch64-linux-gnu-objdump -d --no-show-raw-insn --start-address=0x"$start" --stop-address=0x"$stop" "$bin" > "$target_dir/forward_on.s"
echo "FusedLstm::forward_on on aarch64: $(grep -cE 'fmul\s+v[0-9]+\.4s' "$target_dir/forward_on.s") fmul.4s, $(grep -cE 'fadd\s+v[0-9]+\.4s' "$target_dir/forward_on.s") fadd.4s, $(grep -c fmla "$target_dir/forward_on.s") fmla (none: no fused multiply-add, the same bits)"
