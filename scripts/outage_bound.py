#!/usr/bin/env python3
"""How far can any linear predictor get in a sustained outage? (issue #2, item 4)

For each 2- and 3-missing pattern, outages of L samples are cut from the test
split (6 clean samples before each, as in `dvl_gapfill eval`). During an outage
the measured beams pin the velocity in their span; only the components in the
open directions N (null space of the measured rows) are unknown. The physics
hold keeps them at their last measured value. Here a ridge regression predicts
the open components' change since the outage began, separately for every
outage age j, from: the measured components now and one step ago (relative to
the outage start), the whole measured trajectory inside the outage so far, and
the open and measured components over the 6 samples before it.

Two fits are reported:
  honest  - fitted on the clean training rows (train rows 10,984+, not in test)
  oracle  - fitted on the test outages themselves (an optimistic bound for
            linear predictors: it sees the answers it is scored on)

Velocity RMSE is pooled over x/y/z (the measured directions are exact, so the
pooled error is |open error| / sqrt(3)). Needs numpy.
Usage: scripts/outage_bound.py [data_dir] [L ...]   (default ../shared/data/missbeamnet, 1 5 10)
"""
import sys
import numpy as np

data = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/missbeamnet"
lengths = [int(x) for x in sys.argv[2:]] or [1, 5, 10]
tr = np.genfromtxt(f"{data}/train_data.csv", delimiter=",", skip_header=1)
te = np.genfromtxt(f"{data}/test_data.csv", delimiter=",", skip_header=1)
train_v = tr[10984:, 6:9]  # rows 0..10983 of train are the test rows
test_v = te[:, 9:12]
tilt, az = np.radians(30), np.radians(45 + 90 * np.arange(4))
A = np.stack([np.cos(az) * np.sin(tilt), np.sin(az) * np.sin(tilt), np.full(4, np.cos(tilt))], 1)
W = 6


def bases(missing):
    meas = [i for i in range(4) if i not in missing]
    _, _, vt = np.linalg.svd(A[meas])
    r = len(meas)
    return vt[:r].T, vt[r:].T  # measured span, open directions


def build(V, M, N, L, step):
    m, u = V @ M, V @ N
    X, Y, J = [], [], []
    for k0 in range(W, len(V) - L, step):
        for j in range(L):
            k = k0 + j
            traj = np.zeros((L, m.shape[1]))
            traj[: j + 1] = m[k0 : k + 1] - m[k0 - 1]
            X.append(np.concatenate([m[k] - m[k0 - 1], m[k] - m[k - 1], (u[k0 - 1] - u[k0 - W : k0 - 1]).ravel(),
                                     (m[k0 - 1] - m[k0 - W : k0 - 1]).ravel(), traj.ravel(), [1.0]]))
            Y.append(u[k] - u[k0 - 1])
            J.append(j)
    return np.array(X), np.array(Y), np.array(J)


def fit_predict(Xf, Yf, Jf, Xs, Js, L):
    P = np.zeros((len(Xs), Yf.shape[1]))
    for j in range(L):
        a, b = Jf == j, Js == j
        G = Xf[a].T @ Xf[a] + 1e-3 * len(Xf[a]) * np.eye(Xf.shape[1])
        P[b] = Xs[b] @ np.linalg.solve(G, Xf[a].T @ Yf[a])
    return P


pooled = lambda e: float(np.sqrt((e ** 2).sum(1).mean() / 3))
patterns = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
print("| outage (s) | missing | hold | linear, honest (fit on train) | linear, oracle (fit on test) |")
print("|---|---|---|---|---|")
for L in lengths:
    rows = {2: [], 3: []}
    for miss in patterns:
        M, N = bases(miss)
        Xt, Yt, Jt = build(train_v, M, N, L, 3)
        Xs, Ys, Js = build(test_v, M, N, L, L + W)
        honest = pooled(fit_predict(Xt, Yt, Jt, Xs, Js, L) - Ys)
        oracle = pooled(fit_predict(Xs, Ys, Js, Xs, Js, L) - Ys)
        rows[len(miss)].append((pooled(Ys), honest, oracle))
        name = ",".join(str(i + 1) for i in miss)
        print(f"| {L} | {name} | {pooled(Ys):.4f} | {honest:.4f} | {oracle:.4f} |")
    for n, r in rows.items():
        h, o, c = np.mean(r, 0)
        print(f"| **{L}** | **mean, {n} missing** | **{h:.4f}** | **{o:.4f}** | **{c:.4f}** |")
