#!/usr/bin/env python3
"""OpenCV reference figures for the ORB of uavcast-vision.

Usage (from the repository root, in an environment with
`pip install opencv-python-headless numpy`):

    python3 pipeline/vision/tests/reference/opencv_orb_reference.py --make-images
        (re)writes the two committed test images (only needed to change them)
    python3 pipeline/vision/tests/reference/opencv_orb_reference.py
        prints the reference figures and rewrites opencv_orb_reference.json

Images (320x240, 8-bit gray, committed next to this script):
  textured_320x240.png      deterministic synthetic texture: smooth shading,
                            filled shapes, text strokes, mild noise
  textured_rot30_s090.png   the same warped by `AFFINE` (30 deg about the
                            centre, scale 0.9, bilinear, black outside)

The JSON also holds `cv2.FastFeatureDetector_create(20, True)` corners of
the base image as rows [x, y, score]. It holds OpenCV's ORB keypoints as rows [x, y, size, angle, response,
octave, descriptor] (floats exact as float32, descriptor as 64 hex digits in
OpenCV byte order) for both images, the affine map, and the figures printed
here. The Rust test
`tests/opencv_reference.rs` recomputes the same figures with our ORB.
"""

import argparse
import json
import pathlib

import cv2
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
BASE = HERE / "textured_320x240.png"
WARPED = HERE / "textured_rot30_s090.png"
JSON_OUT = HERE / "opencv_orb_reference.json"
W, H = 320, 240
ANGLE_DEG, SCALE = 30.0, 0.9
# A match (or a keypoint correspondence) is correct within this many pixels.
TOLERANCE_PX = 3.0


def affine():
    return cv2.getRotationMatrix2D((W / 2.0, H / 2.0), ANGLE_DEG, SCALE)


def make_images():
    rng = np.random.default_rng(20240611)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    img = 90.0 + 50.0 * np.sin(xx / 37.0) * np.cos(yy / 29.0) + 0.2 * xx
    coarse = rng.normal(0.0, 25.0, (H // 8, W // 8)).astype(np.float32)
    img += cv2.resize(coarse, (W, H), interpolation=cv2.INTER_CUBIC)
    img = np.clip(img, 0, 255).astype(np.uint8)
    for _ in range(40):
        c = int(rng.integers(0, 256))
        kind = int(rng.integers(0, 3))
        x, y = int(rng.integers(0, W)), int(rng.integers(0, H))
        if kind == 0:
            w, h = int(rng.integers(6, 50)), int(rng.integers(6, 50))
            cv2.rectangle(img, (x, y), (x + w, y + h), c, -1)
        elif kind == 1:
            cv2.circle(img, (x, y), int(rng.integers(4, 25)), c, -1)
        else:
            pts = (rng.integers(-25, 26, (3, 2)) + [x, y]).astype(np.int32)
            cv2.fillPoly(img, [pts], c)
    letters = "ABCDEFGHKMNPRSTUVWXYZ0123456789"
    for _ in range(14):
        text = "".join(letters[int(i)] for i in rng.integers(0, len(letters), 4))
        org = (int(rng.integers(0, W - 60)), int(rng.integers(15, H)))
        c = int(rng.integers(0, 256))
        cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, float(rng.uniform(0.4, 0.9)), c, 1, cv2.LINE_8)
    noise = rng.normal(0.0, 3.0, img.shape)
    img = np.clip(img.astype(np.float64) + noise, 0, 255).astype(np.uint8)
    cv2.imwrite(str(BASE), img)
    warped = cv2.warpAffine(img, affine(), (W, H), flags=cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    cv2.imwrite(str(WARPED), warped)


def orb():
    return cv2.ORB_create(nfeatures=500, scaleFactor=1.2, nlevels=8)


def f32(v):
    """The shortest decimal that reads back as the same float32."""
    return float(np.format_float_positional(np.float32(v), unique=True, trim="-"))


def keypoint_json(kps, desc):
    """One row per keypoint: [x, y, size, angle, response, octave, descriptor hex]."""
    return [[f32(k.pt[0]), f32(k.pt[1]), f32(k.size), f32(k.angle), f32(k.response),
             int(k.octave), bytes(d).hex()] for k, d in zip(kps, desc)]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--make-images", action="store_true")
    args = parser.parse_args()
    if args.make_images:
        make_images()
    base = cv2.imread(str(BASE), cv2.IMREAD_GRAYSCALE)
    warped = cv2.imread(str(WARPED), cv2.IMREAD_GRAYSCALE)
    extractor = orb()
    kb, db = extractor.detectAndCompute(base, None)
    kw, dw = extractor.detectAndCompute(warped, None)

    # Matching under rotation + scale: cross-checked brute force, correct
    # when the base keypoint mapped by the affine lands within TOLERANCE_PX.
    a = affine()
    matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(db, dw)
    correct = 0
    for m in matches:
        p = np.array([*kb[m.queryIdx].pt, 1.0])
        q = np.array(kw[m.trainIdx].pt)
        if np.linalg.norm(a @ p - q) <= TOLERANCE_PX:
            correct += 1
    # Repeatability: base keypoints whose mapped position has a warped
    # keypoint within TOLERANCE_PX, among those mapped at least 31 px inside.
    pw = np.array([k.pt for k in kw])
    inside = repeated = 0
    for k in kb:
        p = a @ np.array([*k.pt, 1.0])
        if 31 <= p[0] < W - 31 and 31 <= p[1] < H - 31:
            inside += 1
            if np.min(np.linalg.norm(pw - p, axis=1)) <= TOLERANCE_PX:
                repeated += 1

    # Plain FAST-9 with non-maximum suppression, threshold 20 (ORB's).
    fast = cv2.FastFeatureDetector_create(threshold=20, nonmaxSuppression=True).detect(base)
    fast_rows = sorted([int(k.pt[0]), int(k.pt[1]), int(k.response)] for k in fast)

    octaves = np.bincount([k.octave for k in kb], minlength=8).tolist()
    level0 = sorted((int(round(k.pt[0])), int(round(k.pt[1]))) for k in kb if k.octave == 0)
    figures = {
        "opencv_version": cv2.__version__,
        "base_keypoints": len(kb),
        "warped_keypoints": len(kw),
        "base_keypoints_per_octave": octaves,
        "cross_checked_matches": len(matches),
        "correct_matches": correct,
        "match_precision": correct / max(len(matches), 1),
        "correct_matches_per_base_keypoint": correct / max(len(kb), 1),
        "repeatable_inside": inside,
        "repeated": repeated,
        "tolerance_px": TOLERANCE_PX,
        "fast_corners": len(fast_rows),
    }
    for key, value in figures.items():
        print(f"{key}: {value}")
    print(f"level-0 keypoints ({len(level0)}): {level0}")
    doc = {
        "command": "python3 pipeline/vision/tests/reference/opencv_orb_reference.py",
        "orb": "cv2.ORB_create(nfeatures=500, scaleFactor=1.2, nlevels=8)",
        "keypoint_row": ["x", "y", "size", "angle", "response", "octave", "descriptor"],
        "affine": a.tolist(),
        "figures": figures,
        "fast": fast_rows,
        "base": keypoint_json(kb, db),
        "warped": keypoint_json(kw, dw),
    }
    JSON_OUT.write_text(json.dumps(doc, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main()
