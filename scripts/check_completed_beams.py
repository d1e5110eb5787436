#!/usr/bin/env python3
"""The completed-beams topic on masked replays of the shared A50 recordings (issue #28's
acceptance; docs/node.md, "Completed beams").

Usage: python3 scripts/check_completed_beams.py [BINARY] [DATA_DIR]
  BINARY    default target/release/dvl_gapfill
  DATA_DIR  default ../shared/data/waterlinked_a50

For each recording and each mask (`random:0.3` seeds 1-3, and 2 s outages of each of the
14 patterns every 8 s), it runs `replay REC -o OUT --config config/presets/water_linked_a50.yaml
--mask M --seed S` and reads OUT with rosbags (an implementation nobody here wrote), matching
the input `/dvl/data`, the twist, the status and `/dvl/beams_completed` by header stamp. Every
completed-beams message must pass:
  1. measured beams (status `beam_source` measured) equal the input's, rounded to float32;
  2. `velocity` equals the twist of the same stamp (exactly), and a sample without a twist
     has `beam_velocities_valid` false;
  3. `beam_unit_vec . velocity` reproduces each filled beam within 1e-6 m/s;
and there is one message per input sample. Prints one line per recording and mask kind and
exits 1 on the first failed check (naming it). Needs `pip install rosbags==0.11.9 numpy`.
No DDS is started.
"""
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tests" / "peers"))
from typestore import make_store  # noqa: E402

PRESET = REPO / "config/presets/water_linked_a50.yaml"
RECS = ["wl_dvl_circle", "wl_dvl_fast_rectangle", "wl_dvl_slow_rectangle"]
PATTERNS = ["m1", "m2", "m3", "m4", "m12", "m13", "m14", "m23", "m24", "m34", "m123", "m124", "m134", "m234"]
MASKS = [("random:0.3", [("random:0.3", s) for s in (1, 2, 3)]),
         ("outage:2s:every=8s x 14 patterns", [(f"outage:2s:every=8s:pattern={p}", 1) for p in PATTERNS])]
SOURCE_MEASURED = 0
QUALITY_FILLED = 0.5
TOLERANCE_MPS = 1e-6


def stamp(msg):
    return (msg.header.stamp.sec, msg.header.stamp.nanosec)


def read_outputs(path, store):
    """{topic: {stamp: message}} of the four topics the checks read."""
    topics = {"/dvl/data": {}, "/dvl/twist": {}, "/dvl/gapfill_status": {}, "/dvl/beams_completed": {}}
    counts = {t: 0 for t in topics}
    with AnyReader([Path(path)], default_typestore=store) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            topics[conn.topic][stamp(msg)] = msg
            counts[conn.topic] += 1
    return topics, counts


def fail(what):
    print(f"FAIL: {what}")
    sys.exit(1)


def check_message(where, dvl_in, twist, status, out):
    """The three checks on one sample; returns the number of filled beams it carries."""
    for i in range(4):
        if status.beam_source[i] == SOURCE_MEASURED:
            want = np.float32(dvl_in.beams[i].velocity)
            if out.beam_velocity[i] != want:
                fail(f"{where}: measured beam {i + 1} is {out.beam_velocity[i]!r}, the input {want!r}")
    if twist is None:
        if out.beam_velocities_valid:
            fail(f"{where}: no twist went out, but the beams are marked valid")
        return 0
    lin = twist.twist.twist.linear
    v = out.velocity
    if (v.x, v.y, v.z) != (lin.x, lin.y, lin.z):
        fail(f"{where}: velocity {(v.x, v.y, v.z)} differs from the twist {(lin.x, lin.y, lin.z)}")
    filled = 0
    for i in range(4):
        if out.beam_quality[i] == QUALITY_FILLED:
            u = out.beam_unit_vec[i]
            err = abs(u.x * v.x + u.y * v.y + u.z * v.z - float(out.beam_velocity[i]))
            if not err <= TOLERANCE_MPS:
                fail(f"{where}: filled beam {i + 1} is {err:.3g} m/s off beam_unit_vec . velocity")
            filled += 1
    return filled


def check_replay(binary, rec_dir, mask, seed, tmp, store):
    """Replays one recording with one mask; returns (messages, filled beams, invalid messages)."""
    out = os.path.join(tmp, "out.mcap")
    run = subprocess.run([binary, "replay", str(rec_dir), "-o", out, "--config", str(PRESET), "--mask", mask,
                          "--seed", str(seed), "--quiet", "--allow-empty-score"], capture_output=True, text=True)
    if run.returncode != 0:
        fail(f"replay of {rec_dir.name} with {mask} exited {run.returncode}: {run.stderr.strip()}")
    topics, counts = read_outputs(out, store)
    where = f"{rec_dir.name} {mask} seed {seed}"
    if counts["/dvl/beams_completed"] != counts["/dvl/data"]:
        fail(f"{where}: {counts['/dvl/beams_completed']} completed-beams messages for {counts['/dvl/data']} input samples")
    filled = invalid = 0
    for key, out_msg in topics["/dvl/beams_completed"].items():
        status = topics["/dvl/gapfill_status"].get(key)
        dvl_in = topics["/dvl/data"].get(key)
        if status is None or dvl_in is None:
            fail(f"{where}: stamp {key} has no input or no status")
        filled += check_message(f"{where} stamp {key}", dvl_in, topics["/dvl/twist"].get(key), status, out_msg)
        invalid += not out_msg.beam_velocities_valid
    return counts["/dvl/beams_completed"], filled, invalid


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else str(REPO / "target/release/dvl_gapfill")
    data = Path(sys.argv[2] if len(sys.argv) > 2 else REPO.parent / "shared/data/waterlinked_a50")
    store = make_store(REPO)
    print("| recording | masks | messages | filled beams | marked invalid | checks |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for rec in RECS:
            for label, runs in MASKS:
                totals = [0, 0, 0]
                for mask, seed in runs:
                    for k, x in enumerate(check_replay(binary, data / rec, mask, seed, tmp, store)):
                        totals[k] += x
                print(f"| {rec} | `{label}` | {totals[0]} | {totals[1]} | {totals[2]} | pass |")


if __name__ == "__main__":
    main()
