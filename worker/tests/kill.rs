//! kill -9 of a worker process in the middle of a sweep, and in the middle
//! of a pipeline's `train` step: after a restart the job completes exactly
//! once — every sweep setting recorded once, none lost, none duplicated,
//! those finished before the kill not re-run; the pipeline's label step not
//! re-run, one model trained to the end, registered and promoted once.

mod common;

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::*;
use serde_json::json;
use uavcast_store::{JobKind, JobState, Store};
use uavcast_worker::ops;

fn spawn_worker(dir: &std::path::Path, name: &str) -> Child {
    Command::new(env!("CARGO_BIN_EXE_uavcast-worker"))
        .args(["--data-dir", dir.to_str().unwrap(), "--worker-id", name])
        .args(["--poll-ms", "50", "--heartbeat-ms", "100", "--lease-ms", "1500", "--backoff-base-ms", "100"])
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_worker_loses_its_lease_and_the_job_completes_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("uavcast.sqlite3")).await.unwrap();
    let up = upload(&store, dir.path(), &simulate(4.0)).await;
    let grid = json!({"sweep": {"tau_mps": [2.0, 3.0, 4.0], "k": [1, 2]}});
    let job = ops::submit_job(&store, JobKind::Sweep, &up, grid, None).await.unwrap();

    let mut first = spawn_worker(dir.path(), "first");
    let mut recorded = 0;
    for _ in 0..600 {
        recorded = store.sweep_points(&job.id).await.unwrap().len();
        if recorded >= 1 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!((1..6).contains(&recorded), "killed mid-sweep ({recorded} of 6 recorded)");
    first.kill().unwrap(); // SIGKILL
    first.wait().unwrap();
    let orphan = store.get_job(&job.id).await.unwrap().unwrap();
    assert_eq!((orphan.state, orphan.lease_owner.as_deref()), (JobState::Running, Some("first")));
    let before: Vec<_> = store.sweep_points(&job.id).await.unwrap();

    let mut second = spawn_worker(dir.path(), "second");
    let done = wait_for(&store, &job.id, Duration::from_secs(300), |j| j.state.is_terminal()).await;
    second.kill().unwrap();
    second.wait().unwrap();
    assert_eq!(done.state, JobState::Succeeded, "{done:?}");
    assert_eq!(done.attempts, 2, "one retry after the lease expired");
    let points = store.sweep_points(&job.id).await.unwrap();
    assert_eq!(points.iter().map(|p| p.idx).collect::<Vec<_>>(), [0, 1, 2, 3, 4, 5]);
    for p in &before {
        let again = points.iter().find(|q| q.idx == p.idx).unwrap();
        assert_eq!(again.created_at_ms, p.created_at_ms, "setting {} recorded before the kill was not redone", p.idx);
    }
    let report = ops::run_report(&store, &job.id, 1000).await.unwrap();
    let setting_logs = report.logs.iter().filter(|l| l.message.starts_with("sweep setting ")).count();
    assert_eq!(setting_logs, 6, "one log line per setting: {:#?}", report.logs);
    let labelled: Vec<_> = report.series.iter().filter(|s| s.series == "sweep.labelled").map(|s| s.step).collect();
    assert_eq!(labelled, [0, 1, 2, 3, 4, 5]);
    assert_eq!(report.metrics["sweep"]["settings"].as_u64(), Some(6));
    assert_eq!(points[0].params["k"].as_u64(), Some(1));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_worker_killed_during_train_resumes_and_registers_the_model_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("uavcast.sqlite3")).await.unwrap();
    let up = upload(&store, dir.path(), &simulate_cached(3, 20.0)).await;
    let job = ops::submit_job(&store, JobKind::Pipeline, &up, tiny_pipeline(40, 5), None).await.unwrap();

    let mut first = spawn_worker(dir.path(), "first");
    let mut in_train = None;
    for _ in 0..6000 {
        let j = store.get_job(&job.id).await.unwrap().unwrap();
        assert!(!j.state.is_terminal(), "ended before the kill: {j:?}");
        if j.progress.stage == "train" && j.checkpoint.pointer("/steps/label").is_some() {
            in_train = Some(j);
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let before = in_train.expect("the job reached its train step");
    // Let the step get going (it labels the log again, then optimises).
    tokio::time::sleep(Duration::from_millis(1500)).await;
    first.kill().unwrap(); // SIGKILL
    first.wait().unwrap();
    let orphan = store.get_job(&job.id).await.unwrap().unwrap();
    assert_eq!((orphan.state, orphan.lease_owner.as_deref()), (JobState::Running, Some("first")));
    assert!(orphan.checkpoint.pointer("/steps/train").is_none(), "killed during train: {}", orphan.checkpoint);
    assert!(store.list_models().await.unwrap().is_empty());

    let mut second = spawn_worker(dir.path(), "second");
    let done = wait_for(&store, &job.id, Duration::from_secs(900), |j| j.state.is_terminal()).await;
    second.kill().unwrap();
    second.wait().unwrap();
    assert_eq!(done.state, JobState::Succeeded, "{done:?}");
    assert_eq!(done.attempts, 2, "one retry after the lease expired");
    assert_eq!(done.checkpoint["steps"]["label"], before.checkpoint["steps"]["label"], "the label step was not redone");
    let train_dir = done.checkpoint["steps"]["train"]["model_key"].as_str().unwrap();
    assert!(train_dir.contains("/attempt-2/"), "trained by the second attempt: {train_dir}");
    let models = store.list_models().await.unwrap();
    assert_eq!(models.len(), 1, "one model registered: {models:?}");
    assert!(models[0].is_active);
    assert_eq!(Some(models[0].version.as_str()), done.checkpoint["steps"]["register"]["model_version"].as_str());
    let report = ops::run_report(&store, &job.id, 1000).await.unwrap();
    let count = |prefix: &str| report.logs.iter().filter(|l| l.message.starts_with(prefix)).count();
    assert_eq!(count("labelled "), 1, "{:#?}", report.logs);
    assert_eq!(count("trained model "), 1, "{:#?}", report.logs);
    assert_eq!(count("evaluated "), 1, "{:#?}", report.logs);
    assert_eq!(count("registered model "), 1, "{:#?}", report.logs);
    let mut steps: Vec<i64> = report.series.iter().filter(|p| p.series == "train.stage2.loss").map(|p| p.step).collect();
    let n = steps.len();
    steps.dedup();
    assert_eq!((steps.len(), steps.last().copied()), (n, Some(39)), "one loss curve");
}
