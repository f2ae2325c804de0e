//! Shared set-up: a simulated log uploaded straight into a data directory
//! (the server's REST upload is tested in `server/tests/jobs.rs`).
#![allow(dead_code)]

use std::path::Path;
use std::time::{Duration, Instant};

use uavcast_store::{ArtifactStore, JobRecord, LocalArtifacts, NewUpload, Store};

pub struct Sim {
    pub log: Vec<u8>,
    pub rig_yaml: String,
    pub camchain_yaml: String,
}

/// A `seconds`-long simulated log (seed 7).
pub fn simulate(seconds: f64) -> Sim {
    let config = uavcast_sim::SimConfig { duration_s: seconds, ..uavcast_sim::SimConfig::cli(7, seconds, uavcast_sim::DroneType::Mavic2, false, false) };
    let mut log = std::io::Cursor::new(Vec::new());
    let out = uavcast_sim::simulate(&config, &mut log).expect("simulate");
    Sim { log: log.into_inner(), rig_yaml: out.rig_yaml, camchain_yaml: out.camchain_yaml }
}

fn sha(bytes: &[u8]) -> String {
    use sha2::Digest;
    uavcast_store::hex(&sha2::Sha256::digest(bytes))
}

/// Stores the simulated files as an upload of `data_dir`.
pub async fn upload(store: &Store, data_dir: &Path, sim: &Sim) -> String {
    let artifacts = LocalArtifacts::new(data_dir.join("artifacts"));
    let id = uavcast_store::new_upload_id();
    let key = |f: &str| format!("uploads/{id}/{f}");
    artifacts.put_bytes(&key("log.mcap"), &sim.log).unwrap();
    artifacts.put_bytes(&key("rig.yaml"), sim.rig_yaml.as_bytes()).unwrap();
    artifacts.put_bytes(&key("camchain.yaml"), sim.camchain_yaml.as_bytes()).unwrap();
    let upload = NewUpload {
        id: id.clone(),
        name: "sim.mcap".into(),
        log_key: key("log.mcap"),
        log_sha256: sha(&sim.log),
        log_bytes: sim.log.len() as u64,
        rig_key: key("rig.yaml"),
        rig_sha256: sha(sim.rig_yaml.as_bytes()),
        camchain_key: key("camchain.yaml"),
        camchain_sha256: sha(sim.camchain_yaml.as_bytes()),
        channels: serde_json::json!([]),
    };
    store.insert_upload(&upload).await.unwrap();
    id
}

/// Polls the job until `done` says so or `timeout` passes.
pub async fn wait_for(store: &Store, id: &str, timeout: Duration, done: impl Fn(&JobRecord) -> bool) -> JobRecord {
    let start = Instant::now();
    loop {
        let job = store.get_job(id).await.unwrap().unwrap();
        if done(&job) {
            return job;
        }
        assert!(start.elapsed() < timeout, "timed out waiting for job {id}: {job:?}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}
