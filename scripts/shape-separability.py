#!/usr/bin/env python3
"""Whether the drone's shape, with its apparent size taken out, tells the
airframe size classes apart (the measurement behind the model's shape head).

    cargo run --release -p uavcast-estimator --example shape_crops -- TRAIN_SIM_DIR... > train.csv
    cargo run --release -p uavcast-estimator --example shape_crops -- TEST_SIM_DIR... > test.csv
    scripts/shape-separability.py train.csv test.csv

Needs numpy and scikit-learn (`pip install numpy scikit-learn`; not a test
dependency). The crops are ground-truth placed (this measures the pixels,
not the detector) and cut, resampled and normalised by the model's own
`shape_crop` (16 × 16, a window 3 × the true apparent size about the true
pixel, minus its border median, over std + 2). Classes: m300 (large) against the
rest; by day and at night apart. Training weights balance the classes
within each apparent-size bin (a bin without both gets weight 0), as
`uavcast train` does. Printed per model: accuracy on the test crops, the
mean P(large) of each class per true-size bin, and per test log.
"""
import sys

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.neural_network import MLPClassifier

BINS = [0, 6, 9, 14, 20, 1e9]


def load(path):
    meta, rows = [], []
    for line in open(path):
        f = line.rstrip().split(",")
        meta.append((f[0], f[1], int(f[2]), float(f[3]), float(f[4])))
        rows.append([float(v) for v in f[5:]])
    return meta, np.array(rows)


def balanced_weights(size, large):
    w = np.ones(len(size))
    for a, b in zip(BINS, BINS[1:]):
        k = (size >= a) & (size < b)
        if (large[k]).sum() == 0 or (~large[k]).sum() == 0:
            w[k] = 0
            continue
        for c in (False, True):
            w[k & (large == c)] = 1.0 / (k & (large == c)).sum()
    return w / w.mean()


def main(train_csv, test_csv):
    mt, xt = load(train_csv)
    me, xe = load(test_csv)
    for night in (0, 1):
        it = [i for i, m in enumerate(mt) if m[2] == night]
        ie = [i for i, m in enumerate(me) if m[2] == night]
        if not it or not ie:
            continue
        yt = np.array([mt[i][1] == "m300" for i in it])
        ye = np.array([me[i][1] == "m300" for i in ie])
        st = np.array([mt[i][3] for i in it])
        se = np.array([me[i][3] for i in ie])
        print(f"== {'night' if night else 'day'}: train {len(it)} crops (m300 {yt.mean():.2f}), test {len(ie)} (m300 {ye.mean():.2f})")
        w = balanced_weights(st, yt)
        a, b = xt[it], xe[ie]
        models = {
            "size only": (LogisticRegression(max_iter=2000), np.log(st)[:, None], np.log(se)[:, None]),
            "shape, logistic": (LogisticRegression(max_iter=3000, C=0.05), a, b),
            "shape, MLP 64": (MLPClassifier(hidden_layer_sizes=(64,), alpha=1e-2, max_iter=300, random_state=0), a, b),
        }
        for name, (model, ft, fe) in models.items():
            if isinstance(model, MLPClassifier):
                # No sample weights in the MLP: resample by weight instead.
                idx = np.random.default_rng(0).choice(len(ft), size=len(ft), p=w / w.sum())
                model.fit(ft[idx], yt[idx])
            else:
                model.fit(ft, yt, sample_weight=w)
            p = model.predict_proba(fe)[:, 1]
            line = f"  {name:16s} accuracy {((p > 0.5) == ye).mean():.3f} |"
            for lo, hi in zip(BINS, BINS[1:]):
                k = (se >= lo) & (se < hi)
                if k.sum() == 0:
                    continue
                pl = p[k & ye].mean() if (k & ye).sum() else float("nan")
                ps = p[k & ~ye].mean() if (k & ~ye).sum() else float("nan")
                top = "inf" if hi > 1e8 else hi
                line += f" {lo}-{top} px: P(large | m300) {pl:.2f}, P(large | small) {ps:.2f} (n {(k & ye).sum()}/{(k & ~ye).sum()}) |"
            print(line)
            logs = sorted(set(me[i][0] for i in ie))
            per_log = " ".join(f"{l.rstrip('/').split('/')[-1]}:{p[[me[i][0] == l for i in ie]].mean():.2f}" for l in logs)
            print(f"    mean P(large) per test log: {per_log}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
