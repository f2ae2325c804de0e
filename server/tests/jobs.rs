//! Uploads, jobs and runs over REST and gRPC on the real server (port 0):
//! a simulated log is accepted with its digest; truncated, corrupt,
//! oversized uploads and rigs naming topics the log lacks are rejected with
//! a 4xx that says why and leave nothing behind; a client key can neither
//! upload, submit, read runs nor promote; jobs are submitted, filtered,
//! watched and cancelled over both transports (no worker runs here: the
//! worker's own tests and the CLI end-to-end test run them).

mod common;

use common::*;
use serde_json::{Value, json};
use tokio_stream::StreamExt;
use tonic::metadata::MetadataValue;
use tonic::transport::Channel;
use tonic::{Code, Request};
use uavcast_proto::v1 as pb;
use uavcast_proto::v1::jobs_client::JobsClient;

struct SimFiles {
    log: Vec<u8>,
    rig: String,
    camchain: String,
}

fn sim() -> SimFiles {
    let config = uavcast_sim::SimConfig::cli(5, 1.0, uavcast_sim::DroneType::Mavic3, false, false);
    let mut log = std::io::Cursor::new(Vec::new());
    let out = uavcast_sim::simulate(&config, &mut log).unwrap();
    SimFiles { log: log.into_inner(), rig: out.rig_yaml, camchain: out.camchain_yaml }
}

fn form(log: Vec<u8>, rig: &str, camchain: &str) -> reqwest::multipart::Form {
    reqwest::multipart::Form::new()
        .text("rig", rig.to_owned())
        .text("camchain", camchain.to_owned())
        .part("log", reqwest::multipart::Part::bytes(log).file_name("sim.mcap"))
}

async fn upload(server: &TestServer, key: &str, log: Vec<u8>, rig: &str, camchain: &str) -> reqwest::Response {
    server.post("/v1/uploads", key).multipart(form(log, rig, camchain)).send().await.unwrap()
}

/// Files under the artefact directory (staging included), to check that a
/// rejected upload leaves nothing behind.
fn artefact_files(server: &TestServer) -> Vec<String> {
    fn walk(dir: &std::path::Path, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() { walk(&p, out) } else { out.push(p.display().to_string()) }
        }
    }
    let mut out = Vec::new();
    walk(&server.data_dir.join("state").join("artifacts"), &mut out);
    out.sort();
    out
}

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    uavcast_store::hex(&sha2::Sha256::digest(bytes))
}

fn authed<T>(message: T, key: &str) -> Request<T> {
    let mut req = Request::new(message);
    req.metadata_mut().insert("authorization", MetadataValue::try_from(format!("Bearer {key}")).unwrap());
    req
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn uploads_are_validated_and_rejections_say_why_and_leave_nothing() {
    let server = start_with(std::sync::Arc::new(uavcast_server::test_support::BrightestBlobLoader::default()), |c| {
        c.max_upload_bytes = 64 * 1024 * 1024;
    })
    .await;
    let s = sim();

    // Client keys cannot upload. The refusal comes before the body is read,
    // so the body is small: with a multi-MB one the server may close the
    // connection while the client is still writing (EPIPE, no response).
    let res = upload(&server, &server.client, s.log[..16 * 1024].to_vec(), &s.rig, &s.camchain).await;
    expect_error(res, 403, "permission_denied").await;

    let truncated = s.log[..s.log.len() * 2 / 3].to_vec();
    let msg = expect_error(upload(&server, &server.admin, truncated, &s.rig, &s.camchain).await, 422, "invalid_log").await;
    assert!(msg.contains("truncated") || msg.contains("corrupt") || msg.contains("MCAP"), "{msg}");
    let mut corrupt = s.log.clone();
    for b in corrupt.iter_mut().skip(64).step_by(97) {
        *b ^= 0x5a;
    }
    expect_error(upload(&server, &server.admin, corrupt, &s.rig, &s.camchain).await, 422, "invalid_log").await;
    let not_mcap = b"this is not an MCAP file at all".to_vec();
    expect_error(upload(&server, &server.admin, not_mcap, &s.rig, &s.camchain).await, 422, "invalid_log").await;
    let wrong_rig = s.rig.replace("/livox/avia", "/livox/elsewhere");
    assert_ne!(wrong_rig, s.rig, "the simulated rig has an Avia topic");
    let msg = expect_error(upload(&server, &server.admin, s.log.clone(), &wrong_rig, &s.camchain).await, 422, "missing_topics").await;
    assert!(msg.contains("/livox/elsewhere"), "{msg}");
    let msg = expect_error(upload(&server, &server.admin, s.log.clone(), "camera: [", &s.camchain).await, 422, "invalid_rig").await;
    assert!(msg.contains("rig.yaml"), "{msg}");
    let msg = expect_error(upload(&server, &server.admin, s.log.clone(), &s.rig, "cam0: {}").await, 422, "invalid_camchain").await;
    assert!(msg.contains("camchain"), "{msg}");
    let no_rig = reqwest::multipart::Form::new().part("log", reqwest::multipart::Part::bytes(s.log.clone()));
    let res = server.post("/v1/uploads", &server.admin).multipart(no_rig).send().await.unwrap();
    expect_error(res, 422, "missing_upload_part").await;
    assert_eq!(artefact_files(&server), Vec::<String>::new(), "rejected uploads leave nothing behind");
    assert!(server.store.list_uploads().await.unwrap().is_empty());

    let res = upload(&server, &server.admin, s.log.clone(), &s.rig, &s.camchain).await;
    assert_eq!(res.status(), 201);
    let up: Value = res.json().await.unwrap();
    assert_eq!(up["log_sha256"].as_str(), Some(sha256_hex(&s.log).as_str()));
    assert_eq!(up["log_bytes"].as_u64(), Some(s.log.len() as u64));
    assert!(up["channels"].as_array().unwrap().iter().any(|c| c["topic"] == "/livox/avia"), "{up}");
    let id = up["id"].as_str().unwrap();
    let got: Value = server.get(&format!("/v1/uploads/{id}"), &server.admin).send().await.unwrap().json().await.unwrap();
    assert_eq!(got, up);
    expect_error(server.get(&format!("/v1/uploads/{id}"), &server.client).send().await.unwrap(), 403, "permission_denied").await;
    expect_error(server.get("/v1/uploads/upl_0000", &server.admin).send().await.unwrap(), 404, "upload_not_found").await;
    let stored = std::fs::read(server.data_dir.join("state/artifacts/uploads").join(id).join("log.mcap")).unwrap();
    assert_eq!(stored, s.log);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_uploads_answer_413_and_leave_nothing() {
    let server = start_with(std::sync::Arc::new(uavcast_server::test_support::BrightestBlobLoader::default()), |c| {
        c.max_upload_bytes = 10_000;
    })
    .await;
    let s = sim();
    // Over the limit, but small enough to sit in the socket buffers: the
    // server answers 413 as soon as the limit is passed and closes, and a
    // client still writing megabytes would see EPIPE instead of the answer.
    let over_limit = s.log[..30_000].to_vec();
    let res = upload(&server, &server.admin, over_limit, &s.rig, &s.camchain).await;
    assert_eq!(res.status(), 413, "{}", res.text().await.unwrap());
    assert_eq!(artefact_files(&server), Vec::<String>::new());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn jobs_and_runs_over_rest_and_grpc_and_client_keys_are_refused() {
    let server = start().await;
    let s = sim();
    let res = upload(&server, &server.admin, s.log.clone(), &s.rig, &s.camchain).await;
    assert_eq!(res.status(), 201);
    let up = res.json::<Value>().await.unwrap()["id"].as_str().unwrap().to_owned();

    // REST: bad requests name the field.
    let bad = |body: Value| server.post("/v1/jobs", &server.admin).json(&body).send();
    let msg = expect_error(bad(json!({"kind": "bake", "upload_id": up})).await.unwrap(), 400, "invalid_request").await;
    assert!(msg.contains("kind"), "{msg}");
    let msg = expect_error(bad(json!({"kind": "pipeline", "upload_id": up, "params": {"training": {"model": "tiny"}}})).await.unwrap(), 400, "invalid_request").await;
    assert!(msg.contains("from_scratch"), "{msg}");
    let msg = expect_error(bad(json!({"kind": "label", "upload_id": up, "params": {"label": {"k": 0}}})).await.unwrap(), 400, "invalid_request").await;
    assert!(msg.contains("params.label.k"), "{msg}");
    expect_error(bad(json!({"kind": "label", "upload_id": "upl_0000"})).await.unwrap(), 404, "upload_not_found").await;
    expect_error(bad(json!({"kind": "label", "upload_id": up, "max_attempts": 0})).await.unwrap(), 400, "invalid_request").await;

    let submit = |kind: &str, params: Value| {
        server.post("/v1/jobs", &server.admin).json(&json!({"kind": kind, "upload_id": up, "params": params})).send()
    };
    let res = submit("pipeline", json!({"from_scratch": true, "training": {"model": "tiny", "steps": 5}})).await.unwrap();
    assert_eq!(res.status(), 201);
    let pipeline: Value = res.json().await.unwrap();
    assert_eq!((pipeline["state"].as_str(), pipeline["kind"].as_str()), (Some("queued"), Some("pipeline")));
    let label: Value = submit("label", json!({})).await.unwrap().json().await.unwrap();

    let list: Vec<Value> = server.get("/v1/jobs?kind=pipeline", &server.admin).send().await.unwrap().json().await.unwrap();
    assert_eq!(list.iter().map(|j| j["id"].clone()).collect::<Vec<_>>(), [pipeline["id"].clone()]);
    let list: Vec<Value> = server.get(&format!("/v1/jobs?upload_id={up}&state=queued"), &server.admin).send().await.unwrap().json().await.unwrap();
    assert_eq!(list.len(), 2);
    let list: Vec<Value> = server.get("/v1/jobs?upload_id=upl_other", &server.admin).send().await.unwrap().json().await.unwrap();
    assert!(list.is_empty());
    expect_error(server.get("/v1/jobs?state=sleeping", &server.admin).send().await.unwrap(), 400, "invalid_request").await;
    let runs: Vec<Value> = server.get("/v1/runs?kind=label", &server.admin).send().await.unwrap().json().await.unwrap();
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0]["job"]["id"], label["id"]);
    assert_eq!(runs[0]["code_version"], Value::Null, "not started: no run recorded yet");
    let runs: Vec<Value> = server.get("/v1/runs?model_version=sha256:none", &server.admin).send().await.unwrap().json().await.unwrap();
    assert!(runs.is_empty());

    let lid = label["id"].as_str().unwrap();
    let cancelled: Value = server.post(&format!("/v1/jobs/{lid}/cancel"), &server.admin).send().await.unwrap().json().await.unwrap();
    assert_eq!(cancelled["state"].as_str(), Some("cancelled"));
    let run: Value = server.get(&format!("/v1/runs/{lid}"), &server.admin).send().await.unwrap().json().await.unwrap();
    assert_eq!(run["job"]["state"].as_str(), Some("cancelled"));
    let pid = pipeline["id"].as_str().unwrap();
    let cmp: Value = server.get(&format!("/v1/runs/compare?a={lid}&b={pid}"), &server.admin).send().await.unwrap().json().await.unwrap();
    assert_eq!(cmp["metrics"], json!([]), "no metrics yet");
    expect_error(server.get("/v1/jobs/job_nope", &server.admin).send().await.unwrap(), 404, "job_not_found").await;
    expect_error(server.get(&format!("/v1/runs/compare?a={lid}&b=job_nope"), &server.admin).send().await.unwrap(), 404, "job_not_found").await;

    // A client key sees none of it.
    for path in ["/v1/jobs", "/v1/runs", &format!("/v1/jobs/{pid}"), &format!("/v1/runs/{pid}"), "/v1/uploads", "/v1/models"] {
        expect_error(server.get(path, &server.client).send().await.unwrap(), 403, "permission_denied").await;
    }
    let res = server.post("/v1/jobs", &server.client).json(&json!({"kind": "label", "upload_id": up})).send().await.unwrap();
    expect_error(res, 403, "permission_denied").await;
    expect_error(server.post(&format!("/v1/jobs/{pid}/cancel"), &server.client).send().await.unwrap(), 403, "permission_denied").await;
    expect_error(server.post("/v1/models/blob-v1/promote", &server.client).send().await.unwrap(), 403, "permission_denied").await;

    // gRPC.
    let channel = Channel::from_shared(server.grpc.clone()).unwrap().connect().await.unwrap();
    let mut jobs = JobsClient::new(channel);
    let refused = jobs.list_jobs(authed(pb::ListJobsRequest::default(), &server.client)).await.unwrap_err();
    assert_eq!(refused.code(), Code::PermissionDenied);
    let refused = jobs
        .submit_job(authed(pb::SubmitJobRequest { kind: "label".into(), upload_id: up.clone(), ..Default::default() }, &server.client))
        .await
        .unwrap_err();
    assert_eq!(refused.code(), Code::PermissionDenied);
    let bad = jobs
        .submit_job(authed(pb::SubmitJobRequest { kind: "label".into(), upload_id: up.clone(), params_json: "{".into(), max_attempts: None }, &server.admin))
        .await
        .unwrap_err();
    assert_eq!(bad.code(), Code::InvalidArgument, "{bad:?}");
    assert!(bad.message().contains("params_json"), "{bad:?}");
    let sweep = jobs
        .submit_job(authed(
            pb::SubmitJobRequest { kind: "sweep".into(), upload_id: up.clone(), params_json: r#"{"sweep": {"k": [1, 2]}}"#.into(), max_attempts: Some(2) },
            &server.admin,
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!((sweep.state.as_str(), sweep.max_attempts), ("queued", 2));
    let got = jobs.get_job(authed(pb::GetJobRequest { job_id: sweep.id.clone() }, &server.admin)).await.unwrap().into_inner();
    assert_eq!(got, sweep);
    let listed = jobs
        .list_jobs(authed(pb::ListJobsRequest { upload_id: up.clone(), state: "queued".into(), ..Default::default() }, &server.admin))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(listed.jobs.len(), 2, "the pipeline and the sweep");
    let missing = jobs.get_job(authed(pb::GetJobRequest { job_id: "job_nope".into() }, &server.admin)).await.unwrap_err();
    assert_eq!(missing.code(), Code::NotFound);

    // WatchJob sends the current state, then each change, and ends with the terminal one.
    let mut watch = jobs.watch_job(authed(pb::GetJobRequest { job_id: sweep.id.clone() }, &server.admin)).await.unwrap().into_inner();
    let first = watch.next().await.unwrap().unwrap();
    assert_eq!(first.state, "queued");
    jobs.cancel_job(authed(pb::CancelJobRequest { job_id: sweep.id.clone() }, &server.admin)).await.unwrap();
    let last = watch.next().await.unwrap().unwrap();
    assert_eq!(last.state, "cancelled");
    assert!(watch.next().await.is_none(), "the stream ends with the job");

    let runs = jobs.list_runs(authed(pb::ListJobsRequest { kind: "sweep".into(), ..Default::default() }, &server.admin)).await.unwrap().into_inner();
    assert_eq!(runs.runs.len(), 1);
    let run = jobs.get_run(authed(pb::GetRunRequest { job_id: sweep.id.clone() }, &server.admin)).await.unwrap().into_inner();
    assert_eq!(run.job.unwrap().state, "cancelled");
    assert_eq!(serde_json::from_str::<Value>(&run.series_json).unwrap(), json!([]));
    let cmp = jobs
        .compare_runs(authed(pb::CompareRunsRequest { a: sweep.id.clone(), b: lid.to_owned() }, &server.admin))
        .await
        .unwrap()
        .into_inner();
    assert!(cmp.metrics.is_empty());
}
