#!/usr/bin/env python3
"""Reference pixels and Jacobians from OpenCV's cv2.omnidir.projectPoints.

Writes omnidir_reference.json, read by tests/opencv_reference.rs.
Run: pip install opencv-contrib-python-headless numpy; python3 omnidir_reference.py
Random calibrations: xi 0.8-1.6, k1, k2, p1, p2 all non-zero, skew 0; points
in every direction up to 105 deg off the optical axis (a 210 deg field), at
0.5-100 m. The Jacobian is d(pixel)/d(tvec) at rvec = 0, which equals
d(pixel)/d(point).
"""
import json
import sys

import cv2
import numpy as np

rng = np.random.default_rng(20261212)
cases = []
for _ in range(12):
    xi = rng.uniform(0.8, 1.6)
    f = rng.uniform(250, 450) * (1 + xi) / 2
    fu, fv = f, f * rng.uniform(0.98, 1.02)
    pu, pv = rng.uniform(620, 660), rng.uniform(340, 380)
    k1, k2 = rng.uniform(-0.25, -0.01), rng.uniform(0.001, 0.05)
    p1, p2 = rng.uniform(-2e-3, 2e-3), rng.uniform(-2e-3, 2e-3)
    theta = np.deg2rad(rng.uniform(0, 105, 40))
    phi = rng.uniform(0, 2 * np.pi, 40)
    rng_m = rng.uniform(0.5, 100, 40)
    pts = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], 1) * rng_m[:, None]
    K = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
    D = np.array([[k1, k2, p1, p2]])
    img, jac = cv2.omnidir.projectPoints(pts.reshape(1, -1, 3), np.zeros(3), np.zeros(3), K, xi, D)
    img = img.reshape(-1, 2)
    jac = jac.reshape(-1, 2, jac.shape[-1]) if jac.ndim == 2 else jac
    jac = np.asarray(jac).reshape(len(pts), 2, -1)[:, :, 3:6]
    cases.append({
        "xi": xi, "intrinsics": [fu, fv, pu, pv], "distortion": [k1, k2, p1, p2],
        "points": pts.tolist(), "pixels": img.tolist(), "jacobians": jac.tolist(),
    })
json.dump({"opencv": cv2.__version__, "cases": cases}, sys.stdout, separators=(",", ":"))
