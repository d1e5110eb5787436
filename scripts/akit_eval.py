#!/usr/bin/env python3
"""Issue #40's acceptance measurement on the A-KIT trajectories: the open-direction error of
each fill method per missing-beam pattern, without and with the depth-rate row.

Usage: python3 scripts/akit_eval.py [TRAJECTORY_DIR ...] [--bin BIN] [--preset YAML]
           [-p NAME:=VALUE ...] [--methods model,hold,state_space] [--patterns m12,...]
           [--mask TEMPLATE] [--jobs 1|2] [--json OUT.json] [--apply-offset]

TRAJECTORY_DIR default: ../shared/data/akit/trajectory1 .. trajectory9 (relative to the
repository: /work/shared/data/akit here). Each folder is converted by scripts/akit_to_bag.py
into a bag in a temporary directory (removed at the end; nothing is written into the
repository), then for every pattern, method and depth-row setting it runs

    BIN replay BAG -o OUT.mcap --mask MASK --seed 1 --json OUT.json --quiet --config PRESET
        --model-dir MODEL_DIR --ros-args [-p NAME:=VALUE ...] -p engine.method:=METHOD
        -p depth.rate_row:=false|true

MASK is TEMPLATE with `{p}` replaced by the pattern; the default
`outage:1s:every=2s:pattern={p}:start=1s` hides the pattern's beams on every other ping (single
fills, the previous ping measured: the per-sample protocol of the issue's table); a sustained
protocol is e.g. `outage:10s:every=60s:pattern={p}:start=5s`. The two columns differ only in
`depth.rate_row`: pass the depth and attitude inputs with `--preset
config/presets/snapir_ins.yaml` (once the attitude.* parameters exist) or with `-p` pairs. With
the default preset (teledyne_workhorse, no attitude) the row cannot be used, so both columns
are the same: that is the check that the switch alone changes nothing.
MODEL_DIR (--model-dir, default the repository's models/, the shipped Workhorse bank) may hold
`{traj}` for a per-trajectory bank (leave one trajectory out: a bank trained without it).

Scores, computed here from the output MCAP (not only from replay's rows): on every scored ping
(the pattern's beams hidden, a twist published) the error e = v_twist − v_dvl against the
trajectory's dvl.csv velocity (= the ping's four-beam solution, the beams being synthesized),
projected onto the open directions N (the orthonormal null space of the measured beams' rows
of A, dimension 1 for two missing beams, 2 for three): e_o = Nᵀe, P_o = NᵀC N with C the
twist's linear covariance. Open-direction RMSE = sqrt(Σ|e_o|² / pings), the RMS length of e_o as
the noisy-DVL bench (docs/evaluation.md) defines it, pooled over every scored ping of every
trajectory (RMS over pings, not the mean of per-trajectory RMS), m/s; NEES/dim = Σ e_oᵀP_o⁻¹e_o /
Σ dim (1 = consistent, below 1 too cautious). The measured-direction error
|e − N e_o| is reported too (0 when the fill honours the measured beams). replay's own row
(`velocity_rmse`, `full_nees`, reference: the four-beam solution) is pooled alongside
(`row_velocity_rmse`, `row_full_nees`: its 3-dimensional NEES with the reference's noise, which on
synthesized beams (no four-beam residual, so no reference noise) is about the open-direction NEES,
not 3× it: read NEES/dim from `nees_per_dim`).

Time offset: the INS rows of this data set are late on the DVL's (its README: by about one row).
The script fits, per trajectory, the offset τ (rows, −3..3 in steps of 0.05) minimising the RMS
of the body-frame forward and vertical components of R(k+τ)ᵀ·v_ned(k+τ) − v_dvl(k), the INS
attitude and NED velocity linearly interpolated between rows (the lateral component is left out:
the 1.8 m lever arm times the yaw rate dominates it), and reports offset_s = τ × the median
period (INS stamp minus the DVL stamp of the same instant; + = INS late) with the best whole-row
shift beside it (`--offset-by calibrate`: the offset `dvl_gapfill calibrate` fits on the other
trajectories' bags instead, the depth rate as the node pairs it). `--apply-offset` passes, per trajectory, the offset fitted on the OTHER given
trajectories (their RMS curves pooled: leave one out; its own with one trajectory) as `-p
depth.time_offset_s:=X -p attitude.time_offset_s:=X` (parameters of issue #40's core part:
refused until they exist).

Prints a markdown table (pattern × method: RMSE without / with the row, change %, NEES/dim
with) and, with --json, writes every figure (per trajectory, pattern, method and setting, and
pooled). Exit 0 ok, 1 a replay failed, 2 a usage error (missing binary, folder or file).
"""

import argparse
import concurrent.futures
import json
import math
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PATTERNS = ["m12", "m34", "m14", "m23", "m13", "m24", "m123", "m124", "m134", "m234"]
DEFAULT_MASK = "outage:1s:every=2s:pattern={p}:start=1s"


class UsageError(Exception):
    """A problem with the command line or the inputs (exit 2)."""


def load_converter():
    """scripts/akit_to_bag.py as a module (the same code the command line runs)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    try:
        import akit_to_bag
    finally:
        sys.path.pop(0)
    return akit_to_bag


def missing_beams(pattern):
    """0-based missing beam indices of a pattern name like m12."""
    return [int(c) - 1 for c in pattern[1:]]


def open_basis(np, a, pattern):
    """Orthonormal basis (3 x dim) of the directions the measured beams of `pattern` leave open."""
    meas = [i for i in range(4) if i not in missing_beams(pattern)]
    _, s, vt = np.linalg.svd(a[meas, :])
    rank = int((s > 1e-9).sum())
    return vt[rank:, :].T


def fit_offset(np, conv, dvl, gt, max_rows=3.0, step=0.05):
    """{τ (rows): RMS (m/s) of the body x and z components of R(k+τ)ᵀ·v_ned(k+τ) − v_dvl(k)}."""
    dvl, gt = np.array(dvl), np.array(gt)
    n = min(len(dvl), len(gt))
    rows = np.arange(len(gt), dtype=float)
    att = gt[:, 7:10].copy()
    att[:, 2] = np.unwrap(att[:, 2])
    out = {}
    for tau in np.arange(-max_rows, max_rows + step / 2, step):
        q = np.arange(n) + tau
        ok = (q >= 0) & (q <= len(gt) - 1)
        if ok.sum() < 10:
            continue
        v_ned = np.stack([np.interp(q[ok], rows, gt[:, 4 + j]) for j in range(3)], 1)
        rpy = np.stack([np.interp(q[ok], rows, att[:, j]) for j in range(3)], 1)
        v_body = np.array([conv.rot_ned_frd(np, *a).T @ v for a, v in zip(rpy, v_ned)])
        e = v_body - dvl[:n][ok, 1:4]
        out[round(float(tau), 4)] = float(np.sqrt(np.mean(e[:, [0, 2]] ** 2)))
    return out


def period_s(np, rows):
    """Median spacing of the Time column."""
    return float(np.median(np.diff([r[0] for r in rows])))


def read_output(np, path):
    """{stamp_ns: (pattern, velocity[3] or None, covariance 3x3 or None)} of an output MCAP."""
    from rosbags.highlevel import AnyReader

    twists, pats = {}, {}
    with AnyReader([Path(path)]) as r:
        conns = [c for c in r.connections if c.topic in ("/dvl/twist", "/dvl/gapfill_status")]
        for c, _, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
            if c.topic == "/dvl/twist":
                lin = m.twist.twist.linear
                cov = np.array(m.twist.covariance, dtype=float).reshape(6, 6)[:3, :3]
                twists[ns] = (np.array([lin.x, lin.y, lin.z]), cov)
            else:
                pats[ns] = m.pattern
    return {ns: (p,) + twists.get(ns, (None, None)) for ns, p in pats.items()}


def score_run(np, a, pattern, out_mcap, truth):
    """Sums over the scored pings of one replay: n, dim sum, Σ|e_o|², Σ NEES, Σ|e_measured|²."""
    basis = open_basis(np, a, pattern)
    acc = {"pings": 0, "dims": 0, "sse_open": 0.0, "nees_sum": 0.0, "nees_pings": 0, "nees_dims": 0, "sse_measured": 0.0, "no_twist": 0}
    for ns, (pat, v, cov) in read_output(np, out_mcap).items():
        if pat != pattern or ns not in truth:
            continue
        if v is None:
            acc["no_twist"] += 1
            continue
        e = v - truth[ns]
        eo = basis.T @ e
        acc["pings"] += 1
        acc["dims"] += basis.shape[1]
        acc["sse_open"] += float(eo @ eo)
        em = e - basis @ eo
        acc["sse_measured"] += float(em @ em)
        po = basis.T @ cov @ basis
        if np.all(np.isfinite(po)) and np.linalg.cond(po) < 1e12:
            acc["nees_sum"] += float(eo @ np.linalg.solve(po, eo))
            acc["nees_pings"] += 1
            acc["nees_dims"] += basis.shape[1]
    return acc


def row_of(doc, method, pattern):
    """replay --json's score row of `method` on `pattern` (pattern "1,2" for m12)."""
    want = ",".join(pattern[1:])
    for r in doc.get("rows", []):
        if r.get("method") == method and r.get("pattern") == want:
            return r
    return None


def run_replay(cmd, log):
    """Runs one replay; returns (ok, stderr)."""
    p = subprocess.run(cmd, capture_output=True, text=True)
    if log:
        print(" ".join(cmd), file=sys.stderr)
    return p.returncode == 0, p.stderr


def pooled(np, accs, rows):
    """Pooled figures of a list of per-run sums and replay rows."""
    pings = sum(x["pings"] for x in accs)
    npings = sum(x["nees_pings"] for x in accs)
    ndims = sum(x["nees_dims"] for x in accs)
    rs = [r for r in rows if r and r.get("samples")]
    rn = sum(r["samples"] for r in rs)
    fn = [(r["full_nees"], r.get("full_nees_samples") or 0) for r in rs if r.get("full_nees") is not None]
    fns = sum(n for _, n in fn)
    return {
        "pings": pings,
        "open_rmse": math.sqrt(sum(x["sse_open"] for x in accs) / pings) if pings else None,
        "measured_rmse": math.sqrt(sum(x["sse_measured"] for x in accs) / (3 * pings)) if pings else None,
        "nees_per_dim": sum(x["nees_sum"] for x in accs) / ndims if npings and ndims else None,
        "no_twist": sum(x["no_twist"] for x in accs),
        "row_samples": rn,
        "row_velocity_rmse": math.sqrt(sum(r["samples"] * r["velocity_rmse"] ** 2 for r in rs) / rn) if rn else None,
        "row_full_nees": sum(m * n for m, n in fn) / fns if fns else None,
    }


def fmt(x, spec):
    return "-" if x is None else format(x, spec)


def table(results, methods, patterns):
    """The markdown table of the pooled results."""
    lines = ["| pattern | method | pings | RMSE without [m/s] | RMSE with [m/s] | change | NEES/dim with | measured-dir RMS with |",
             "|---|---|---|---|---|---|---|---|"]
    for p in patterns:
        for m in methods:
            off, on = results[p][m]["false"], results[p][m]["true"]
            ch = None
            if off["open_rmse"] and on["open_rmse"] is not None:
                ch = 100.0 * (on["open_rmse"] / off["open_rmse"] - 1.0)
            lines.append(f"| {p} | {m} | {on['pings']} | {fmt(off['open_rmse'], '.4f')} | {fmt(on['open_rmse'], '.4f')} | "
                         f"{fmt(ch, '+.1f')} % | {fmt(on['nees_per_dim'], '.2f')} | {fmt(on['measured_rmse'], '.1e')} |")
    return "\n".join(lines)


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("trajectories", nargs="*", type=Path, help="A-KIT trajectory folders (default trajectory1..9 of ../shared/data/akit)")
    ap.add_argument("--bin", type=Path, default=REPO / "target/release/dvl_gapfill", help="dvl_gapfill binary (default target/release/dvl_gapfill)")
    ap.add_argument("--preset", type=Path, default=REPO / "config/presets/teledyne_workhorse.yaml", help="--config of every replay")
    ap.add_argument("-p", dest="params", action="append", default=[], metavar="NAME:=VALUE",
                    help="extra ROS parameter of every replay (both columns), repeatable")
    ap.add_argument("--methods", default="model,hold,state_space", help="engine.method values, comma list")
    ap.add_argument("--patterns", default=",".join(PATTERNS), help="patterns, comma list (default the ten 2- and 3-missing)")
    ap.add_argument("--mask", default=DEFAULT_MASK, help=f"mask template, {{p}} = the pattern (default {DEFAULT_MASK})")
    ap.add_argument("--model-dir", default=str(REPO / "models"), help="--model-dir of every replay (default the repository's models/; '' = none); {traj} = the trajectory folder's "
                         "name, for leave-one-out banks (e.g. banks/loo_{traj})")
    ap.add_argument("--jobs", type=int, default=2, choices=[1, 2], help="replays at once (default 2)")
    ap.add_argument("--apply-offset", action="store_true", help="pass the leave-one-out fitted INS offset as depth/attitude.time_offset_s")
    ap.add_argument("--offset-by", choices=["ins_velocity", "calibrate"], default="ins_velocity",
                    help="how --apply-offset fits it: the INS velocity against the DVL's (this script), or `dvl_gapfill calibrate` "
                         "on the other trajectories' bags (the depth rate against the four-beam solves, as the node pairs them)")
    ap.add_argument("--json", type=Path, help="write every figure here")
    ap.add_argument("--verbose", action="store_true", help="print every replay command line")
    a = ap.parse_args(argv)
    if not a.trajectories:
        a.trajectories = [REPO.parent / "shared/data/akit" / f"trajectory{i}" for i in range(1, 10)]
    return a


def check_inputs(a, methods, patterns):
    if not a.bin.is_file():
        raise UsageError(f"{a.bin}: no such binary (cargo build --release, or --bin PATH)")
    if not a.preset.is_file():
        raise UsageError(f"{a.preset}: no such preset")
    for t in a.trajectories:
        for f in ("dvl.csv", "gt.csv"):
            if not (t / f).is_file():
                raise UsageError(f"{t / f}: no such file (an A-KIT trajectory folder holds dvl.csv and gt.csv)")
    for p in a.params:
        if ":=" not in p:
            raise UsageError(f"-p {p}: expected NAME:=VALUE")
    for p in patterns:
        if p not in PATTERNS:
            raise UsageError(f"--patterns: {p} is not one of {','.join(PATTERNS)}")
    if "{p}" not in a.mask:
        raise UsageError(f"--mask {a.mask}: the template needs {{p}} for the pattern")
    if not methods:
        raise UsageError("--methods: empty")


def main(argv=None) -> int:
    a = parse_args(argv)
    methods = [m for m in a.methods.split(",") if m]
    patterns = [p for p in a.patterns.split(",") if p]
    try:
        check_inputs(a, methods, patterns)
        import numpy as np
        conv = load_converter()
    except UsageError as exc:
        print(f"akit_eval.py: {exc}", file=sys.stderr)
        return 2
    except ImportError as exc:
        print(f"akit_eval.py: {exc}: run `python3 -m pip install rosbags==0.11.9 numpy`", file=sys.stderr)
        return 2
    a_mat = conv.beam_matrix(np)
    tmp = Path(tempfile.mkdtemp(prefix="akit_eval_"))
    try:
        return evaluate(a, np, conv, a_mat, tmp, methods, patterns)
    except conv.UsageError as exc:
        print(f"akit_eval.py: {exc}", file=sys.stderr)
        return 2
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def calibrate_offset(a, bags) -> float:
    """The offset `dvl_gapfill calibrate BAGS --config PRESET` fits (the node's own pairing)."""
    out = subprocess.run([str(a.bin), "calibrate", *map(str, bags), "--config", str(a.preset)], capture_output=True, text=True)
    for line in out.stdout.splitlines():
        if line.strip().startswith("time_offset_s:"):
            return float(line.split(":", 1)[1])
    raise SystemExit(f"akit_eval.py: calibrate found no offset (exit {out.returncode}): {out.stderr.strip()}")


def evaluate(a, np, conv, a_mat, tmp, methods, patterns) -> int:
    trajs = []
    for i, t in enumerate(a.trajectories):
        dvl = conv.read_table(t / "dvl.csv", conv.DVL_COLUMNS)
        gt = conv.read_table(t / "gt.csv", conv.GT_COLUMNS)
        bag = tmp / f"bag{i}"
        conv.convert(t, bag, conv.DEFAULT_EPOCH_S, False)
        truth = {conv.stamp_ns(conv.DEFAULT_EPOCH_S, r[0]): np.array(r[1:4]) for r in dvl}
        curve = fit_offset(np, conv, dvl, gt)
        trajs.append({"dir": str(t), "bag": bag, "truth": truth, "offset_rms": curve, "period_s": period_s(np, dvl)})
    for i, tr in enumerate(trajs):
        curve = tr["offset_rms"]
        own = min(curve, key=curve.get)
        whole = min((k for k in curve if float(k).is_integer()), key=curve.get)
        others = [x for j, x in enumerate(trajs) if j != i] or [tr]
        common = [k for k in curve if all(k in x["offset_rms"] for x in others)]
        loo = min(common, key=lambda k: sum(x["offset_rms"][k] ** 2 for x in others))
        tr["offset_rows"], tr["offset_s"], tr["whole_rows"] = own, own * tr["period_s"], int(whole)
        tr["loo_offset_s"] = loo * float(np.median([x["period_s"] for x in others]))
        if a.offset_by == "calibrate":
            tr["loo_offset_s"] = calibrate_offset(a, [x["bag"] for x in others])
    jobs = []
    for i, tr in enumerate(trajs):
        for p in patterns:
            for m in methods:
                for row in ("false", "true"):
                    stem = tmp / f"t{i}_{p}_{m}_{row}"
                    # the user's pairs first: the method and the column switch win (later wins)
                    params = a.params + [f"engine.method:={m}", f"depth.rate_row:={row}"]
                    if a.apply_offset:
                        params += [f"depth.time_offset_s:={tr['loo_offset_s']:.6f}", f"attitude.time_offset_s:={tr['loo_offset_s']:.6f}"]
                    cmd = [str(a.bin), "replay", str(tr["bag"]), "-o", f"{stem}.mcap", "--mask", a.mask.replace("{p}", p), "--seed", "1",
                           "--json", f"{stem}.json", "--quiet", "--config", str(a.preset), "--model-dir", a.model_dir.replace("{traj}", Path(tr["dir"]).name), "--ros-args"]
                    for q in params:
                        cmd += ["-p", q]
                    jobs.append((i, p, m, row, stem, cmd))
    print(f"akit_eval.py: {len(trajs)} trajectories, {len(jobs)} replays, {a.jobs} at a time", file=sys.stderr)
    failed = 0
    per_run = []
    with concurrent.futures.ThreadPoolExecutor(max_workers=a.jobs) as ex:
        futs = [ex.submit(run_replay, j[5], a.verbose) for j in jobs]
        for (i, p, m, row, stem, cmd), f in zip(jobs, futs):
            ok, err = f.result()
            if not ok:
                failed += 1
                if failed <= 3:
                    print(f"akit_eval.py: replay failed: {' '.join(cmd)}\n{err.strip()}", file=sys.stderr)
                continue
            if "no models/ folder found" in err and m == "model":
                print("akit_eval.py: warning: the binary found no model bank: method model is the hold (--model-dir)", file=sys.stderr)
            acc = score_run(np, a_mat, p, f"{stem}.mcap", trajs[i]["truth"])
            doc = json.loads(Path(f"{stem}.json").read_text())
            per_run.append({"trajectory": trajs[i]["dir"], "pattern": p, "method": m, "rate_row": row, "mask": doc.get("mask"),
                            "sums": acc, "row": row_of(doc, m, p)})
            Path(f"{stem}.mcap").unlink(missing_ok=True)
    if failed:
        print(f"akit_eval.py: {failed} of {len(jobs)} replays failed", file=sys.stderr)
        return 1
    results = {p: {m: {} for m in methods} for p in patterns}
    for p in patterns:
        for m in methods:
            for row in ("false", "true"):
                sel = [r for r in per_run if r["pattern"] == p and r["method"] == m and r["rate_row"] == row]
                results[p][m][row] = pooled(np, [r["sums"] for r in sel], [r["row"] for r in sel])
    offsets = [{"trajectory": t["dir"], "offset_rows": t["offset_rows"], "offset_s": t["offset_s"], "whole_rows": t["whole_rows"],
                "loo_offset_s": t["loo_offset_s"], "rms_xz_mps": {str(k): v for k, v in t["offset_rms"].items()}} for t in trajs]
    print(f"A-KIT, {len(trajs)} trajectories, mask {a.mask}, preset {a.preset.name}"
          f"{', -p ' + ' -p '.join(a.params) if a.params else ''}; open-direction RMSE (RMS length of the open-direction error) pooled over pings, m/s\n")
    print(table(results, methods, patterns))
    print("\nINS offset fit (+ = INS late; rows, s, best whole row, RMS body x/z at the fit): "
          + ", ".join(f"{Path(t['dir']).name} {t['offset_rows']:+.2f} ({t['offset_s']:+.3f} s, {t['whole_rows']:+d}, "
                      f"{t['offset_rms'][t['offset_rows']]:.4f} m/s)" for t in trajs))
    if a.json:
        doc = {"trajectories": [t["dir"] for t in trajs], "bin": str(a.bin), "preset": str(a.preset), "params": a.params,
               "mask_template": a.mask, "model_dir": a.model_dir, "methods": methods, "patterns": patterns, "apply_offset": a.apply_offset,
               "offsets": offsets, "pooled": results, "runs": per_run}
        a.json.write_text(json.dumps(doc, indent=1))
        print(f"akit_eval.py: wrote {a.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
