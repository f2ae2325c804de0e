//! The worker in-process with the real label step: a label job end to end,
//! a job whose log disappeared fails with a reason while the next job still
//! runs, cancellation of a running job, and a pipeline that stops at the
//! train step of this build with a clear error.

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
    let pipeline = ops::submit_job(&store, JobKind::Pipeline, &good, json!({}), None).await.unwrap();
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

    let p = wait_for(&store, &pipeline.id, Duration::from_secs(300), |j| j.state.is_terminal()).await;
    assert_eq!(p.state, JobState::Failed);
    let why = p.error.unwrap();
    assert!(why.contains("step not available in this build") && why.contains("train"), "{why}");
    assert_eq!(p.checkpoint["steps"]["label"]["labels"].as_u64(), Some(labelled), "label step checkpointed");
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
