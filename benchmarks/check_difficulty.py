"""How hard is the simulated data? Quick leave-one-floor-out baselines on the known classes.

Run: /work/venv/bin/python benchmarks/check_difficulty.py [--floors 4] [--seed 0]
Prints cell-state fractions, counts per class and floor, and the mean per-class recall of
(a) an RBF SVM on simple geometric features of the 360-degree virtual scan and
(b) a logistic regression on one-hot polar cells.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import confusion_matrix, recall_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from spnkit_dgsm.data import KNOWN_CLASSES, simulate


def scan_features(scan: np.ndarray, cap: float) -> np.ndarray:
    """Rotation-invariant geometric features of 360-degree scans (Mozos-style, simplified)."""
    s = np.minimum(scan, cap)
    ang = np.deg2rad(-180 + np.arange(s.shape[1]))
    xs, ys = s * np.cos(ang), s * np.sin(ang)
    area = 0.5 * np.abs(np.sum(xs * np.roll(ys, -1, 1) - np.roll(xs, -1, 1) * ys, axis=1))
    perim = np.sum(np.hypot(np.diff(xs, axis=1, append=xs[:, :1]),
                            np.diff(ys, axis=1, append=ys[:, :1])), axis=1)
    d = np.abs(np.diff(s, axis=1, append=s[:, :1]))
    srt = np.sort(s, axis=1)[:, ::10]
    cov = np.stack([np.mean(xs * xs, 1) - np.mean(xs, 1) ** 2, np.mean(ys * ys, 1) - np.mean(ys, 1) ** 2,
                    np.mean(xs * ys, 1) - np.mean(xs, 1) * np.mean(ys, 1)], 1)
    tr = cov[:, 0] + cov[:, 1]
    det = cov[:, 0] * cov[:, 1] - cov[:, 2] ** 2
    disc = np.sqrt(np.maximum(tr ** 2 / 4 - det, 0))
    ecc = (tr / 2 - disc) / np.maximum(tr / 2 + disc, 1e-9)
    return np.column_stack([s.mean(1), s.std(1), area, perim, perim ** 2 / np.maximum(area, 1e-6),
                            d.mean(1), d.std(1), (d > 0.5).sum(1), (s >= cap - 1e-3).mean(1),
                            ecc, tr, srt])


def lofo(X, y, floor, make):
    rates = []
    cm = np.zeros((4, 4))
    for f in np.unique(floor):
        tr, te = floor != f, floor == f
        clf = make().fit(X[tr], y[tr])
        p = clf.predict(X[te])
        rates.append(recall_score(y[te], p, average="macro"))
        cm += confusion_matrix(y[te], p, labels=range(4), normalize="true")
    return np.mean(rates), np.std(rates), cm / len(np.unique(floor))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--floors", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    t = time.perf_counter()
    ds = simulate(floors=a.floors, seed=a.seed)
    print(f"simulate: {time.perf_counter() - t:.1f} s, {len(ds)} places")
    print("cell fractions unknown/empty/occupied:",
          [round(float((ds.polar == k).mean()), 3) for k in range(3)])
    labels = sorted(set(ds.label.tolist()))
    print("counts per floor:", {lab: [int(((ds.label == lab) & (ds.floor == f)).sum())
                                      for f in range(a.floors)] for lab in labels})
    k = ds.subset(ds.known_mask())
    y = k.class_index()
    cap = float(ds.metadata["scan_max_range"])
    X = scan_features(k.scan, cap)
    m, s, cm = lofo(X, y, k.floor, lambda: make_pipeline(StandardScaler(), SVC(C=10, gamma="scale")))
    print(f"RBF SVM on scan features: {100 * m:.1f} +- {100 * s:.1f} %")
    print("confusion (rows true", KNOWN_CLASSES, "):\n", np.round(cm, 2))
    P = np.eye(3, dtype=np.float32)[k.polar.reshape(len(k), -1)].reshape(len(k), -1)
    m, s, _ = lofo(P, y, k.floor, lambda: LogisticRegression(C=0.05, max_iter=300))
    print(f"logistic regression on one-hot polar cells: {100 * m:.1f} +- {100 * s:.1f} %")


if __name__ == "__main__":
    main()
