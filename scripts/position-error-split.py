#!/usr/bin/env python3
"""Splits `uavcast eval` position errors into range and direction parts.

    scripts/position-error-split.py EST_DIR SIM_DIR [SIM_DIR ...]

EST_DIR is `uavcast eval --estimates-dir` output (`<i>-<name>.csv`, one per
`--log` in order); SIM_DIR the `uavcast sim --out` directories in the same
order (their truth.json; the estimator never reads it). Frames: the drone
visible within 50 m and detected within 10 px of its true pixel (the
detections that are on the drone). Per log: RMSE of the 3-D error, of the
range error (distance from the camera centre) and of the lateral error
(angle between estimated and true directions × true range), the median
angle, the median |range error| / range; then the median ratio estimated /
true range by the drone's true apparent size, and the lag-1 / lag-15
autocorrelation of log(range ratio) (near 1: the range error is a slowly
varying bias, which no filter averages out).
"""
import csv
import glob
import json
import math
import os
import sys

import numpy as np


def main() -> None:
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    est_dir, sims = sys.argv[1], sys.argv[2:]
    for i, sim in enumerate(sims):
        files = sorted(glob.glob(os.path.join(est_dir, f"{i}-*.csv")))
        if not files:
            sys.exit(f"no {est_dir}/{i}-*.csv for {sim}")
        truth = json.load(open(os.path.join(sim, "truth.json")))
        origin = np.array(truth["camera"]["rig_from_camera"])[:3, 3]
        frames = {f["timestamp_ns"]: f for f in truth["frames"]}
        rows = []
        for row in csv.DictReader(open(files[0])):
            f = frames.get(int(row["timestamp_ns"]))
            if not f or not f["visible"] or f["range_m"] > 50 or row["detected"] != "1":
                continue
            if math.hypot(float(row["u"]) - f["pixel"][0], float(row["v"]) - f["pixel"][1]) > 10:
                continue
            est = np.array([float(row[k]) for k in "xyz"]) - origin
            true = np.array(f["position_m"]) - origin
            cos = est.dot(true) / np.linalg.norm(est) / np.linalg.norm(true)
            rows.append((np.linalg.norm(est - true), np.linalg.norm(est), np.linalg.norm(true),
                         math.acos(min(1.0, cos)), f["size_px"]))
        name = os.path.basename(sim.rstrip("/"))
        if not rows:
            print(f"{name}: no detections on the drone")
            continue
        a = np.array(rows)
        total, r_est, r_true, angle, size = a.T
        rms = lambda x: math.sqrt((x ** 2).mean())
        ratio = r_est / r_true
        print(f"{name}: {len(a)} frames; RMSE 3-D {rms(total):.2f} m = range {rms(r_est - r_true):.2f} m "
              f"(mean {np.mean(r_est - r_true):+.2f}) and lateral {rms(angle * r_true):.2f} m; "
              f"angle median {math.degrees(np.median(angle)):.2f}° p90 {math.degrees(np.percentile(angle, 90)):.2f}°; "
              f"|range error| / range median {np.median(np.abs(ratio - 1)):.3f}")
        for lo, hi in [(0, 4), (4, 6), (6, 9), (9, 14), (14, 1e9)]:
            m = (size >= lo) & (size < hi)
            if m.sum() > 5:
                print(f"   true size {lo:g}-{hi:g} px: {m.sum()} frames, estimated/true range median {np.median(ratio[m]):.3f} "
                      f"at {np.median(r_true[m]):.1f} m")
        d = np.log(ratio) - np.log(ratio).mean()
        if len(d) > 20:
            print(f"   log(range ratio) autocorrelation lag 1 {np.corrcoef(d[:-1], d[1:])[0, 1]:.2f}, "
                  f"lag 15 {np.corrcoef(d[:-15], d[15:])[0, 1]:.2f}")


if __name__ == "__main__":
    main()
