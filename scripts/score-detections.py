#!/usr/bin/env python3
"""Correct-detection rate of `uavcast eval` estimates on simulated logs.

`uavcast eval` scores 3-D positions against the log's ground-truth topic and
counts a frame as detected when *any* query was accepted. Whether that
detection lies on the drone needs the drone's true pixel, which only the
simulator's `truth.json` has. This script pairs the two:

    scripts/score-detections.py EST_DIR SIM_DIR [SIM_DIR ...]

EST_DIR is `uavcast eval --estimates-dir` output (`<i>-<name>.csv`, one per
`--log` in order); SIM_DIR the `uavcast sim --out` directories in the same
order. Eligible frames: the drone visible and within 50 m (as `eval`).
Prints, per log and overall: eligible frames, frames with a detection,
detections within 10 px of the true pixel, and the median pixel error.
"""
import csv
import glob
import json
import math
import os
import sys


def main() -> None:
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    est_dir, sims = sys.argv[1], sys.argv[2:]
    total = dict(eligible=0, detected=0, near=0)
    for i, sim in enumerate(sims):
        files = sorted(glob.glob(os.path.join(est_dir, f"{i}-*.csv")))
        if not files:
            sys.exit(f"no {est_dir}/{i}-*.csv for {sim}")
        truth = json.load(open(os.path.join(sim, "truth.json")))
        frames = {f["timestamp_ns"]: f for f in truth["frames"]}
        eligible = detected = near = 0
        errors = []
        for row in csv.DictReader(open(files[0])):
            f = frames.get(int(row["timestamp_ns"]))
            if not f or not f.get("visible") or f["range_m"] > 50:
                continue
            eligible += 1
            if row["detected"] != "1":
                continue
            detected += 1
            e = math.hypot(float(row["u"]) - f["pixel"][0], float(row["v"]) - f["pixel"][1])
            errors.append(e)
            near += e <= 10
        errors.sort()
        median = round(errors[len(errors) // 2], 1) if errors else None
        print(f"{os.path.basename(sim.rstrip('/'))}: eligible {eligible}, detected {detected}, "
              f"within 10 px {near} ({100 * near / max(eligible, 1):.1f} %), median px error {median}")
        total["eligible"] += eligible
        total["detected"] += detected
        total["near"] += near
    print(f"all: {total}, correct-detection rate {total['near'] / max(total['eligible'], 1):.3f}")


if __name__ == "__main__":
    main()
