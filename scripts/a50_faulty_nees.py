#!/usr/bin/env python3
"""How honest is the published covariance at the faulty-beam pings of the A50 recordings?

Usage: python3 scripts/a50_faulty_nees.py [BINARY] [DATA_DIR]
  BINARY    default target/release/dvl_gapfill
  DATA_DIR  default ../shared/data/waterlinked_a50

The pings of `../shared/tools/a50_faulty_beams.py` (four valid beams whose least-squares residual is
above 0.02 m/s, both neighbours four-beam and below it), the same truth proxy (the mean of the two
neighbours' four-beam solutions). For each recording replayed with the A50 preset (no mask) it
prints, at those pings, the mean |v - truth|, the full-state NEES of the published twist against
the proxy (the proxy's own covariance, the mean of the neighbours' published ones over 2, added),
its mean, median and largest value, and the share inside the 95 % ellipsoid (7.815, 3 dof);
the same for clean four-beam pings with clean neighbours, as the reference. No DDS is started.
Needs `pip install rosbags numpy`.
"""
import math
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
FAULTY_RESIDUAL_MPS = 0.02
CHI2_3_95 = 7.815


def geometry():
    """The preset's beam rows (tilt 22.5 deg, azimuths and signs as in the file)."""
    text = PRESET.read_text()

    def num(key):
        import re
        return [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?", re.search(key + r":\s*(\[[^\]]*\]|\S+)", text).group(1))]
    tilt, az = math.radians(num("tilt_deg")[0]), np.radians(num("azimuths_deg"))
    signs = np.array(num("signs")) if "signs:" in text else np.ones(4)
    return signs[:, None] * np.stack([np.cos(az) * np.sin(tilt), np.sin(az) * np.sin(tilt), np.full(4, math.cos(tilt))], 1)


def stamp(h):
    return round(h.stamp.sec + h.stamp.nanosec * 1e-9, 4)


def read(path, store):
    """Input pings [(stamp, beams or None)] and published twists {stamp: (v, 3x3 cov)}."""
    pings, twists = [], {}
    with AnyReader([Path(path)], default_typestore=store) as rd:
        for c, _, raw in rd.messages():
            m = rd.deserialize(raw, c.msgtype)
            if c.msgtype == "dvl_msgs/msg/DVL":
                full = len(m.beams) == 4 and all(b.valid for b in m.beams)
                beams = np.array([b.velocity for b in sorted(m.beams, key=lambda b: b.id)]) if full else None
                pings.append((stamp(m.header), beams))
            elif c.msgtype.endswith("TwistWithCovarianceStamped"):
                v = m.twist.twist.linear
                cov = np.array(m.twist.covariance).reshape(6, 6)[:3, :3]
                twists[stamp(m.header)] = (np.array([v.x, v.y, v.z]), cov)
    return pings, twists


def scores(A, pings, twists):
    """(errors, NEES) at faulty pings and at clean pings, each with clean four-beam neighbours."""
    def ls(b):
        v = np.linalg.lstsq(A, b, rcond=None)[0]
        return v, float(np.linalg.norm(b - A @ v))
    out = {"faulty": ([], []), "clean": ([], [])}
    for i in range(1, len(pings) - 1):
        t, b = pings[i]
        nb = [pings[i - 1], pings[i + 1]]
        if b is None or any(x[1] is None for x in nb) or t not in twists:
            continue
        if any(ls(x[1])[1] > FAULTY_RESIDUAL_MPS for x in nb) or any(x[0] not in twists for x in nb):
            continue
        kind = "faulty" if ls(b)[1] > FAULTY_RESIDUAL_MPS else "clean"
        truth = (ls(nb[0][1])[0] + ls(nb[1][1])[0]) / 2
        truth_cov = (twists[nb[0][0]][1] + twists[nb[1][0]][1]) / 4
        v, cov = twists[t]
        dv = v - truth
        out[kind][0].append(float(np.linalg.norm(dv)))
        out[kind][1].append(float(dv @ np.linalg.solve(cov + truth_cov, dv)))
    return out


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else str(REPO / "target/release/dvl_gapfill")
    data = Path(sys.argv[2] if len(sys.argv) > 2 else REPO.parent / "shared/data/waterlinked_a50")
    store, A = make_store(REPO), geometry()
    print("| recording | pings | n | mean error (m/s) | NEES mean | NEES median | largest | inside 95 % |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for rec in RECS:
            out = Path(tmp) / f"{rec}.mcap"
            subprocess.run([binary, "replay", str(data / rec), "-o", str(out), "--config", str(PRESET), "--quiet"],
                           check=True, capture_output=True)
            pings, _ = read(data / rec, store)
            _, twists = read(out, store)
            for kind, (err, nees) in scores(A, pings, twists).items():
                if not nees:
                    continue
                inside = 100 * sum(x <= CHI2_3_95 for x in nees) / len(nees)
                print(f"| {rec} | {kind} | {len(nees)} | {np.mean(err):.4f} | {np.mean(nees):.1f} | {np.median(nees):.2f} | "
                      f"{max(nees):.1f} | {inside:.1f} % |")


if __name__ == "__main__":
    main()
