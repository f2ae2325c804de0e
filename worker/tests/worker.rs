//! The worker in-process with the real steps: a label job end to end, a job
//! whose log disappeared fails with a reason while the next job still runs,
//! cancellation of a running job, and a tiny pipeline (label → train →
//! evaluate → register) whose model is registered with its metrics.json
//! rows and promoted by the rule, then re-evaluated by an `evaluate` job.

mod common;

use std::time::Duration;

use common::*;
use serde_json::json;
use uavcast_store::{JobKind, JobState, Store};
use uavcast_worker::{Worker, WorkerConfig, ops};

fn config(dir: &std::path::Path) -> WorkerConfig {
    WorkerConfig { data_dir: dir.to_path_buf(), poll_ms: 50, heartbeat_ms: 100, lease_ms: 2_000, backoff_base_ms: 100, ..WorkerConfig::default() }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn label_jobs_run_end_to_end_and_failures_do_not_stop_the_worker() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("uavcast.sqlite3")).await.unwrap();
    let t = std::time::Instant::now();
    let sim = simulate(4.0);
    eprintln!("simulated {} bytes in {:?}", sim.log.len(), t.elapsed());
    let good = upload(&store, dir.path(), &sim).await;
    let gone = upload(&store, dir.path(), &sim).await;
    std::fs::remove_file(dir.path().join(format!("artifacts/uploads/{gone}/log.mcap"))).unwrap();

    let missing = ops::submit_job(&store, JobKind::Label, &gone, json!({}), None).await.unwrap();
    let label = ops::submit_job(&store, JobKind::Label, &good, json!({"label": {"tau_mps": 3.0}}), None).await.unwrap();
    let unregistered = ops::submit_job(&store, JobKind::Evaluate, &good, json!({"model_version": "sha256:none"}), None).await.unwrap();
    assert!(matches!(ops::submit_job(&store, JobKind::Sweep, &good, json!({}), None).await, Err(uavcast_worker::WorkerError::Invalid(_))));

    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let worker = tokio::spawn(Worker::new(config(dir.path()), store.clone()).run(async move {
        let _ = rx.await;
    }));
    let t = std::time::Instant::now();
    let failed = wait_for(&store, &missing.id, Duration::from_secs(60), |j| j.state.is_terminal()).await;
    assert_eq!(failed.state, JobState::Failed);
    assert!(failed.error.as_deref().unwrap().contains("is missing"), "{failed:?}");
    assert_eq!(failed.attempts, 1, "a missing input is not retried");

    let done = wait_for(&store, &label.id, Duration::from_secs(300), |j| j.state.is_terminal()).await;
    eprintln!("label job took {:?}", t.elapsed());
    assert_eq!(done.state, JobState::Succeeded, "{done:?}");
    assert_eq!(done.progress.percent, 100.0);
    let report = ops::run_report(&store, &label.id, 50).await.unwrap();
    assert!(report.code_version.as_deref().unwrap().starts_with(env!("CARGO_PKG_VERSION")));
    assert_eq!(report.inputs["log_sha256"].as_str().unwrap().len(), 64);
    let labelled = report.metrics["label"]["labelled"].as_u64().unwrap();
    assert!(report.metrics["label"]["frames"].as_u64().unwrap() > 0, "{}", report.metrics);
    let key = report.outputs["label"]["labels_csv"].as_str().unwrap();
    let csv = std::fs::read_to_string(dir.path().join("artifacts").join(key)).unwrap();
    assert!(csv.starts_with(uavcast_label::CSV_HEADER), "{csv}");
    assert_eq!(csv.lines().count() as u64, labelled + 1);
    assert!(!report.logs.is_empty());
    // Seed 7 aligns: the camera's corrected pose comes back as a rig file
    // and a 4×4 that differs from the uploaded rig file's by the correction.
    let angle = report.metrics["label"]["rotation_correction_deg"].as_f64().unwrap();
    let key = report.outputs["label"]["aligned_rig_yaml"].as_str().unwrap();
    let aligned = uavcast_geometry::Rig::from_yaml(&std::fs::read_to_string(dir.path().join("artifacts").join(key)).unwrap()).unwrap();
    let uploaded = uavcast_geometry::Rig::from_yaml(&sim.rig_yaml).unwrap();
    let moved = aligned.camera.rig_from_camera.rotation.angle_to(&uploaded.camera.rig_from_camera.rotation).to_degrees();
    assert!(angle > 0.5 && (moved - angle).abs() < 1e-6, "{moved} against {angle}");
    let t = &report.outputs["label"]["aligned_t_rig_camera"];
    assert!((t[0][3].as_f64().unwrap() - uploaded.camera.rig_from_camera.translation.x).abs() < 1e-12, "{t}");

    let e = wait_for(&store, &unregistered.id, Duration::from_secs(60), |j| j.state.is_terminal()).await;
    assert_eq!(e.state, JobState::Failed);
    assert!(e.error.as_deref().unwrap().contains("`sha256:none` is not registered"), "{e:?}");
    let _ = tx.send(());
    worker.await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_running_job_is_cancelled_promptly() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("uavcast.sqlite3")).await.unwrap();
    let sim = simulate(4.0);
    let up = upload(&store, dir.path(), &sim).await;
    let grid = json!({"sweep": {"tau_mps": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]}});
    let job = ops::submit_job(&store, JobKind::Sweep, &up, grid, None).await.unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let worker = tokio::spawn(Worker::new(config(dir.path()), store.clone()).run(async move {
        let _ = rx.await;
    }));
    wait_for(&store, &job.id, Duration::from_secs(60), |j| j.state == JobState::Running && j.progress.percent > 0.0).await;
    ops::cancel_job(&store, &job.id).await.unwrap();
    let t = std::time::Instant::now();
    let end = wait_for(&store, &job.id, Duration::from_secs(60), |j| j.state.is_terminal()).await;
    assert_eq!(end.state, JobState::Cancelled, "{end:?}");
    eprintln!("cancelled within {:?}", t.elapsed());
    assert!(store.sweep_points(&job.id).await.unwrap().len() < 8);
    let _ = tx.send(());
    worker.await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tiny_pipeline_registers_its_model_with_metrics_and_promotion_follows_the_rule() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("uavcast.sqlite3")).await.unwrap();
    let sim = simulate_cached(3, 20.0);
    let up = upload(&store, dir.path(), &sim).await;
    let first = ops::submit_job(&store, JobKind::Pipeline, &up, tiny_pipeline(20, 1), None).await.unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let worker = tokio::spawn(Worker::new(config(dir.path()), store.clone()).run(async move {
        let _ = rx.await;
    }));
    let t = std::time::Instant::now();
    let done = wait_for(&store, &first.id, Duration::from_secs(900), |j| j.state.is_terminal()).await;
    eprintln!("tiny pipeline on a 20 s log took {:?}", t.elapsed());
    assert_eq!(done.state, JobState::Succeeded, "{done:?}");
    assert_eq!((done.progress.percent, done.attempts), (100.0, 1));
    let steps = &done.checkpoint["steps"];
    let version = steps["train"]["model_version"].as_str().unwrap().to_owned();
    assert!(version.starts_with("sha256:") && version.len() == 7 + 64, "{version}");
    assert_eq!(steps["register"]["model_version"].as_str(), Some(version.as_str()));
    assert_eq!(steps["register"]["promoted"].as_bool(), Some(true), "no model was active: {}", steps["register"]);

    // The model: its directory, its metrics.json rows, its evaluation on these logs.
    let model = store.get_model(&version).await.unwrap().expect("registered");
    assert!(model.is_active);
    let model_dir = std::path::Path::new(&model.model_dir);
    for f in ["model.onnx", "manifest.json", "checkpoint.safetensors"] {
        assert!(model_dir.join(f).is_file(), "{f} in {}", model_dir.display());
    }
    let rows = model.metrics["rows"].as_array().expect("metrics.json rows");
    let methods: Vec<&str> = rows.iter().filter_map(|r| r["method"].as_str()).collect();
    for m in ["uavcast", "cv-extrapolation", "ca-extrapolation", "kalman-cv"] {
        assert!(methods.contains(&m), "{m} missing from {methods:?}");
    }
    assert!(rows[0]["frames"].as_u64().is_some() && rows[0]["rmse"].get("E0s").is_some(), "{}", rows[0]);
    let key = uavcast_worker::promote::eval_key(&done_log_sha(&store, &up).await, None);
    assert_eq!(store.model_evaluation(&version, &key).await.unwrap().as_ref(), Some(&model.metrics));
    let report = ops::run_report(&store, &first.id, 100).await.unwrap();
    assert_eq!(report.metrics["evaluate"]["rows"], model.metrics["rows"]);
    let detector_loss: Vec<_> = report.series.iter().filter(|p| p.series == "train.detector.loss").collect();
    assert!(detector_loss.len() >= 2 && detector_loss.last().unwrap().step == 19, "{detector_loss:?}");
    assert!(report.logs.iter().any(|l| l.message.starts_with("trained model sha256:")), "{:#?}", report.logs);
    // The pipeline labels once: training used the label step's labels.json.
    let labels = report.metrics["label"]["labelled"].as_u64().unwrap();
    let reused = format!("training on the label step's {labels} labels");
    assert!(report.logs.iter().any(|l| l.message.starts_with(&reused)), "{reused:?} not in {:#?}", report.logs);
    let metrics_key = report.outputs["evaluate"]["metrics_json"].as_str().unwrap();
    let on_disk: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("artifacts").join(metrics_key)).unwrap()).unwrap();
    assert_eq!(on_disk, model.metrics);

    // An evaluate job on the registered model scores the same frames.
    let eval = ops::submit_job(&store, JobKind::Evaluate, &up, json!({"model_version": version}), None).await.unwrap();
    let e = wait_for(&store, &eval.id, Duration::from_secs(600), |j| j.state.is_terminal()).await;
    assert_eq!(e.state, JobState::Succeeded, "{e:?}");
    let again = &e.checkpoint["steps"]["evaluate"]["metrics"]["rows"];
    assert_eq!(again[0]["frames"], rows[0]["frames"]);

    // Evaluation needs ground truth: a rig without a ground_truth topic fails the job with the reason.
    let mut blind = simulate(2.0);
    blind.rig_yaml = blind.rig_yaml.lines().take_while(|l| !l.starts_with("ground_truth")).collect::<Vec<_>>().join("\n");
    let blind = upload(&store, dir.path(), &blind).await;
    let eval = ops::submit_job(&store, JobKind::Evaluate, &blind, json!({"model_version": version}), None).await.unwrap();
    let e = wait_for(&store, &eval.id, Duration::from_secs(60), |j| j.state.is_terminal()).await;
    assert_eq!((e.state, e.attempts), (JobState::Failed, 1), "{e:?}");
    assert!(e.error.as_deref().unwrap().contains("ground truth"), "{e:?}");

    // A second pipeline (other seed) is compared with the active model on the same logs.
    let second = ops::submit_job(&store, JobKind::Pipeline, &up, tiny_pipeline(20, 2), None).await.unwrap();
    let s2 = wait_for(&store, &second.id, Duration::from_secs(900), |j| j.state.is_terminal()).await;
    assert_eq!(s2.state, JobState::Succeeded, "{s2:?}");
    let reg = &s2.checkpoint["steps"]["register"];
    let v2 = reg["model_version"].as_str().unwrap();
    let reason = reg["reason"].as_str().unwrap();
    assert!(reason.contains(&format!("against `{version}`")), "{reg}");
    let candidate = store.get_model(v2).await.unwrap().unwrap();
    let (beats, _) = uavcast_worker::promote::beats(&candidate.metrics, &model.metrics);
    assert_eq!(reg["promoted"].as_bool(), Some(beats && v2 != version), "{reg}");
    let active = store.active_model().await.unwrap().unwrap();
    assert_eq!(active.version, if beats { v2.to_owned() } else { version.clone() });
    assert_eq!(store.list_models().await.unwrap().iter().filter(|m| m.is_active).count(), 1);
    let _ = tx.send(());
    worker.await.unwrap().unwrap();
}

async fn done_log_sha(store: &Store, upload: &str) -> String {
    store.get_upload(upload).await.unwrap().unwrap().log_sha256
}
