#!/usr/bin/env python3
"""What the depth-rate row does to the position (issue #40): the horizontal dead-reckoning error
at the end of masked outages on the A-KIT trajectories, without and with the row.

    python3 scripts/akit_dead_reckoning.py [TRAJECTORY_DIR ...] [--bin BIN] [--patterns m12,m123]
        [--mask outage:10s:every=60s:pattern={p}:start=5s] [--json OUT.json]

Each trajectory folder (default ../shared/data/akit/trajectory1..9) is converted by
scripts/akit_to_bag.py into a temporary bag. Its depth/attitude time offset is fitted by
`BIN calibrate` on the OTHER trajectories' bags (leave one out), then for each pattern it runs
`BIN replay BAG --mask MASK --json ... --config config/presets/snapir_ins.yaml --ros-args
-p depth.time_offset_s:=X -p attitude.time_offset_s:=X -p depth.rate_row:=false|true` and reads
the `dead_reckoning` object of the JSON (docs/evaluation.md, "Dead reckoning through outages").
Prints, per pattern and method, the end error pooled over every complete stretch (RMS, m and % of
the distance travelled) without and with the row. Exit 0 ok, 1 a replay failed, 2 usage.
"""

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PRESET = REPO / "config/presets/snapir_ins.yaml"


def run(cmd):
    out = subprocess.run([str(c) for c in cmd], capture_output=True, text=True)
    if out.returncode != 0:
        print(f"akit_dead_reckoning.py: {' '.join(map(str, cmd[:3]))} … failed ({out.returncode}): {out.stderr.strip()}", file=sys.stderr)
        sys.exit(1)
    return out.stdout


def offset_s(binary, bags):
    for line in run([binary, "calibrate", *bags, "--config", PRESET]).splitlines():
        if line.strip().startswith("time_offset_s:"):
            return float(line.split(":", 1)[1])
    print("akit_dead_reckoning.py: calibrate printed no offset", file=sys.stderr)
    sys.exit(1)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("trajectories", nargs="*", type=Path,
                    default=[REPO.parent / "shared/data/akit" / f"trajectory{i}" for i in range(1, 10)])
    ap.add_argument("--bin", type=Path, default=REPO / "target/release/dvl_gapfill")
    ap.add_argument("--patterns", default="m12,m123")
    ap.add_argument("--mask", default="outage:10s:every=60s:pattern={p}:start=5s")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    if not a.bin.exists() or any(not (t / "dvl.csv").exists() for t in a.trajectories):
        print("akit_dead_reckoning.py: missing binary or trajectory folder", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        bags = [Path(tmp) / f"bag{i}" for i in range(len(a.trajectories))]
        for t, b in zip(a.trajectories, bags):
            run([sys.executable, REPO / "scripts/akit_to_bag.py", t, b])
        pooled = {}
        offsets = []
        for i, bag in enumerate(bags):
            others = [b for j, b in enumerate(bags) if j != i] or [bag]
            tau = offset_s(a.bin, others)
            offsets.append(tau)
            for p in a.patterns.split(","):
                for row in ("false", "true"):
                    out = Path(tmp) / f"{i}_{p}_{row}.json"
                    run([a.bin, "replay", bag, "-o", Path(tmp) / "out.mcap", "--mask", a.mask.replace("{p}", p), "--json", out,
                         "--quiet", "--config", PRESET, "--model-dir", REPO / "models", "--ros-args",
                         "-p", f"depth.time_offset_s:={tau}", "-p", f"attitude.time_offset_s:={tau}", "-p", f"depth.rate_row:={row}"])
                    dr = json.loads(out.read_text())["dead_reckoning"]
                    for s in (s for s in dr["stretches"] if s["complete"] and s["methods"]):
                        for e in s["methods"]:
                            pooled.setdefault((p, e["method"], row), []).append((e["end_error_m"], e["end_error_pct"]))
    rms = lambda xs: math.sqrt(sum(x * x for x in xs) / len(xs))
    print(f"A-KIT dead reckoning, {len(a.trajectories)} trajectories, mask {a.mask}, leave-one-out offsets "
          + ", ".join(f"{t:.2f}" for t in offsets) + " s")
    print("\n| pattern | method | stretches | end error RMS without, m (%) | with, m (%) | change |\n|---|---|---|---|---|---|")
    rows = []
    for (p, m, row), v in sorted(pooled.items()):
        if row != "false":
            continue
        w = pooled[(p, m, "true")]
        off, on = rms([x[0] for x in v]), rms([x[0] for x in w])
        print(f"| {p} | {m} | {len(v)} | {off:.2f} ({rms([x[1] for x in v]):.1f} %) | {on:.2f} ({rms([x[1] for x in w]):.1f} %) | {100 * (on / off - 1):+.1f} % |")
        rows.append({"pattern": p, "method": m, "stretches": len(v), "rms_m_without": off, "rms_m_with": on})
    if a.json:
        a.json.write_text(json.dumps({"mask": a.mask, "offsets_s": offsets, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
