#!/usr/bin/env python3
"""Leave-one-recording-out training on the three Water Linked A50 recordings.

For each recording: `dvl_gapfill train --bag` on the other two (time-block
split inside them for validation and calibration) with `--holdout` on it, then
the scores `train` itself measures on the held-out recording: single samples
per pattern (hold, adaptive hold, ridge anchor, model) and masked replay
through the node pipeline (random:0.3 with seeds 1-3, 2 s outages every 8 s), and here
the same 2 s outages from every start second 0-7 for each of the 14 patterns (`many`:
enough outages per missing count for a steady NEES; `scripts/a50_score.py` lists them) and
random:0.3 with seeds 1-20 (`random20`: about 1,000 fills per missing count and fold against
about 150 with seeds 1-3).

    scripts/a50_loro.py [--data ../shared/data/waterlinked_a50] [--bin target/release/dvl_gapfill]
                        [--out /tmp/a50_loro] [-- extra train options]

Prints one table per score kind: per fold and the mean over folds of the
change against the plain hold (negative = better than the hold). Selection
numbers (validation blocks of the training recordings) are printed apart from
the held-out ones.
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from a50_score import MANY_OUTAGE_RUNS, RANDOM20_RUNS, run

RECORDINGS = ["wl_dvl_circle", "wl_dvl_fast_rectangle", "wl_dvl_slow_rectangle"]


def pooled(rows, missing, key):
    se = n = 0.0
    for r in rows:
        if r["missing"] == missing and r[key] == r[key]:  # NaN check
            se += r[key] ** 2 * r["samples"]
            n += r["samples"]
    return (se / n) ** 0.5 if n else float("nan")


def single_rows(items):
    return [dict(c, missing=len(p) - 1) for (*_, p, c) in items]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="../shared/data/waterlinked_a50")
    ap.add_argument("--bin", default="target/release/dvl_gapfill")
    ap.add_argument("--config", default="config/presets/water_linked_a50.yaml")
    ap.add_argument("--out", default="/tmp/a50_loro")
    ap.add_argument("extra", nargs="*")
    a = ap.parse_args()
    data = Path(a.data)
    folds = {}
    for held in RECORDINGS:
        out = Path(a.out) / held
        scores = Path(a.out) / f"{held}.json"
        cmd = [a.bin, "train", "--config", a.config, "--holdout", held, "--out", str(out), "--scores", str(scores)]
        for r in RECORDINGS:
            cmd += ["--bag", str(data / r)]
        cmd += a.extra
        res = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if res.returncode != 0:
            sys.exit(f"{' '.join(cmd)} failed:\n{res.stderr[-2000:]}")
        folds[held] = json.loads(scores.read_text())
        # the 2 s outages from every start second for every pattern, on the held-out recording
        # and random:0.3 with seeds 1-20 (`random20`): about 1,000 fills per missing count, not 150
        runs = MANY_OUTAGE_RUNS + RANDOM20_RUNS
        with tempfile.TemporaryDirectory() as tmp:
            for mask, seed in runs:
                rows = run(held, mask, seed, tmp, a.bin, a.data, str(out))
                kind = "random20" if mask.startswith("random") else "many"
                folds[held]["holdout_replay"] += [dict(r, mask=f"{kind} {mask}", missing=len(r["pattern"].split(",")))
                                                  for r in rows if r["samples"]]
    print(f"extra options: {' '.join(a.extra) or '(defaults)'}; seconds per fold: "
          + ", ".join(f"{f['seconds']:.0f}" for f in folds.values()))

    def table(title, get):
        print(f"\n{title}")
        print("| fold | 2 missing: hold | model | vs hold | ridge vs hold | 3 missing: hold | model | vs hold | ridge vs hold |")
        print("|---|---|---|---|---|---|---|---|---|")
        means = {2: [], 3: []}
        rmeans = {2: [], 3: []}
        for held, f in folds.items():
            cells = []
            for m in (2, 3):
                h, md, rd = get(f, m)
                g = 100 * (md / h - 1)
                rg = 100 * (rd / h - 1) if rd == rd else float("nan")
                means[m].append(g)
                rmeans[m].append(rg)
                cells += [f"{h:.4f}", f"{md:.4f}", f"{g:+.1f} %", f"{rg:+.1f} %" if rg == rg else "–"]
            print(f"| {held} | " + " | ".join(cells) + " |")
        mean = lambda v: sum(v) / len(v)
        fmt = lambda v: f"{mean(v):+.1f} %" if mean(v) == mean(v) else "–"
        print(f"| **mean** | | | {fmt(means[2])} | {fmt(rmeans[2])} | | | {fmt(means[3])} | {fmt(rmeans[3])} |")

    def val(f, m):
        rows = [dict(c, missing=len(p) - 1) for p, c in f["validation"]]
        return pooled(rows, m, "hold"), pooled(rows, m, "model"), pooled(rows, m, "ridge")

    def single(f, m):
        rows = [dict(c, missing=len(p) - 1) for _, p, c in f["holdout_single"]]
        return pooled(rows, m, "hold"), pooled(rows, m, "model"), pooled(rows, m, "ridge")

    def replay(kind):
        def get(f, m):
            rows = [r for r in f["holdout_replay"] if r["mask"].startswith(kind)]
            pick = lambda meth: pooled([dict(r, v=r["velocity_rmse"]) for r in rows if r["method"] == meth], m, "v")
            return pick("hold"), pick("model"), float("nan")
        return get

    table("selection only: validation blocks of the training recordings, single samples", val)
    table("held out: single samples", single)
    table("held out: masked replay random:0.3 (seeds 1-3), default method", replay("random:"))
    table("held out: masked replay random:0.3 (seeds 1-20), default method", replay("random20"))
    table("held out: masked replay outage:2s:every=8s, default method", replay("outage"))
    table("held out: masked replay outage:2s:every=8s from every start second 0-7, each pattern, default method",
          replay("many"))

    print("\nheld out: full-state NEES (dim 3) of the default method against the pings' four-beam solutions, pooled over folds")
    print("| mask | missing | samples | mean NEES | inside 95 % |")
    print("|---|---|---|---|---|")
    for kind in ("random:", "random20", "outage", "many"):
        for m in (1, 2, 3):
            k = nees = inside = 0.0
            for f in folds.values():
                for r in f["holdout_replay"]:
                    if r["mask"].startswith(kind) and r["missing"] == m and r["method"] == "model" and r.get("full_nees") is not None:
                        n = r["full_nees_samples"]
                        k += n
                        nees += r["full_nees"] * n
                        inside += r["full_inside95"] * n
            if k:
                name = {"random:": "random:0.3, seeds 1-3", "random20": "random:0.3, seeds 1-20",
                        "outage": "outage:2s:every=8s", "many": "the same, every start second x pattern"}[kind]
                print(f"| {name} | {m} | {k:.0f} | {nees / k:.2f} | {100 * inside / k:.1f} % |")


if __name__ == "__main__":
    main()
