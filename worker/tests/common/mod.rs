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

/// A `seconds`-long simulated log of `seed` with the simulator's default
/// rig (as the estimator's tests use: the labeller needs several seconds of
/// track before it labels), cached under the target's temporary directory
/// so that the tests of this crate simulate it once.
pub fn simulate_cached(seed: u64, seconds: f64) -> Sim {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("worker-sim-{seed}-{seconds}"));
    let read = || -> Option<Sim> {
        Some(Sim {
            log: std::fs::read(dir.join("log.mcap")).ok()?,
            rig_yaml: std::fs::read_to_string(dir.join("rig.yaml")).ok()?,
            camchain_yaml: std::fs::read_to_string(dir.join("camchain.yaml")).ok()?,
        })
    };
    if let Some(sim) = read() {
        return sim;
    }
    let config = uavcast_sim::SimConfig { seed, duration_s: seconds, ..uavcast_sim::SimConfig::default() };
    let mut log = std::io::Cursor::new(Vec::new());
    let out = uavcast_sim::simulate(&config, &mut log).expect("simulate");
    let sim = Sim { log: log.into_inner(), rig_yaml: out.rig_yaml, camchain_yaml: out.camchain_yaml };
    // Written under a temporary name and renamed, so a concurrent test never reads half a file.
    let tmp = dir.with_extension(format!("tmp-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    std::fs::write(tmp.join("log.mcap"), &sim.log).unwrap();
    std::fs::write(tmp.join("rig.yaml"), &sim.rig_yaml).unwrap();
    std::fs::write(tmp.join("camchain.yaml"), &sim.camchain_yaml).unwrap();
    if std::fs::rename(&tmp, &dir).is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    sim
}

/// Parameters of a pipeline that trains the tiny model from scratch.
pub fn tiny_pipeline(steps: u32, seed: u64) -> serde_json::Value {
    serde_json::json!({"from_scratch": true, "training": {"model": "tiny", "steps": steps, "batch_size": 8, "seed": seed}})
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
        channels: channels(&sim.log),
    };
    store.insert_upload(&upload).await.unwrap();
    id
}

/// The log's channel list as an upload records it.
fn channels(log: &[u8]) -> serde_json::Value {
    let list = uavcast_log::list_channels(std::io::Cursor::new(log)).expect("channels");
    list.channels
        .iter()
        .map(|c| serde_json::json!({"topic": c.topic, "schema_name": c.schema_name, "message_count": c.message_count}))
        .collect()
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
