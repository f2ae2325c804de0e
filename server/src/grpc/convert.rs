//! Conversions between the `uavcast.v1` messages and the core's values.

use uavcast_proto::v1 as pb;

use crate::core::cameras::CameraSpec;
use crate::core::decode::FrameInput;
use crate::core::types::{CalibrationFields, CameraView, Estimate, ModelView, PixelFormat, StreamInfo, Vec3};
use crate::error::ServiceError;
use crate::estimator::EventFrameInput;

fn vec3(v: Vec3) -> pb::Vec3 {
    pb::Vec3 { x: v.x, y: v.y, z: v.z }
}

impl From<Estimate> for pb::Estimate {
    fn from(e: Estimate) -> Self {
        Self {
            stream_id: e.stream_id,
            timestamp_ns: e.timestamp_ns,
            detected: e.detected,
            r#box: e.bbox.map(|b| pb::BoundingBox { cx: b.cx, cy: b.cy, w: b.w, h: b.h, score: b.score }),
            position: e.position.map(vec3),
            velocity: e.velocity.map(vec3),
            forecasts: e
                .forecasts
                .into_iter()
                .map(|f| pb::PositionForecast { horizon_s: f.horizon_s, position: Some(vec3(f.position)), sigma_m: f.sigma_m })
                .collect(),
            model_version: e.model_version,
            processing_ms: e.processing_ms,
        }
    }
}

impl From<StreamInfo> for pb::StreamInfo {
    fn from(s: StreamInfo) -> Self {
        Self {
            stream_id: s.stream_id,
            camera_id: s.camera_id,
            last_timestamp_ns: s.last_timestamp_ns.unwrap_or(0),
            frames: s.frames,
            created_at_ms: s.created_at_ms,
        }
    }
}

fn calibration_to_pb(c: CalibrationFields) -> pb::Calibration {
    pb::Calibration {
        xi: c.xi,
        fu: c.fu,
        fv: c.fv,
        pu: c.pu,
        pv: c.pv,
        k1: c.k1,
        k2: c.k2,
        p1: c.p1,
        p2: c.p2,
        width: c.width,
        height: c.height,
    }
}

fn calibration_from_pb(c: pb::Calibration) -> CalibrationFields {
    CalibrationFields {
        xi: c.xi,
        fu: c.fu,
        fv: c.fv,
        pu: c.pu,
        pv: c.pv,
        k1: c.k1,
        k2: c.k2,
        p1: c.p1,
        p2: c.p2,
        width: c.width,
        height: c.height,
    }
}

impl From<CameraView> for pb::Camera {
    fn from(c: CameraView) -> Self {
        Self {
            id: c.id,
            name: c.name,
            calibration: Some(calibration_to_pb(c.calibration)),
            t_rig_sensor: c.t_rig_sensor.into_iter().flatten().collect(),
            created_at_ms: c.created_at_ms,
        }
    }
}

impl From<ModelView> for pb::Model {
    fn from(m: ModelView) -> Self {
        Self {
            version: m.version,
            model_dir: m.model_dir,
            metrics_json: m.metrics.to_string(),
            created_at_ms: m.created_at_ms,
            promoted_at_ms: m.promoted_at_ms,
            active: m.active,
        }
    }
}

impl TryFrom<pb::RegisterCameraRequest> for CameraSpec {
    type Error = ServiceError;
    fn try_from(r: pb::RegisterCameraRequest) -> Result<Self, ServiceError> {
        use pb::register_camera_request::Source;
        let (yaml, fields) = match r.source {
            Some(Source::CamchainYaml(yaml)) => (Some(yaml), None),
            Some(Source::Calibration(c)) => (None, Some(calibration_from_pb(c))),
            None => (None, None),
        };
        // The geometry check reports a wrong shape by its row lengths.
        let rows = r.t_rig_sensor.chunks(4).map(<[f64]>::to_vec).collect();
        CameraSpec::from_parts(r.name, yaml, fields, rows)
    }
}

fn pixel_format(raw: i32) -> Result<PixelFormat, ServiceError> {
    match pb::PixelFormat::try_from(raw) {
        Ok(pb::PixelFormat::Jpeg) => Ok(PixelFormat::Jpeg),
        Ok(pb::PixelFormat::Png) => Ok(PixelFormat::Png),
        Ok(pb::PixelFormat::Rgb8) => Ok(PixelFormat::Rgb8),
        Ok(pb::PixelFormat::Bgr8) => Ok(PixelFormat::Bgr8),
        Ok(pb::PixelFormat::Mono8) => Ok(PixelFormat::Mono8),
        Ok(pb::PixelFormat::Unspecified) | Err(_) => Err(ServiceError::UnsupportedFormat(format!(
            "frame format: expected one of JPEG, PNG, RGB8, BGR8, MONO8, got {raw}"
        ))),
    }
}

impl TryFrom<pb::Frame> for FrameInput {
    type Error = ServiceError;
    fn try_from(f: pb::Frame) -> Result<Self, ServiceError> {
        let size = |v: u32| (v != 0).then_some(v);
        Ok(Self {
            timestamp_ns: f.timestamp_ns,
            format: pixel_format(f.format)?,
            width: size(f.width),
            height: size(f.height),
            data: f.data.into(),
            events: f.events.map(|e| EventFrameInput {
                width: e.width,
                height: e.height,
                counts: e.counts.into_iter().map(|b| b as i8).collect(),
            }),
        })
    }
}
