#!/usr/bin/env python3
"""The house rules of issue #25, checked on the source tree (no build):

* no import circle between two files of a crate (`use crate::…` / `use super::…` and paths in code,
  comments and doc links not counted);
* no non-test source file over 600 lines (a file's `#[cfg(test)]` module at its end and files named
  tests.rs do not count);
* `Engine::step` and the calibrator's entry points (`Calibrator::plan`, `Calibrator::observe`) under 60 lines.

Usage: python3 scripts/house_check.py   (from the repository root; exit 1 on any violation)
"""
import os
import re
import sys

CRATES = ["crates/core/src", "crates/tools/src", "crates/ros/src", "crates/rosargs/src", "crates/msgs/src", "src"]
MAX_LINES = 600
MAX_ENTRY_LINES = 60


def modules(root):
    mods = {}
    for d, _, fs in os.walk(root):
        for f in fs:
            if f.endswith(".rs"):
                rel = os.path.relpath(os.path.join(d, f), root)[:-3]
                name = rel.replace("/mod", "").replace(os.sep, "::")
                mods["" if name in ("lib", "main") else name] = os.path.join(d, f)
    return mods


def deps(mod, path, mods):
    code = open(path).read().split("#[cfg(test)]")[0]
    code = "\n".join(l for l in code.split("\n") if not l.strip().startswith("//"))
    found = set(re.findall(r"crate::([a-z_]+(?:::[a-z_]+)*)", code))
    # `super::x` from a file module `a::b` (a/b.rs) is `a::x`; from a folder module `a::b` (a/b/mod.rs) it is `a::x` too
    parent = "::".join(mod.split("::")[:-1])
    for m in re.findall(r"\buse\s+super::([a-z_]+(?:::[a-z_]+)*)", code):
        found.add(f"{parent}::{m}" if parent else m)
    out = set()
    for o in found:
        parts = o.strip(":").split("::")
        for i in range(len(parts), 0, -1):
            cand = "::".join(parts[:i])
            if cand in mods and cand != mod:
                out.add(cand)
                break
    return out


def main():
    bad = []
    for root in CRATES:
        mods = modules(root)
        graph = {m: deps(m, p, mods) for m, p in mods.items()}
        for a in graph:
            for b in graph[a]:
                if a < b and a in graph.get(b, ()):
                    bad.append(f"{root}: import circle {a} <-> {b}")
        for m, p in mods.items():
            if os.path.basename(p) == "tests.rs":
                continue
            lines = open(p).read().split("\n")
            end = next((i for i, l in enumerate(lines) if l.startswith("#[cfg(test)]")), len(lines))
            if end > MAX_LINES:
                bad.append(f"{p}: {end} non-test lines (> {MAX_LINES})")
    for path, fns in [("crates/core/src/engine.rs", ["step"]), ("crates/core/src/calibration/mod.rs", ["plan", "observe"])]:
        if not os.path.exists(path):
            bad.append(f"{path}: missing")
            continue
        text = open(path).read().split("\n")
        for fn in fns:
            start = next(i for i, l in enumerate(text) if re.match(rf"\s*pub(\(crate\))? fn {fn}\(", l))
            end = next(i for i in range(start, len(text)) if text[i] == "    }")
            n = end - start + 1
            print(f"{path}: fn {fn}: {n} lines")
            if n > MAX_ENTRY_LINES:
                bad.append(f"{path}: fn {fn} has {n} lines (> {MAX_ENTRY_LINES})")
    for b in bad:
        print(b)
    print("house rules: ok" if not bad else f"house rules: {len(bad)} violations")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
