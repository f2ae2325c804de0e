//! `uavcast train`'s argument checks, through the real binary.

use std::process::Command;

#[test]
fn train_refuses_a_rig_count_that_matches_neither_one_nor_every_log() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_uavcast"))
        .args(["train", "--from-scratch", "--log", "a.mcap", "--log", "b.mcap", "--log", "c.mcap"])
        .args(["--rig", "r1.yaml", "--rig", "r2.yaml", "--out"])
        .arg(dir.path().join("model"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("give one --rig for all logs or one per --log (3 logs, 2 rigs)"), "{stderr}");
    assert!(!dir.path().join("model").exists());
}

#[test]
fn train_names_the_rig_file_it_cannot_read() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-rig.yaml");
    let out = Command::new(env!("CARGO_BIN_EXE_uavcast"))
        .args(["train", "--from-scratch", "--log", "a.mcap", "--log", "b.mcap", "--rig"])
        .arg(&missing)
        .arg("--rig")
        .arg(&missing)
        .arg("--out")
        .arg(dir.path().join("model"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains(&format!("reading {}", missing.display())), "{stderr}");
}
