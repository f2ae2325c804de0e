//! `uavcast project` end to end against OpenCV's `cv2.omnidir.projectPoints`
//! (reference values: pipeline/geometry/tests/reference/omnidir_reference.json,
//! made by omnidir_reference.py there with opencv-contrib-python-headless 5.1.0).

use std::io::Write;
use std::process::{Command, Stdio};

use serde_json::{Value, json};

const REFERENCE: &str = include_str!("../../pipeline/geometry/tests/reference/omnidir_reference.json");

fn run_project(camchain: &std::path::Path, stdin: &str) -> (bool, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_uavcast"))
        .args(["project", "--camchain"])
        .arg(camchain)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The command may reject its camchain and exit before reading stdin.
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    let out = child.wait_with_output().unwrap();
    (out.status.success(), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
}

#[test]
fn project_agrees_with_opencv_omnidir_to_a_micro_pixel() {
    let reference: Value = serde_json::from_str(REFERENCE).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (mut compared, mut outside) = (0, 0);
    for case in reference["cases"].as_array().unwrap() {
        let i = &case["intrinsics"];
        let d = &case["distortion"];
        let yaml = format!(
            "cam0:\n  camera_model: omni\n  intrinsics: [{}, {}, {}, {}, {}]\n  distortion_model: radtan\n  \
             distortion_coeffs: [{}, {}, {}, {}]\n  resolution: [1280, 720]\n  rostopic: /cam0/image/compressed\n",
            case["xi"], i[0], i[1], i[2], i[3], d[0], d[1], d[2], d[3]
        );
        let path = dir.path().join("camchain.yaml");
        std::fs::write(&path, yaml).unwrap();
        let (ok, stdout, stderr) = run_project(&path, &json!({ "points": case["points"] }).to_string());
        assert!(ok, "{stderr}");
        let got: Value = serde_json::from_str(&stdout).unwrap();
        let pixels = got["pixels"].as_array().unwrap();
        let jacobians = got["jacobians"].as_array().unwrap();
        for ((px, j), (want_px, want_j)) in pixels
            .iter()
            .zip(jacobians)
            .zip(case["pixels"].as_array().unwrap().iter().zip(case["jacobians"].as_array().unwrap()))
        {
            let (wu, wv) = (want_px[0].as_f64().unwrap(), want_px[1].as_f64().unwrap());
            let inside = (0.0..1280.0).contains(&wu) && (0.0..720.0).contains(&wv);
            if px.is_null() {
                assert!(j.is_null());
                assert!(!inside, "OpenCV pixel ({wu}, {wv}) is inside the image but uavcast gave null");
                outside += 1;
                continue;
            }
            assert!((px[0].as_f64().unwrap() - wu).abs() < 1e-6 && (px[1].as_f64().unwrap() - wv).abs() < 1e-6);
            for r in 0..2 {
                for c in 0..3 {
                    let (a, b) = (j[r][c].as_f64().unwrap(), want_j[r][c].as_f64().unwrap());
                    assert!((a - b).abs() <= 1e-6 * b.abs().max(1.0), "J[{r}][{c}] {a} vs {b}");
                }
            }
            compared += 1;
        }
    }
    assert!(compared > 200, "{compared} compared, {outside} outside");
}

#[test]
fn project_reports_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("camchain.yaml");
    std::fs::write(&path, "cam0:\n  camera_model: pinhole\n  intrinsics: [1,1,1,1]\n  distortion_model: radtan\n  distortion_coeffs: [0,0,0,0]\n  resolution: [640, 480]\n").unwrap();
    let (ok, _, stderr) = run_project(&path, r#"{"points":[[0,0,1]]}"#);
    assert!(!ok && stderr.contains("cam0.camera_model"), "{stderr}");

    std::fs::write(&path, "cam0:\n  camera_model: omni\n  intrinsics: [1.1, 300, 300, 640, 360]\n  distortion_model: radtan\n  distortion_coeffs: [-0.1, 0.01, 0.001, 0.001]\n  resolution: [1280, 720]\n").unwrap();
    let (ok, _, stderr) = run_project(&path, r#"{"points":[[0,0]]}"#);
    assert!(!ok && stderr.contains("stdin"), "{stderr}");
    let (ok, stdout, _) = run_project(&path, r#"{"points":[[0,0,1],[0,0,-1],[0,0,0]]}"#);
    assert!(ok);
    let got: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(got["pixels"][0], json!([640.0, 360.0]));
    assert!(got["pixels"][1].is_null() && got["pixels"][2].is_null() && got["jacobians"][1].is_null());
}
