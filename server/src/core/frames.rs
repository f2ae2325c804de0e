//! One frame through the service: admission (a full semaphore answers 429
//! instead of queueing without bound), stamp ordering, size checks, then
//! decoding and estimation on a blocking thread (never on the async
//! runtime), with at most `estimator_threads` frames there at once.
//!
//! A rejected frame changes nothing: the stream's last stamp only advances
//! when an estimate is returned, so the stream survives bad frames.

use std::sync::Arc;
use std::time::Instant;

use super::ForecastService;
use super::decode::{FrameInput, decode, precheck};
use super::streams::ActiveEstimator;
use super::types::{BoundingBox, Estimate, Forecast};
use crate::error::ServiceError;
use crate::estimator::EstimateOut;
use crate::telemetry;

fn to_estimate(stream_id: &str, timestamp_ns: i64, out: EstimateOut, model_version: String, ms: f64) -> Estimate {
    Estimate {
        stream_id: stream_id.to_owned(),
        timestamp_ns,
        detected: out.detected,
        bbox: out.pixel_box.map(|b| BoundingBox { cx: b.cx, cy: b.cy, w: b.w, h: b.h, score: b.score }),
        position: out.position_in_rig.map(Into::into),
        velocity: out.velocity_in_rig.map(Into::into),
        forecasts: out
            .forecasts
            .into_iter()
            .map(|f| Forecast { horizon_s: f.horizon_s, position: f.position_in_rig.into(), sigma_m: f.sigma_m })
            .collect(),
        model_version,
        processing_ms: ms,
    }
}

impl ForecastService {
    /// Estimates one frame of an open stream.
    pub async fn do_submit_frame(&self, stream_id: &str, frame: FrameInput) -> Result<Estimate, ServiceError> {
        let started = Instant::now();
        let result = self.submit_frame(stream_id, frame).await;
        telemetry::frame_done(result.as_ref().map(|_| ()).map_err(ServiceError::code), started.elapsed());
        result
    }

    async fn submit_frame(&self, stream_id: &str, frame: FrameInput) -> Result<Estimate, ServiceError> {
        if self.is_shutting_down() {
            return Err(ServiceError::ShuttingDown);
        }
        let _admitted = Arc::clone(&self.inner.admission).try_acquire_owned().map_err(|_| {
            ServiceError::Overloaded(format!("{} frames already in flight", self.config().max_inflight_frames))
        })?;
        let session = self.streams().get(stream_id)?;
        let model = self.models().current().ok_or_else(|| ServiceError::ModelUnavailable(self.models().unavailable_reason()))?;
        let camera = (session.camera.intrinsics.width_px, session.camera.intrinsics.height_px);
        let mut state = session.state.lock().await;
        self.streams().touch(&session);
        match state.last_timestamp_ns {
            Some(last) if frame.timestamp_ns == last => {
                return Err(ServiceError::DuplicateTimestamp { timestamp_ns: frame.timestamp_ns });
            }
            Some(last) if frame.timestamp_ns < last => {
                return Err(ServiceError::OutOfOrderTimestamp { timestamp_ns: frame.timestamp_ns, last_ns: last });
            }
            Some(_) | None => {}
        }
        precheck(&frame, camera)?;
        let timestamp_ns = frame.timestamp_ns;

        // A model swap since the last frame: this stream continues with a
        // fresh estimator from the new model.
        let active = match state.estimator.take() {
            Some(active) if active.model_version == model.version => active,
            Some(_) | None => ActiveEstimator {
                model_version: model.version.clone(),
                estimator: model.factory.new_stream(&session.camera)?,
            },
        };
        let _worker = Arc::clone(&self.inner.workers)
            .acquire_owned()
            .await
            .map_err(|_| ServiceError::ShuttingDown)?;
        let span = tracing::Span::current();
        let work = tokio::task::spawn_blocking(move || {
            let _entered = span.enter();
            let mut active = active;
            let t0 = Instant::now();
            let decoded = match decode(&frame, camera) {
                Ok(decoded) => decoded,
                Err(e) => return (active, Err(e)),
            };
            let t1 = Instant::now();
            telemetry::stage("decode", t1 - t0);
            let out = active.estimator.estimate(&decoded, frame.events.as_ref()).map_err(ServiceError::from);
            telemetry::stage("estimate", t1.elapsed());
            (active, out.map(|o| (o, t0.elapsed())))
        });
        let (active, out) = match work.await {
            Ok(done) => done,
            Err(join) => {
                // The estimator panicked: its state is gone; the next frame
                // of this stream gets a fresh one.
                tracing::error!(stream_id, error = %join, "estimator panicked");
                return Err(ServiceError::EstimatorFailed(format!("the estimator panicked: {join}")));
            }
        };
        let version = active.model_version.clone();
        state.estimator = Some(active);
        let (out, elapsed) = out?;
        state.last_timestamp_ns = Some(timestamp_ns);
        state.frames += 1;
        drop(state);
        self.streams().touch(&session);
        let estimate = to_estimate(stream_id, timestamp_ns, out, version, elapsed.as_secs_f64() * 1e3);
        // No subscriber is not an error.
        let _ = session.estimates.send(estimate.clone());
        Ok(estimate)
    }
}
