//! uavcast's Mei projection and Jacobian against OpenCV's
//! `cv2.omnidir.projectPoints`.
//!
//! The reference values in `reference/omnidir_reference.json` were produced
//! by `reference/omnidir_reference.py` with opencv-contrib-python-headless
//! 5.1.0 (`python3 omnidir_reference.py > omnidir_reference.json`): 12 random
//! calibrations (ξ 0.8–1.6, k1, k2, p1, p2 all non-zero) × 40 points up to
//! 105° off axis. OpenCV's Jacobian is ∂pixel/∂tvec at rvec = 0, which is
//! ∂pixel/∂point.

use nalgebra::Vector3;
use serde_json::Value;
use uavcast_geometry::MeiCamera;

const REFERENCE: &str = include_str!("reference/omnidir_reference.json");

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

#[test]
fn projection_and_jacobian_agree_with_opencv_omnidir() {
    let reference: Value = serde_json::from_str(REFERENCE).unwrap();
    assert_eq!(reference["opencv"], "5.1.0");
    let mut worst_px: f64 = 0.0;
    let mut worst_j: f64 = 0.0;
    let mut compared = 0;
    let mut rejected = 0;
    for case in reference["cases"].as_array().unwrap() {
        let i = floats(&case["intrinsics"]);
        let d = floats(&case["distortion"]);
        let cam = MeiCamera::new(
            case["xi"].as_f64().unwrap(),
            [i[0], i[1], i[2], i[3]],
            [d[0], d[1], d[2], d[3]],
            [1280, 720],
        )
        .unwrap();
        let points = case["points"].as_array().unwrap();
        let pixels = case["pixels"].as_array().unwrap();
        let jacobians = case["jacobians"].as_array().unwrap();
        for ((p, px), j) in points.iter().zip(pixels).zip(jacobians) {
            let p = floats(p);
            let p = Vector3::new(p[0], p[1], p[2]);
            let px = floats(px);
            // uavcast refuses points beyond the lens's monotone radius, where
            // OpenCV still returns a (folded, non-invertible) pixel.
            let Some(ours) = cam.project_unbounded(&p) else {
                rejected += 1;
                continue;
            };
            worst_px = worst_px.max((ours.x - px[0]).abs().max((ours.y - px[1]).abs()));
            let jac = cam.jacobian(&p).unwrap();
            let rows = j.as_array().unwrap();
            let mut diff: f64 = 0.0;
            let mut norm: f64 = 0.0;
            for r in 0..2 {
                let row = floats(&rows[r]);
                for c in 0..3 {
                    diff += (jac[(r, c)] - row[c]).powi(2);
                    norm += row[c].powi(2);
                }
            }
            worst_j = worst_j.max((diff / norm).sqrt());
            compared += 1;
        }
    }
    println!("vs OpenCV omnidir: {compared} points, {rejected} beyond the monotone radius, worst pixel error {worst_px:.2e} px, worst relative J error {worst_j:.2e}");
    assert!(compared >= 400, "only {compared} points compared");
    assert!(worst_px < 1e-6, "worst pixel error {worst_px:e}");
    assert!(worst_j < 1e-6, "worst relative Jacobian error {worst_j:e}");
}
