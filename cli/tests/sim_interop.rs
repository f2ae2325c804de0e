//! `uavcast sim` logs decode with the official Python MCAP readers
//! (`mcap-ros2-support` / `mcap-ros1-support`, installed by scripts/setup.sh),
//! and `uavcast label` runs on them end to end.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn uavcast(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_uavcast")).args(args).output().unwrap()
}

fn python_readers_available() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import mcap_ros1, mcap_ros2"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var_os("UAVCAST_REQUIRE_INTEROP").is_none(),
            "UAVCAST_REQUIRE_INTEROP is set but the Python MCAP readers are missing (run scripts/setup.sh)"
        );
        eprintln!("SKIPPED: python3 mcap-ros1-support / mcap-ros2-support not installed (run scripts/setup.sh)");
    }
    ok
}

fn official_summary(log: &Path) -> Value {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../pipeline/log/tests/interop/read_with_official.py");
    let out = Command::new("python3").arg(script).arg(log).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn simulated_logs_decode_with_the_official_readers_in_both_encodings() {
    if !python_readers_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for (ros1, profile, pointcloud_schema) in
        [(false, "ros2", "sensor_msgs/msg/PointCloud2"), (true, "ros1", "sensor_msgs/PointCloud2")]
    {
        let out = dir.path().join(profile);
        let out_s = out.to_str().unwrap();
        let mut args = vec!["sim", "--out", out_s, "--seed", "4", "--seconds", "1.5"];
        if ros1 {
            args.push("--ros1");
        }
        let run = uavcast(&args);
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        for f in ["log.mcap", "rig.yaml", "camchain.yaml", "truth.json"] {
            assert!(out.join(f).is_file(), "{f} missing");
        }
        let summary = official_summary(&out.join("log.mcap"));
        assert_eq!(summary["profile"], profile);
        let channels = summary["channels"].as_array().unwrap();
        let count = |topic: &str| {
            channels.iter().find(|c| c["topic"] == topic).map(|c| c["count"].as_u64().unwrap()).unwrap_or(0)
        };
        // 1.5 s: 45 camera frames at 30 fps, ~15 scans per 10 Hz LiDAR, 30 truth fixes at 20 Hz.
        assert!((44..=46).contains(&count("/cam0/image/compressed")), "{channels:?}");
        assert!(count("/livox/avia") >= 14, "{channels:?}");
        assert!(count("/leica/position") >= 29, "{channels:?}");
        let avia = channels.iter().find(|c| c["topic"] == "/livox/avia").unwrap();
        assert_eq!(avia["schema"], pointcloud_schema);
    }
}

#[test]
fn project_and_label_accept_what_sim_writes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let run = uavcast(&["sim", "--out", out, "--seed", "2", "--seconds", "2"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let labels = dir.path().join("labels.csv");
    let run = uavcast(&[
        "label",
        "--log",
        dir.path().join("log.mcap").to_str().unwrap(),
        "--rig",
        dir.path().join("rig.yaml").to_str().unwrap(),
        "--out",
        labels.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let text = std::fs::read_to_string(&labels).unwrap();
    assert_eq!(text.lines().next().unwrap(), "timestamp_ns,u,v,x,y,z,vx,vy,vz,ax,ay,az,score");
    // A corrupt log is a clear error, not a panic.
    let bad = dir.path().join("bad.mcap");
    let bytes = std::fs::read(dir.path().join("log.mcap")).unwrap();
    std::fs::write(&bad, &bytes[..bytes.len() / 3]).unwrap();
    let run = uavcast(&["label", "--log", bad.to_str().unwrap(), "--rig", dir.path().join("rig.yaml").to_str().unwrap(), "--out", labels.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
}
