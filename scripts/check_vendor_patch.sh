#!/usr/bin/env bash
# Checks that vendor/rustdds is exactly upstream rustdds 0.15.1 as published
# with the kept files copied and vendor/rustdds-user-data.patch applied.
#
#   scripts/check_vendor_patch.sh               # check (exit 1 on any difference)
#   scripts/check_vendor_patch.sh --regenerate  # rewrite the patch from vendor/rustdds
#
# Upstream comes from the cargo cache (the .crate archive, sha256-checked);
# if it is not there, a throwaway cargo project under a temp dir runs
# `cargo fetch`. Nothing in this repository is built or fetched.
set -euo pipefail

VERSION=0.15.1
# Registry checksum of rustdds-0.15.1.crate (as in any Cargo.lock).
SHA256=42683a88b9dc025d7d45771b88d20846443b4901ec4b045ca78b8dd316ab616f
# What vendor/rustdds keeps of the crate; everything else is left out.
KEPT=(src Cargo.toml LICENSE.md README.md SECURITY.md rustfmt.toml)

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
vendored=$root/vendor/rustdds
patchfile=$root/vendor/rustdds-user-data.patch
cargo_home=${CARGO_HOME:-$HOME/.cargo}

mode=check
case "${1:-}" in
  "") ;;
  --regenerate) mode=regenerate ;;
  *) echo "usage: $0 [--regenerate]" >&2; exit 2 ;;
esac

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

find_crate() {
  compgen -G "$cargo_home/registry/cache/*/rustdds-$VERSION.crate" | head -n1 || true
}

crate=$(find_crate)
if [[ -z $crate ]]; then
  echo "rustdds $VERSION not in the cargo cache; fetching it in a throwaway project" >&2
  mkdir -p "$tmp/fetch/src"
  cat >"$tmp/fetch/Cargo.toml" <<EOF
[package]
name = "fetch-rustdds"
version = "0.0.0"
edition = "2021"
publish = false

[dependencies]
rustdds = "=$VERSION"
EOF
  echo 'fn main() {}' >"$tmp/fetch/src/main.rs"
  (cd "$tmp/fetch" && cargo fetch --quiet)
  crate=$(find_crate)
  [[ -n $crate ]] || { echo "FAIL: cargo fetch did not leave rustdds-$VERSION.crate in $cargo_home/registry/cache" >&2; exit 1; }
fi

echo "$SHA256  $crate" | sha256sum --check --quiet - >/dev/null \
  || { echo "FAIL: $crate does not have the registry checksum $SHA256" >&2; exit 1; }

# a/ = upstream's kept files, b/ = the result (patched upstream, or the vendored tree).
tar -xzf "$crate" -C "$tmp"
mkdir "$tmp/a"
for f in "${KEPT[@]}"; do cp -a "$tmp/rustdds-$VERSION/$f" "$tmp/a/"; done

if [[ $mode == regenerate ]]; then
  mkdir "$tmp/b"
  for f in "${KEPT[@]}"; do cp -a "$vendored/$f" "$tmp/b/"; done
  extra=$(cd "$vendored" && ls -A | grep -vxF -f <(printf '%s\n' "${KEPT[@]}") || true)
  [[ -z $extra ]] || { echo "FAIL: vendor/rustdds has files outside the kept list: $extra" >&2; exit 1; }
  # diff exits 1 when the trees differ. Timestamps are dropped so the patch is
  # stable, and a new file's old side is /dev/null (for patch and git apply).
  (
    cd "$tmp"
    LC_ALL=C diff -ruN a b || [[ $? -eq 1 ]]
  ) | awk -v a="$tmp" '
    /^(---|\+\+\+) / { sub(/\t.*$/, "") }
    /^--- a\// { if (system("test -e \"" a "/" substr($0, 5) "\"") != 0) $0 = "--- /dev/null" }
    { print }
  ' >"$patchfile"
  echo "wrote $patchfile"
fi

cp -a "$tmp/a" "$tmp/patched"
if ! patch -p1 --quiet --no-backup-if-mismatch -d "$tmp/patched" <"$patchfile" >"$tmp/patch.log" 2>&1; then
  cat "$tmp/patch.log" >&2
  echo "FAIL: vendor/rustdds-user-data.patch does not apply to rustdds $VERSION" >&2
  exit 1
fi

if ! diff -r "$tmp/patched" "$vendored" >"$tmp/diff.log" 2>&1; then
  sed "s|$tmp/patched|upstream+patch|g" "$tmp/diff.log" >&2
  echo "FAIL: vendor/rustdds differs from rustdds $VERSION + vendor/rustdds-user-data.patch" >&2
  exit 1
fi

files=$(grep -c '^+++ ' "$patchfile")
echo "OK: vendor/rustdds = rustdds $VERSION (${KEPT[*]}) + vendor/rustdds-user-data.patch ($files files)"
