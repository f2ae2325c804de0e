#!/usr/bin/env python3
"""Within-1σ of `uavcast eval` forecasts, split by whether the frame has a
pseudo-label (the σ calibration in training only sees labelled frames).

    scripts/sigma-split.py EST_DIR LABELS_DIR SIM_DIR [SIM_DIR ...]

EST_DIR is `uavcast eval --estimates-dir` output (`<i>-<name>.csv`, one per
`--log` in order); LABELS_DIR holds `uavcast label` output named after each
SIM_DIR's last component (`<name>.csv`); SIM_DIR the `uavcast sim --out`
directories in `--log` order (their truth.json). Frames: the drone in the
image within 50 m and detected. Prints, for labelled and unlabelled frames,
the frame count, E0s and the fraction of forecast errors within σ per
horizon (truth interpolated at t + h); then the same fraction split by
whether a pseudo-label lies within 21 ms of t + h (the pairs the σ
calibration in training is fitted on: `TrainOptions::future_tolerance_s`),
with the RMSE of each part.
"""
import bisect
import csv
import glob
import json
import math
import os
import sys


def main() -> None:
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    est_dir, label_dir, sims = sys.argv[1], sys.argv[2], sys.argv[3:]
    horizons = [1, 2, 3, 4, 5]
    kinds = ("labelled", "unlabelled")
    within = {k: [[0, 0] for _ in horizons] for k in kinds}
    e0 = {k: [0.0, 0] for k in kinds}
    # Split by the future: [within, count, squared error sum] per horizon.
    future = {k: [[0, 0, 0.0] for _ in horizons] for k in kinds}
    tolerance_ns = 21_000_000
    for idx, sim in enumerate(sims):
        frames = json.load(open(os.path.join(sim, "truth.json")))["frames"]
        stamps = [f["timestamp_ns"] for f in frames]
        by_stamp = {f["timestamp_ns"]: f for f in frames}
        name = os.path.basename(os.path.normpath(sim))
        labels = {int(r["timestamp_ns"]) for r in csv.DictReader(open(os.path.join(label_dir, f"{name}.csv")))}
        label_stamps = sorted(labels)

        def labelled_near(t):
            i = bisect.bisect_left(label_stamps, t - tolerance_ns)
            return i < len(label_stamps) and label_stamps[i] <= t + tolerance_ns

        def truth_at(t):
            i = bisect.bisect_left(stamps, t)
            if i <= 0 or i >= len(stamps):
                return None
            f0, f1 = frames[i - 1], frames[i]
            w = (t - f0["timestamp_ns"]) / (f1["timestamp_ns"] - f0["timestamp_ns"])
            return [p0 + w * (p1 - p0) for p0, p1 in zip(f0["position_m"], f1["position_m"])]

        files = sorted(glob.glob(os.path.join(est_dir, f"{idx}-*.csv")))
        if not files:
            sys.exit(f"no {est_dir}/{idx}-*.csv for {sim}")
        for r in csv.DictReader(open(files[0])):
            t = int(r["timestamp_ns"])
            f = by_stamp.get(t)
            if f is None or not f["in_image"] or f["range_m"] > 50 or r["detected"] != "1" or not r["x"]:
                continue
            kind = "labelled" if t in labels else "unlabelled"
            d = math.dist([float(r[c]) for c in "xyz"], f["position_m"])
            e0[kind][0] += d * d
            e0[kind][1] += 1
            for k, h in enumerate(horizons):
                q = truth_at(t + int(h * 1e9))
                if not r[f"x{h}"] or q is None:
                    continue
                err = math.dist([float(r[f"{c}{h}"]) for c in "xyz"], q)
                within[kind][k][1] += 1
                within[kind][k][0] += err <= float(r[f"s{h}"])
                part = future["labelled" if labelled_near(t + int(h * 1e9)) else "unlabelled"][k]
                part[0] += err <= float(r[f"s{h}"])
                part[1] += 1
                part[2] += err * err
    for kind in kinds:
        n = e0[kind][1]
        rmse = math.sqrt(e0[kind][0] / max(n, 1))
        shares = " / ".join(f"{w / max(m, 1):.2f}" for w, m in within[kind])
        print(f"{kind:10s} frames {n:5d}  E0s {rmse:.2f} m  within 1σ (1…5 s) {shares}")
    print("by the future, t + h (1…5 s):")
    for kind in kinds:
        counts = " / ".join(f"{m}" for _, m, _ in future[kind])
        shares = " / ".join(f"{w / max(m, 1):.2f}" for w, m, _ in future[kind])
        rmse = " / ".join(f"{math.sqrt(e / max(m, 1)):.1f}" for _, m, e in future[kind])
        print(f"{kind:10s} pairs {counts}  within 1σ {shares}  RMSE {rmse} m")


if __name__ == "__main__":
    main()
