//! `uavcast label --aligned-rig`: the rig file with the camera's extrinsic
//! rotation corrected by the alignment, through the real binary, scored
//! against the simulator's truth (`truth.json`, which the labeller never
//! reads).

use std::path::Path;
use std::process::Command;

use nalgebra::{Matrix3, Rotation3};

fn uavcast(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_uavcast")).args(args).output().unwrap()
}

/// `uavcast label` on a `uavcast sim` directory's log, with `--aligned-rig` when given.
fn label(sim: &Path, rig: &Path, out: &Path, aligned_rig: Option<&Path>) -> std::process::Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_uavcast"));
    command.arg("label").arg("--log").arg(sim.join("log.mcap")).arg("--rig").arg(rig).arg("--out").arg(out);
    if let Some(path) = aligned_rig {
        command.arg("--aligned-rig").arg(path);
    }
    command.output().unwrap()
}

fn rotation(rows: &serde_json::Value) -> Rotation3<f64> {
    let m = Matrix3::from_fn(|r, c| rows[r][c].as_f64().unwrap());
    Rotation3::from_matrix(&m)
}

/// The camera rotation a rig file gives, against the simulator's true one, degrees.
fn camera_error_deg(rig_yaml: &Path, truth: &serde_json::Value) -> f64 {
    let rig = uavcast_geometry::Rig::from_yaml(&std::fs::read_to_string(rig_yaml).unwrap()).unwrap();
    let truth = rotation(&truth["camera"]["rig_from_camera"]);
    let rig = rig.camera.rig_from_camera.rotation.to_rotation_matrix();
    (truth.inverse() * rig).angle().to_degrees()
}

#[test]
fn the_aligned_rig_file_puts_the_camera_nearer_its_true_pose_and_resolves_its_camchain() {
    let sim = tempfile::tempdir().unwrap();
    let run = uavcast(&["sim", "--out", sim.path().to_str().unwrap(), "--seed", "4", "--seconds", "4"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let truth: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(sim.path().join("truth.json")).unwrap()).unwrap();
    // Written elsewhere: its camchain must still resolve.
    let elsewhere = tempfile::tempdir().unwrap();
    let aligned = elsewhere.path().join("aligned.yaml");
    let run = label(sim.path(), &sim.path().join("rig.yaml"), &elsewhere.path().join("labels.csv"), Some(&aligned));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(stderr.contains("camera extrinsic correction"), "{stderr}");
    let before = camera_error_deg(&sim.path().join("rig.yaml"), &truth);
    let after = camera_error_deg(&aligned, &truth);
    assert!((1.0..=2.0).contains(&before), "the simulator's rig file is 1–2° off: {before}");
    assert!(after < 0.3 && after < before / 3.0, "aligned {after:.3}° against the rig file's {before:.3}°");
    // The aligned file is a rig file the other commands read: label again with it.
    let run = label(sim.path(), &aligned, &elsewhere.path().join("again.csv"), None);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
}

#[test]
fn an_aligned_rig_is_refused_when_the_alignment_found_no_correction() {
    let sim = tempfile::tempdir().unwrap();
    let run = uavcast(&["sim", "--out", sim.path().to_str().unwrap(), "--seed", "4", "--seconds", "2"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let aligned = sim.path().join("aligned.yaml");
    let run = label(sim.path(), &sim.path().join("rig.yaml"), &sim.path().join("labels.csv"), Some(&aligned));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{stderr}");
    assert!(stderr.contains("the alignment found no camera correction"), "{stderr}");
    assert!(!stderr.contains("panicked") && !aligned.exists(), "{stderr}");
    // The labels themselves were written before the refusal.
    assert!(sim.path().join("labels.csv").exists());
}
