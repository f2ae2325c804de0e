//! Log uploads (role admin): the MCAP log streams chunk by chunk into a
//! staging file ([`UploadSink`]: never whole in memory, SHA-256 on the way,
//! a size limit), then is validated before anything is recorded — the log
//! opens and is complete, every topic of rig.yaml exists with an expected
//! schema, rig.yaml and camchain.yaml parse. A rejected upload answers
//! `UploadRejected` with a stable code and leaves nothing behind: the
//! staging file is removed when the sink is dropped.

use std::io::Write;
use std::path::PathBuf;

use sha2::{Digest, Sha256};
use uavcast_log::MessageKind;
use uavcast_store::{ArtifactStore, LocalArtifacts, NewUpload, UploadRecord};

use super::ForecastService;
use super::job_types::UploadView;
use crate::error::ServiceError;

/// A log being received: a staging file, its digest and size.
pub struct UploadSink {
    file: Option<std::io::BufWriter<std::fs::File>>,
    path: PathBuf,
    hasher: Sha256,
    bytes: u64,
    limit: u64,
}

impl UploadSink {
    /// Appends a chunk; `PayloadTooLarge` past the limit.
    pub fn write(&mut self, chunk: &[u8]) -> Result<(), ServiceError> {
        self.bytes += chunk.len() as u64;
        if self.bytes > self.limit {
            return Err(ServiceError::PayloadTooLarge(format!("the log exceeds the upload limit of {} bytes", self.limit)));
        }
        self.hasher.update(chunk);
        let file = self.file.as_mut().ok_or_else(|| ServiceError::Internal("upload sink closed".into()))?;
        file.write_all(chunk).map_err(|e| ServiceError::Internal(format!("writing the upload: {e}")))
    }

    pub fn bytes(&self) -> u64 {
        self.bytes
    }
}

impl Drop for UploadSink {
    fn drop(&mut self) {
        drop(self.file.take());
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The two small files of an upload.
#[derive(Clone, Debug, Default)]
pub struct UploadMeta {
    pub name: String,
    pub rig_yaml: Option<String>,
    pub camchain_yaml: Option<String>,
}

fn reject(code: &'static str, message: impl Into<String>) -> ServiceError {
    ServiceError::UploadRejected { code, message: message.into() }
}

fn expected_kinds(role: &str) -> &'static [MessageKind] {
    match role {
        "camera" => &[MessageKind::CompressedImage, MessageKind::Image],
        "lidar" => &[MessageKind::PointCloud2, MessageKind::LivoxCustomMsg],
        "radar" => &[MessageKind::PointCloud2],
        _ => &[MessageKind::PointStamped, MessageKind::PoseStamped],
    }
}

fn hex_digest(bytes: &[u8]) -> String {
    uavcast_store::hex(&Sha256::digest(bytes))
}

/// Checks the log against the rig; the channel list on success.
fn validate(path: &std::path::Path, rig_yaml: &str, camchain_yaml: &str) -> Result<serde_json::Value, ServiceError> {
    let rig = uavcast_geometry::Rig::from_yaml(rig_yaml).map_err(|e| reject("invalid_rig", format!("rig.yaml: {e}")))?;
    uavcast_geometry::camchain::parse(camchain_yaml).map_err(|e| reject("invalid_camchain", format!("camchain.yaml: {e}")))?;
    let file = std::fs::File::open(path).map_err(|e| ServiceError::Internal(format!("reopening the upload: {e}")))?;
    let list = uavcast_log::list_channels(std::io::BufReader::new(file))
        .map_err(|e| reject("invalid_log", format!("the log does not open as MCAP: {e}")))?;
    if let Some(damage) = &list.damage {
        return Err(reject("invalid_log", format!("the log is truncated or corrupt: {damage}")));
    }
    if list.channels.is_empty() {
        return Err(reject("invalid_log", "the log has no channels (not an MCAP log, or empty)"));
    }
    let mut wanted: Vec<(&str, &str)> = vec![(rig.camera.topic.as_str(), "camera")];
    wanted.extend(rig.lidars.iter().map(|s| (s.topic.as_str(), "lidar")));
    wanted.extend(rig.radars.iter().map(|s| (s.topic.as_str(), "radar")));
    if let Some(gt) = &rig.ground_truth_topic {
        wanted.push((gt.as_str(), "ground_truth"));
    }
    let missing = list.missing(wanted.iter().map(|(t, _)| *t));
    if !missing.is_empty() {
        let present: Vec<&str> = list.channels.iter().map(|c| c.topic.as_str()).collect();
        return Err(reject(
            "missing_topics",
            format!("rig.yaml names topics the log lacks: {}; the log has: {}", missing.join(", "), present.join(", ")),
        ));
    }
    for (topic, role) in &wanted {
        let Some(channel) = list.find(topic) else { continue };
        let kind = MessageKind::from_schema_name(&channel.schema_name);
        if !kind.is_some_and(|k| expected_kinds(role).contains(&k)) {
            let expected: Vec<&str> = expected_kinds(role).iter().map(|k| k.short_name()).collect();
            return Err(reject(
                "wrong_schema",
                format!("{role} topic `{topic}` has schema `{}`, expected {}", channel.schema_name, expected.join(" or ")),
            ));
        }
    }
    Ok(serde_json::Value::Array(
        list.channels
            .iter()
            .map(|c| serde_json::json!({"topic": c.topic, "schema_name": c.schema_name, "message_count": c.message_count}))
            .collect(),
    ))
}

impl ForecastService {
    fn artifacts(&self) -> LocalArtifacts {
        LocalArtifacts::new(self.config().artifacts_dir())
    }

    /// A sink for a new upload's log (a staging file under the data dir).
    pub fn do_begin_upload(&self) -> Result<UploadSink, ServiceError> {
        let dir = self.artifacts().staging_dir()?;
        let path = dir.join(format!("{}.part", uavcast_store::new_upload_id()));
        let file = std::fs::File::create(&path).map_err(|e| ServiceError::Internal(format!("creating {}: {e}", path.display())))?;
        Ok(UploadSink {
            file: Some(std::io::BufWriter::with_capacity(1 << 20, file)),
            path,
            hasher: Sha256::new(),
            bytes: 0,
            limit: self.config().max_upload_bytes,
        })
    }

    /// Validates a received upload and records it; on any error the staging
    /// file is removed and nothing is recorded.
    pub async fn do_finish_upload(&self, mut sink: UploadSink, meta: UploadMeta) -> Result<UploadView, ServiceError> {
        let missing = |what: &str| reject("missing_upload_part", format!("the upload has no {what}"));
        let rig_yaml = meta.rig_yaml.ok_or_else(|| missing("rig.yaml (part `rig`)"))?;
        let camchain_yaml = meta.camchain_yaml.ok_or_else(|| missing("camchain.yaml (part `camchain`)"))?;
        if sink.bytes == 0 {
            return Err(missing("log (part `log`), or it is empty"));
        }
        if let Some(mut file) = sink.file.take() {
            file.flush().map_err(|e| ServiceError::Internal(format!("writing the upload: {e}")))?;
        }
        let log_sha256 = uavcast_store::hex(&std::mem::take(&mut sink.hasher).finalize());
        let artifacts = self.artifacts();
        let id = uavcast_store::new_upload_id();
        let key = |f: &str| format!("uploads/{id}/{f}");
        let (path, rig, cam) = (sink.path.clone(), rig_yaml.clone(), camchain_yaml.clone());
        let (keys, store_artifacts) = ((key("log.mcap"), key("rig.yaml"), key("camchain.yaml")), artifacts.clone());
        let channels = tokio::task::spawn_blocking(move || -> Result<serde_json::Value, ServiceError> {
            let channels = validate(&path, &rig, &cam)?;
            store_artifacts.put_bytes(&keys.1, rig.as_bytes())?;
            store_artifacts.put_bytes(&keys.2, cam.as_bytes())?;
            store_artifacts.put_file(&keys.0, &path)?;
            Ok(channels)
        })
        .await
        .map_err(|e| ServiceError::Internal(format!("validating the upload: {e}")))?;
        let channels = match channels {
            Ok(c) => c,
            Err(e) => {
                let _ = artifacts.delete(&format!("uploads/{id}"));
                return Err(e);
            }
        };
        let record = NewUpload {
            id: id.clone(),
            name: if meta.name.is_empty() { "log.mcap".into() } else { meta.name.chars().take(256).collect() },
            log_key: key("log.mcap"),
            log_sha256,
            log_bytes: sink.bytes,
            rig_key: key("rig.yaml"),
            rig_sha256: hex_digest(rig_yaml.as_bytes()),
            camchain_key: key("camchain.yaml"),
            camchain_sha256: hex_digest(camchain_yaml.as_bytes()),
            channels,
        };
        match self.store().insert_upload(&record).await {
            Ok(r) => Ok(r.into()),
            Err(e) => {
                let _ = artifacts.delete(&format!("uploads/{id}"));
                Err(e.into())
            }
        }
    }

    pub async fn do_list_uploads(&self) -> Result<Vec<UploadView>, ServiceError> {
        Ok(self.store().list_uploads().await?.into_iter().map(UploadView::from).collect())
    }

    pub async fn do_get_upload(&self, id: &str) -> Result<UploadView, ServiceError> {
        let r: Option<UploadRecord> = self.store().get_upload(id).await?;
        r.map(UploadView::from).ok_or_else(|| ServiceError::UploadNotFound(id.to_owned()))
    }
}
