//! End to end through the product binary: `uavcast serve` on port 0 and a
//! `uavcast worker` process over one data directory; a simulated log
//! (`uavcast sim`) with its rig.yaml and camchain.yaml uploaded over REST
//! with an admin key; a pipeline with the tiny training config run by the
//! worker; its progress followed over REST and with `uavcast jobs watch`;
//! the registered model and its metrics.json rows read over REST and gRPC;
//! the run listed, filtered and compared; a client key refused throughout.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tonic::Request;
use tonic::metadata::MetadataValue;
use uavcast_proto::v1 as pb;

fn uavcast(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_uavcast")).args(args).output().unwrap()
}

fn key(data: &str, role: &str) -> String {
    let out = uavcast(&["keys", "create", "--role", role, "--data-dir", data]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap().trim().to_owned()
}

/// Kills the child on drop (a failing test leaves no process behind).
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `uavcast serve` on port 0; its address from the line it prints.
fn serve(data: &str, models: &Path) -> (Proc, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_uavcast"))
        .args(["serve", "--bind", "127.0.0.1:0", "--data-dir", data, "--model-dir"])
        .arg(models)
        .env("UAVCAST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut sent = false;
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if !sent && let Some(rest) = line.split("on http://").nth(1) {
                let _ = tx.send(rest.split_whitespace().next().unwrap_or_default().to_owned());
                sent = true;
            }
            eprintln!("[serve] {line}");
        }
    });
    let addr = rx.recv_timeout(Duration::from_secs(120)).expect("the server printed its address");
    (Proc(child), format!("http://{addr}"))
}

fn worker(data: &str) -> Proc {
    Proc(
        Command::new(env!("CARGO_BIN_EXE_uavcast"))
            .args(["worker", "--data-dir", data, "--poll-ms", "100", "--heartbeat-ms", "200", "--lease-ms", "5000"])
            .env("UAVCAST_LOG", "info")
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap(),
    )
}

fn authed<T>(message: T, key: &str) -> Request<T> {
    let mut req = Request::new(message);
    req.metadata_mut().insert("authorization", MetadataValue::try_from(format!("Bearer {key}")).unwrap());
    req
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_pipeline_uploaded_over_rest_is_run_by_the_worker_and_its_model_is_readable_over_rest_and_grpc() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let data_s = data.to_str().unwrap();
    let sim_dir = dir.path().join("sim");
    let out = uavcast(&["sim", "--out", sim_dir.to_str().unwrap(), "--seed", "3", "--seconds", "20"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let admin = key(data_s, "admin");
    let client = key(data_s, "client");
    let (_server, base) = serve(data_s, &dir.path().join("no-model"));
    let _worker = worker(data_s);
    let http = reqwest::Client::new();

    // Upload: client keys are refused; an admin's upload is validated and stored.
    let log = std::fs::read(sim_dir.join("log.mcap")).unwrap();
    let form = |log: Vec<u8>| {
        reqwest::multipart::Form::new()
            .text("rig", std::fs::read_to_string(sim_dir.join("rig.yaml")).unwrap())
            .text("camchain", std::fs::read_to_string(sim_dir.join("camchain.yaml")).unwrap())
            .part("log", reqwest::multipart::Part::bytes(log).file_name("log.mcap"))
    };
    // The refusal comes before the body is read: a small body, or the server
    // may close while the client still writes megabytes (EPIPE, no answer).
    let res = http.post(format!("{base}/v1/uploads")).bearer_auth(&client).multipart(form(log[..16 * 1024].to_vec())).send().await.unwrap();
    assert_eq!(res.status(), 403);
    let res = http.post(format!("{base}/v1/uploads")).bearer_auth(&admin).multipart(form(log)).send().await.unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let upload: Value = res.json().await.unwrap();
    let upload_id = upload["id"].as_str().unwrap().to_owned();

    let params = json!({"from_scratch": true, "training": {"model": "tiny", "steps": 20, "batch_size": 8, "seed": 1}});
    let res = http
        .post(format!("{base}/v1/jobs"))
        .bearer_auth(&admin)
        .json(&json!({"kind": "pipeline", "upload_id": upload_id, "params": params}))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let job_id = res.json::<Value>().await.unwrap()["id"].as_str().unwrap().to_owned();

    // `uavcast jobs watch` follows it to the end (lines, not a bar: stderr is not a terminal).
    let watch = Command::new(env!("CARGO_BIN_EXE_uavcast"))
        .args(["jobs", "watch", &job_id, "--poll-ms", "200", "--data-dir", data_s])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    // Progress over REST while it runs.
    let start = Instant::now();
    let mut stages = Vec::<String>::new();
    let mut last_percent = 0.0f64;
    let job = loop {
        let j: Value = http.get(format!("{base}/v1/jobs/{job_id}")).bearer_auth(&admin).send().await.unwrap().json().await.unwrap();
        let stage = j["stage"].as_str().unwrap_or_default().to_owned();
        if !stage.is_empty() && stages.last() != Some(&stage) {
            stages.push(stage);
        }
        let pct = j["percent"].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&pct), "{j}");
        last_percent = last_percent.max(pct);
        if matches!(j["state"].as_str(), Some("succeeded" | "failed" | "cancelled")) {
            break j;
        }
        assert!(start.elapsed() < Duration::from_secs(1200), "timed out: {j}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    eprintln!("pipeline (tiny config, 20 s log) took {:?}; stages seen {stages:?}", start.elapsed());
    assert_eq!(job["state"].as_str(), Some("succeeded"), "{job}");
    assert_eq!(job["percent"].as_f64(), Some(100.0));
    for s in ["label", "train", "evaluate"] {
        assert!(stages.iter().any(|x| x == s), "stage {s} seen in {stages:?}");
    }
    let watched = watch.wait_with_output().unwrap();
    let watch_log = String::from_utf8_lossy(&watched.stderr);
    assert!(watched.status.success(), "{watch_log}");
    assert!(watch_log.contains("succeeded") && watch_log.contains("train"), "{watch_log}");

    // The run and the registered model over REST.
    let run: Value = http.get(format!("{base}/v1/runs/{job_id}")).bearer_auth(&admin).send().await.unwrap().json().await.unwrap();
    let version = run["outputs"]["register"]["model_version"].as_str().unwrap().to_owned();
    assert_eq!(run["outputs"]["register"]["promoted"].as_bool(), Some(true), "{}", run["outputs"]);
    assert_eq!(run["inputs"]["log_sha256"], upload["log_sha256"]);
    assert!(run["series"].as_array().unwrap().iter().any(|p| p["series"] == "train.detector.loss"));
    let model: Value =
        http.get(format!("{base}/v1/models/{version}")).bearer_auth(&admin).send().await.unwrap().json().await.unwrap();
    let rows = model["metrics"]["rows"].as_array().unwrap_or_else(|| panic!("{model}"));
    assert!(rows.iter().any(|r| r["method"] == "uavcast" && r["rmse"].get("E5s").is_some()), "{model}");
    assert_eq!(model["metrics"]["rows"], run["metrics"]["evaluate"]["rows"]);
    assert_eq!(model["active"].as_bool(), Some(true));
    assert_eq!(http.get(format!("{base}/v1/models/{version}")).bearer_auth(&client).send().await.unwrap().status(), 403);
    assert_eq!(http.get(format!("{base}/v1/runs/{job_id}")).bearer_auth(&client).send().await.unwrap().status(), 403);
    let res = http.post(format!("{base}/v1/models/{version}/promote")).bearer_auth(&client).send().await.unwrap();
    assert_eq!(res.status(), 403);

    // Runs: filtered by model, compared.
    let runs: Vec<Value> = http
        .get(format!("{base}/v1/runs?model_version={version}&state=succeeded"))
        .bearer_auth(&admin)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(runs.iter().map(|r| r["job"]["id"].as_str().unwrap()).collect::<Vec<_>>(), [job_id.as_str()]);
    let cmp: Value = http
        .get(format!("{base}/v1/runs/compare?a={job_id}&b={job_id}"))
        .bearer_auth(&admin)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let deltas = cmp["metrics"].as_array().unwrap();
    assert!(deltas.iter().any(|d| d["path"] == "/evaluate/rows/uavcast/rmse/E0s"), "{cmp}");
    assert!(deltas.iter().all(|d| d["delta"].as_f64().is_none_or(|x| x == 0.0)));

    // The same over gRPC.
    let channel = tonic::transport::Channel::from_shared(base.clone()).unwrap().connect().await.unwrap();
    let mut models = pb::models_client::ModelsClient::new(channel.clone());
    let m = models.get_model(authed(pb::GetModelRequest { version: version.clone() }, &admin)).await.unwrap().into_inner();
    assert_eq!(serde_json::from_str::<Value>(&m.metrics_json).unwrap(), model["metrics"]);
    assert!(m.active);
    let denied = models.get_model(authed(pb::GetModelRequest { version: version.clone() }, &client)).await.unwrap_err();
    assert_eq!(denied.code(), tonic::Code::PermissionDenied);
    let mut jobs = pb::jobs_client::JobsClient::new(channel);
    let r = jobs.get_run(authed(pb::GetRunRequest { job_id: job_id.clone() }, &admin)).await.unwrap().into_inner();
    let metrics: Value = serde_json::from_str(&r.metrics_json).unwrap();
    assert_eq!(metrics["evaluate"]["rows"], model["metrics"]["rows"]);
    let j = r.job.unwrap();
    assert_eq!((j.state.as_str(), j.percent), ("succeeded", 100.0));

    // The CLI reads the same tables.
    let out = uavcast(&["jobs", "list", "--data-dir", data_s, "--kind", "pipeline"]);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && table.contains(&job_id) && table.contains("succeeded"), "{table}");
    let out = uavcast(&["jobs", "show", &job_id, "--data-dir", data_s]);
    let shown: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(shown["state"].as_str(), Some("succeeded"));
    let out = uavcast(&["jobs", "show", "job_nope", "--data-dir", data_s]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no such job"), "{}", String::from_utf8_lossy(&out.stderr));
}
