#!/usr/bin/env python3
"""Per-pattern comparison of `dvl_gapfill eval --json` files (standard library only).

For every 2- and 3-missing pattern and the chosen outage length (0 = single
samples): velocity RMSE of the hold and the adaptive hold (from the first file)
and of each file's model, its NEES/dim and share inside the 95 % ellipsoid,
and whether the model beats the hold and the adaptive hold. Prints a markdown table.
Usage: scripts/compare_banks.py OUTAGE_S NAME=eval.json [NAME=eval.json ...]
"""
import json
import sys


def rows(path, outage):
    out = {}
    for r in json.load(open(path)):
        if r["outage_s"] == outage and len(r["pattern"].split(",")) >= 2:
            out[(r["pattern"], r["method"])] = r
    return out


def main():
    outage = float(sys.argv[1])
    banks = [a.split("=", 1) for a in sys.argv[2:]]
    data = [(name, rows(path, outage)) for name, path in banks]
    base = data[0][1]
    pats = sorted({p for p, _ in base}, key=lambda p: (len(p), p))
    head = "| pattern | hold | adaptive hold |"
    line = "|---|---|---|"
    for name, _ in data:
        head += f" {name} | NEES/dim | inside 95 % | beats hold, adaptive |"
        line += "---|---|---|---|"
    print(head)
    print(line)
    wins = {name: 0 for name, _ in data}
    for p in pats:
        hold = base[(p, "hold")]["velocity_rmse"]
        ada = base[(p, "adaptive_hold")]["velocity_rmse"]
        cells = f"| m{p.replace(',', '')} | {hold:.4f} | {ada:.4f} |"
        for name, d in data:
            m = d[(p, "model")]
            dim = max(m["open_dim"], 1)
            nees = m["nees"] / dim if m["nees"] is not None else float("nan")
            win = m["velocity_rmse"] < hold and m["velocity_rmse"] < ada
            wins[name] += win
            yn = lambda b: "yes" if b else "no"
            beats = f"{yn(m['velocity_rmse'] < hold)}, {yn(m['velocity_rmse'] < ada)}"
            cells += f" {m['velocity_rmse']:.4f} | {nees:.2f} | {100 * (m.get('inside95') or 0):.1f} % | {beats} |"
        print(cells)
    print()
    print(", ".join(f"{name}: beats both holds on {w}/{len(pats)} patterns" for name, w in wins.items()))


if __name__ == "__main__":
    main()
