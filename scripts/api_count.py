#!/usr/bin/env python3
"""The public surface of the engine crate, counted from rustdoc's JSON (needs a nightly
toolchain): every documented public item (modules, types, functions and methods, constants,
fields, variants; trait-impl members and the impls themselves not counted) and the distinct
names among them.

Usage: python3 scripts/api_count.py [CRATE_DIR]   (default crates/core; prints two counts)"""
import json, os, subprocess, sys, tempfile

crate = sys.argv[1] if len(sys.argv) > 1 else "crates/core"
target = os.environ.get("API_COUNT_TARGET", os.path.join(tempfile.gettempdir(), "dvl_gapfill_api_count"))
subprocess.run(["cargo", "+nightly", "rustdoc", "--lib", "-q", "--manifest-path", os.path.join(crate, "Cargo.toml"),
                "--target-dir", target, "--", "-Z", "unstable-options", "--output-format", "json"], check=True)
doc_dir = os.path.join(target, "doc")
files = [f for f in os.listdir(doc_dir) if f.endswith(".json")]
pkg = None
for line in open(os.path.join(crate, "Cargo.toml")):
    if line.startswith("name"):
        pkg = line.split("=")[1].strip().strip('"').replace("-", "_")
        break
doc = json.load(open(os.path.join(doc_dir, pkg + ".json")))
index = doc["index"]
# members of trait impls (Default::default, FromStr::from_str, ...) are the trait's names, not ours
trait_members = set()
for item in index.values():
    inner = item.get("inner", {})
    if "impl" in inner and inner["impl"].get("trait") is not None:
        trait_members.update(str(i) for i in inner["impl"]["items"])
        trait_members.add(str(item["id"]))
items, names, item_names = 0, set(), set()
for iid, item in index.items():
    if item.get("crate_id") != 0 or iid in trait_members:
        continue
    kind = next(iter(item.get("inner", {})), None)
    if kind in (None, "impl", "use", "primitive"):
        continue
    if item.get("visibility") != "public" and kind not in ("struct_field", "variant"):
        continue
    if item.get("name") is None:
        continue
    items += 1
    names.add(item["name"])
    if kind not in ("struct_field", "variant"):
        item_names.add(item["name"])
print(f"{pkg}: {items} public items, {len(names)} distinct public names "
      f"({len(item_names)} without fields and enum variants)")
