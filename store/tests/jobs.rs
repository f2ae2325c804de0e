//! The job queue against a real SQLite file: exactly-once claims under
//! concurrency, fencing of a lost lease, expiry, back-off, cancellation,
//! runs and sweep points without duplicates.

use serde_json::json;
use uavcast_store::{JobFilter, JobKind, JobState, NewJob, Outcome, SeriesPoint, Store, StoreError, compare_metrics};

async fn temp_store() -> (tempfile::TempDir, Store) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("uavcast.sqlite3")).await.unwrap();
    (dir, store)
}

fn job(kind: JobKind) -> NewJob {
    NewJob { kind, params: json!({"x": 1}), upload_id: None, max_attempts: 2 }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_claims_take_each_job_exactly_once() {
    let (_dir, store) = temp_store().await;
    for _ in 0..40 {
        store.insert_job(&job(JobKind::Label)).await.unwrap();
    }
    let mut tasks = Vec::new();
    for w in 0..4 {
        let store = store.clone();
        tasks.push(tokio::spawn(async move {
            let mut got = Vec::new();
            while let Some(claim) = store.claim_job(&format!("w{w}"), 60_000).await.unwrap() {
                got.push(claim.job.id);
            }
            got
        }));
    }
    let mut all = Vec::new();
    for t in tasks {
        all.extend(t.await.unwrap());
    }
    let n = all.len();
    all.sort();
    all.dedup();
    assert_eq!((n, all.len()), (40, 40), "every job claimed once");
    let running = store.list_jobs(&JobFilter { state: Some(JobState::Running), ..JobFilter::default() }).await.unwrap();
    assert_eq!(running.len(), 40);
    assert!(running.iter().all(|j| j.attempts == 1));
}

#[tokio::test]
async fn a_lost_lease_fences_the_old_worker_and_expiry_requeues_then_fails() {
    let (_dir, store) = temp_store().await;
    let id = store.insert_job(&job(JobKind::Sweep)).await.unwrap().id;
    let first = store.claim_job("a", -1).await.unwrap().unwrap(); // already expired
    store.start_run(&id, &first.token, "0.1.0+test", &json!({"log": "abc"})).await.unwrap();
    assert!(store.record_sweep_point(&id, &first.token, 0, &json!({"k": 1}), &json!({"labelled": 5})).await.unwrap());
    let reaped = store.reap_expired(|_| 0).await.unwrap();
    assert_eq!(reaped.requeued, 1);
    let queued = store.get_job(&id).await.unwrap().unwrap();
    assert_eq!(queued.state, JobState::Queued);
    assert!(queued.error.unwrap().contains("lease expired"));
    let second = store.claim_job("b", 60_000).await.unwrap().unwrap();
    assert_eq!(second.job.attempts, 2);
    // The first worker is fenced off everywhere.
    assert_eq!(store.heartbeat(&id, &first.token, 1000).await.unwrap(), None);
    assert!(!store.finish_job(&id, &first.token, &Outcome::Succeeded).await.unwrap());
    assert!(matches!(store.record_sweep_point(&id, &first.token, 1, &json!({}), &json!({})).await, Err(StoreError::LeaseLost(_))));
    // The second resumes: point 0 is already there, not duplicated.
    assert!(!store.record_sweep_point(&id, &second.token, 0, &json!({"k": 1}), &json!({"labelled": 6})).await.unwrap());
    assert!(store.record_sweep_point(&id, &second.token, 1, &json!({"k": 2}), &json!({"labelled": 7})).await.unwrap());
    let points = store.sweep_points(&id).await.unwrap();
    assert_eq!(points.iter().map(|p| (p.idx, p.metrics["labelled"].as_i64())).collect::<Vec<_>>(), [(0, Some(5)), (1, Some(7))]);
    let series = [SeriesPoint { series: "loss".into(), step: 1, value: 2.0 }, SeriesPoint { series: "loss".into(), step: 1, value: 1.5 }];
    store.add_series(&id, &second.token, &series).await.unwrap();
    assert_eq!(store.run_series(&id).await.unwrap().len(), 1);
    store.append_logs(&id, &second.token, &[("info".into(), "hello".into())]).await.unwrap();
    assert_eq!(store.run_logs(&id, 10).await.unwrap()[0].message, "hello");
    store.merge_run(&id, &second.token, &json!({"labels": "k"}), &json!({"frames": 3})).await.unwrap();
    let run = store.get_run(&id).await.unwrap().unwrap();
    assert_eq!((run.code_version.as_str(), run.metrics["frames"].as_i64()), ("0.1.0+test", Some(3)));
    // Expired again with attempts used up: failed for good.
    sqlx::query("UPDATE jobs SET lease_expires_ms = 0 WHERE id = ?").bind(&id).execute(store.pool()).await.unwrap();
    assert_eq!(store.reap_expired(|_| 0).await.unwrap().failed, 1);
    let failed = store.get_job(&id).await.unwrap().unwrap();
    assert_eq!(failed.state, JobState::Failed);
    assert!(failed.error.unwrap().contains("attempts are used up"));
}

#[tokio::test]
async fn back_off_delays_claims_and_cancel_works_in_each_state() {
    let (_dir, store) = temp_store().await;
    let id = store.insert_job(&job(JobKind::Label)).await.unwrap().id;
    let claim = store.claim_job("a", 60_000).await.unwrap().unwrap();
    let later = uavcast_store_now() + 60_000;
    assert!(store.retry_later(&id, &claim.token, "boom", later).await.unwrap());
    assert!(store.claim_job("a", 60_000).await.unwrap().is_none(), "backing off");
    // Cancel while queued: cancelled at once.
    let cancelled = store.request_cancel(&id).await.unwrap().unwrap();
    assert_eq!(cancelled.state, JobState::Cancelled);
    // Cancel while running: flagged, seen by the heartbeat.
    let id2 = store.insert_job(&job(JobKind::Train)).await.unwrap().id;
    let claim = store.claim_job("a", 60_000).await.unwrap().unwrap();
    assert_eq!(claim.job.id, id2);
    assert_eq!(store.heartbeat(&id2, &claim.token, 60_000).await.unwrap(), Some(false));
    assert_eq!(store.request_cancel(&id2).await.unwrap().unwrap().state, JobState::Running);
    assert_eq!(store.heartbeat(&id2, &claim.token, 60_000).await.unwrap(), Some(true));
    assert!(store.finish_job(&id2, &claim.token, &Outcome::Cancelled).await.unwrap());
    assert!(store.request_cancel("job_nope").await.unwrap().is_none());
    let filter = JobFilter { kind: Some(JobKind::Train), ..JobFilter::default() };
    assert_eq!(store.list_jobs(&filter).await.unwrap().len(), 1);
    let since = JobFilter { since_ms: Some(later), ..JobFilter::default() };
    assert!(store.list_jobs(&since).await.unwrap().is_empty());
}

#[test]
fn metrics_compare_by_method_row() {
    let a = json!({"rows": [{"method": "uavcast", "rmse": {"E0s": 1.0}}, {"method": "cv", "rmse": {"E0s": 3.0}}]});
    let b = json!({"rows": [{"method": "cv", "rmse": {"E0s": 3.5}}, {"method": "uavcast", "rmse": {"E0s": 0.5}}]});
    let d = compare_metrics(&a, &b);
    let e0 = d.iter().find(|d| d.path == "/rows/uavcast/rmse/E0s").unwrap();
    assert_eq!(e0.delta, Some(-0.5));
}

fn uavcast_store_now() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_millis() as i64
}
