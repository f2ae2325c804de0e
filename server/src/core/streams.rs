//! Open streams: one camera's frames in stamp order, with the per-stream
//! estimator state held here between frames.
//!
//! A stream is closed explicitly or when idle longer than the configured
//! timeout; at most `max_open_streams` are open at once. Every accepted
//! frame's estimate is also broadcast to the stream's subscribers (gRPC
//! `Subscribe`); a subscriber that lags more than the buffer skips ahead.
//! Estimator state lives in this process: a REST client must reach the same
//! server for a stream (route by stream id when scaling out).

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::sync::broadcast;

use super::ForecastService;
use super::types::{Estimate, StreamInfo};
use crate::error::ServiceError;
use crate::estimator::{CameraRecord, FrameEstimator};
use crate::telemetry;

/// The estimator of a stream and the model version that made it.
pub(crate) struct ActiveEstimator {
    pub model_version: String,
    pub estimator: Box<dyn FrameEstimator>,
}

/// Mutable per-stream state, locked for the whole of one frame so frames of
/// one stream are processed one at a time, in order.
#[derive(Default)]
pub(crate) struct StreamState {
    pub last_timestamp_ns: Option<i64>,
    pub frames: u64,
    /// `None` before the first frame, after a model swap was noticed, or
    /// when an estimator panicked (a fresh one is made at the next frame).
    pub estimator: Option<ActiveEstimator>,
}

pub(crate) struct StreamSession {
    pub id: String,
    pub camera: Arc<CameraRecord>,
    pub created_at_ms: i64,
    /// Milliseconds since the registry's epoch.
    last_activity_ms: AtomicU64,
    pub state: tokio::sync::Mutex<StreamState>,
    pub estimates: broadcast::Sender<Estimate>,
}

impl StreamSession {
    fn info(&self, state: &StreamState) -> StreamInfo {
        StreamInfo {
            stream_id: self.id.clone(),
            camera_id: self.camera.id.clone(),
            last_timestamp_ns: state.last_timestamp_ns,
            frames: state.frames,
            created_at_ms: self.created_at_ms,
        }
    }
}

pub(crate) struct StreamRegistry {
    epoch: Instant,
    max_open: usize,
    buffer: usize,
    sessions: Mutex<HashMap<String, Arc<StreamSession>>>,
}

impl StreamRegistry {
    pub fn new(max_open: usize, buffer: usize) -> Self {
        Self { epoch: Instant::now(), max_open, buffer: buffer.max(1), sessions: Mutex::new(HashMap::new()) }
    }

    fn sessions(&self) -> MutexGuard<'_, HashMap<String, Arc<StreamSession>>> {
        // The map is only inserted into / removed from; a panic elsewhere
        // cannot leave it inconsistent.
        self.sessions.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn now_ms(&self) -> u64 {
        u64::try_from(self.epoch.elapsed().as_millis()).unwrap_or(u64::MAX)
    }

    pub fn touch(&self, session: &StreamSession) {
        session.last_activity_ms.store(self.now_ms(), Ordering::Relaxed);
    }

    pub fn open(&self, camera: Arc<CameraRecord>) -> Result<Arc<StreamSession>, ServiceError> {
        let mut sessions = self.sessions();
        if sessions.len() >= self.max_open {
            return Err(ServiceError::TooManyStreams { limit: self.max_open });
        }
        let (estimates, _) = broadcast::channel(self.buffer);
        let session = Arc::new(StreamSession {
            id: format!("str_{}", random_hex(8)),
            camera,
            created_at_ms: uavcast_now_ms(),
            last_activity_ms: AtomicU64::new(self.now_ms()),
            state: tokio::sync::Mutex::new(StreamState::default()),
            estimates,
        });
        sessions.insert(session.id.clone(), Arc::clone(&session));
        telemetry::open_streams(sessions.len());
        Ok(session)
    }

    pub fn get(&self, id: &str) -> Result<Arc<StreamSession>, ServiceError> {
        self.sessions().get(id).cloned().ok_or_else(|| ServiceError::StreamNotFound(id.to_owned()))
    }

    pub fn close(&self, id: &str) -> bool {
        let mut sessions = self.sessions();
        let removed = sessions.remove(id).is_some();
        telemetry::open_streams(sessions.len());
        removed
    }

    pub fn list(&self) -> Vec<Arc<StreamSession>> {
        let mut all: Vec<_> = self.sessions().values().cloned().collect();
        all.sort_by(|a, b| (a.created_at_ms, &a.id).cmp(&(b.created_at_ms, &b.id)));
        all
    }

    /// Closes streams idle for longer than `idle`; returns how many.
    pub fn expire_idle(&self, idle: Duration) -> usize {
        let now = self.now_ms();
        let limit = u64::try_from(idle.as_millis()).unwrap_or(u64::MAX);
        let mut sessions = self.sessions();
        let before = sessions.len();
        sessions.retain(|_, s| now.saturating_sub(s.last_activity_ms.load(Ordering::Relaxed)) <= limit);
        telemetry::open_streams(sessions.len());
        before - sessions.len()
    }
}

fn random_hex(n: usize) -> String {
    use rand::RngCore;
    let mut bytes = vec![0u8; n];
    rand::thread_rng().fill_bytes(&mut bytes);
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn uavcast_now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_millis()).unwrap_or(i64::MAX))
}

impl ForecastService {
    /// Opens a stream for a registered camera.
    pub async fn do_create_stream(&self, camera_id: &str) -> Result<StreamInfo, ServiceError> {
        if self.is_shutting_down() {
            return Err(ServiceError::ShuttingDown);
        }
        let camera = self.camera_record(camera_id).await?;
        let session = self.streams().open(Arc::new(camera))?;
        tracing::info!(stream_id = %session.id, camera_id, "stream opened");
        let state = session.state.lock().await;
        Ok(session.info(&state))
    }

    pub async fn do_get_stream(&self, stream_id: &str) -> Result<StreamInfo, ServiceError> {
        let session = self.streams().get(stream_id)?;
        let state = session.state.lock().await;
        Ok(session.info(&state))
    }

    /// Every open stream, oldest first (waits for frames in flight).
    pub async fn do_list_streams(&self) -> Result<Vec<StreamInfo>, ServiceError> {
        let mut out = Vec::new();
        for session in self.streams().list() {
            let state = session.state.lock().await;
            out.push(session.info(&state));
        }
        Ok(out)
    }

    /// Closes a stream; its subscribers' calls end.
    pub async fn do_close_stream(&self, stream_id: &str) -> Result<(), ServiceError> {
        if self.streams().close(stream_id) {
            tracing::info!(stream_id, "stream closed");
            Ok(())
        } else {
            Err(ServiceError::StreamNotFound(stream_id.to_owned()))
        }
    }

    /// Follows a stream's estimates from now on.
    pub fn do_subscribe(&self, stream_id: &str) -> Result<broadcast::Receiver<Estimate>, ServiceError> {
        Ok(self.streams().get(stream_id)?.estimates.subscribe())
    }
}
