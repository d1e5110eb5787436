#!/usr/bin/env python3
"""Masked replays of the Water Linked A50 recordings with the A50 preset, pooled over
the recordings (docs/evaluation.md, A50 section).

Usage: python3 scripts/a50_score.py [BINARY] [DATA_DIR] [MODEL_DIR]
  BINARY    default target/release/dvl_gapfill
  DATA_DIR  default ../shared/data/waterlinked_a50
  MODEL_DIR default "" = no bank (the preset's geometry and rate, the self-scored hold): the
            docs table. The shipped A50 bank (models/water_linked_a50) was trained on these
            same recordings, so its scores here are in-sample; held-out scores of such banks
            come from scripts/a50_loro.py.

For each mask (`random:0.3` with seeds 1-3 and with seeds 1-20, `outage:2s:every=8s` with
seed 1, and that outage from every start second 0-7 for each of the 14 patterns: 402 replays,
under a minute)
and each recording it runs `replay REC --config config/presets/water_linked_a50.yaml --mask M
--seed S --json J` and pools the rows per method and missing count: velocity RMSE
(weighted by scored samples), full-state NEES mean and share inside the 95 % ellipsoid
(weighted by the samples behind them), the largest NEES of one fill and the smallest published
σ in any direction. Prints one markdown table. No DDS is started.
"""
import json
import math
import os
import subprocess
import sys
import tempfile

PRESET = "config/presets/water_linked_a50.yaml"
RECS = ["wl_dvl_circle", "wl_dvl_fast_rectangle", "wl_dvl_slow_rectangle"]
PATTERNS = ["m1", "m2", "m3", "m4", "m12", "m13", "m14", "m23", "m24", "m34", "m123", "m124", "m134", "m234"]
# (label, [(mask, seed)]): the acceptance masks, random:0.3 with seeds 1-20, then the same
# 2 s outages from every start second 0-7 for every pattern, so that the fills are many (seeds
# 1-3 give about 300-470 fills per missing count, the seed-1 outages about four outages)
RANDOM20_RUNS = [("random:0.3", s) for s in range(1, 21)]
MANY_OUTAGE_RUNS = [(f"outage:2s:every=8s:pattern={p}:start={t}s", 1) for p in PATTERNS for t in range(8)]
MASKS = [
    ("random:0.3", [("random:0.3", s) for s in (1, 2, 3)]),
    ("random:0.3, seeds 1-20", RANDOM20_RUNS),
    ("outage:2s:every=8s", [("outage:2s:every=8s", 1)]),
    ("outage:2s:every=8s, starts 0-7 s x 14 patterns", MANY_OUTAGE_RUNS),
]
METHODS = ["model", "hold", "adaptive_hold"]


def run(rec, mask, seed, tmp, binary, data, model_dir):
    """The `--json` score rows of one masked replay of recording `rec` in folder `data`
    with `binary` and the bank in `model_dir` ("" = none)."""
    j = os.path.join(tmp, f"{rec}_{seed}.json")
    out = os.path.join(tmp, f"{rec}_{seed}.mcap")
    subprocess.run(
        [binary, "replay", os.path.join(data, rec), "-o", out, "--config", PRESET, "--mask", mask,
         "--seed", str(seed), "--json", j, "--quiet", "--model-dir", model_dir],
        check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with open(j) as f:
        return json.load(f)["rows"]


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else "target/release/dvl_gapfill"
    data = sys.argv[2] if len(sys.argv) > 2 else "../shared/data/waterlinked_a50"
    model_dir = sys.argv[3] if len(sys.argv) > 3 else ""
    print("| mask | method | missing | samples | velocity RMSE (m/s) | × hold | full NEES mean (dim 3) | inside 95 % | largest NEES | smallest σ (m/s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for mask, runs in MASKS:
            rows = [r for rec in RECS for m, s in runs for r in run(rec, m, s, tmp, binary, data, model_dir)]
            pooled = {}
            for r in rows:
                if r["method"] not in METHODS or not r["samples"]:
                    continue
                k = (r["method"], len(r["pattern"].split(",")))
                p = pooled.setdefault(k, [0, 0.0, 0, 0.0, 0.0, float("nan"), float("nan")])
                p[0] += r["samples"]
                p[1] += r["velocity_rmse"] ** 2 * r["samples"]
                n = r.get("full_nees_samples") or 0
                if n:
                    p[2] += n
                    p[3] += r["full_nees"] * n
                    p[4] += r["full_inside95"] * n
                    if "full_nees_max" in r:
                        p[5] = max(r["full_nees_max"], p[5]) if p[5] == p[5] else r["full_nees_max"]
                        p[6] = min(r["min_sigma_mps"], p[6]) if p[6] == p[6] else r["min_sigma_mps"]
            for missing in (1, 2, 3):
                hold = pooled.get(("hold", missing))
                hold_rmse = math.sqrt(hold[1] / hold[0]) if hold else float("nan")
                for m in METHODS:
                    p = pooled.get((m, missing))
                    if not p:
                        continue
                    rmse = math.sqrt(p[1] / p[0])
                    nees = f"{p[3] / p[2]:.2f}" if p[2] else "–"
                    inside = f"{100 * p[4] / p[2]:.1f} %" if p[2] else "–"
                    big = f"{p[5]:.1f}" if p[5] == p[5] else "–"
                    small = f"{p[6]:.4f}" if p[6] == p[6] else "–"
                    print(f"| `{mask}` | {m} | {missing} | {p[0]} | {rmse:.4f} | {rmse / hold_rmse:.3f} | {nees} | {inside} | {big} | {small} |")


if __name__ == "__main__":
    main()
