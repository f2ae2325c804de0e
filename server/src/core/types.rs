//! The values the service core returns and both transports send: REST
//! serialises them as JSON (their `ToSchema` is the OpenAPI document), gRPC
//! converts them to the `uavcast.v1` messages (`grpc::convert`).

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A 3-vector in the rig frame (metres, or metres per second).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Vec3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl From<[f64; 3]> for Vec3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self { x, y, z }
    }
}

/// The detection's pixel box: centre, size and score.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct BoundingBox {
    /// Centre column, pixels.
    pub cx: f64,
    /// Centre row, pixels.
    pub cy: f64,
    /// Width, pixels.
    pub w: f64,
    /// Height, pixels.
    pub h: f64,
    /// Detector score in [0, 1].
    pub score: f64,
}

/// Position forecast `horizon_s` after the frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Forecast {
    /// Seconds ahead (1 to 5).
    pub horizon_s: f64,
    /// Forecast position in the rig frame, metres.
    pub position: Vec3,
    /// Standard deviation of the position, metres.
    pub sigma_m: f64,
}

/// The estimate for one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Estimate {
    pub stream_id: String,
    /// The frame's stamp.
    pub timestamp_ns: i64,
    pub detected: bool,
    /// The detection's pixel box, when detected.
    #[serde(rename = "box")]
    pub bbox: Option<BoundingBox>,
    /// Current position in the rig frame (m), when a 3-D estimate exists.
    pub position: Option<Vec3>,
    /// Current velocity in the rig frame (m/s), when a 3-D estimate exists.
    pub velocity: Option<Vec3>,
    /// Forecasts 1..5 s ahead; empty without a 3-D track.
    pub forecasts: Vec<Forecast>,
    /// Version of the model that made this estimate.
    pub model_version: String,
    /// Time spent decoding and estimating, milliseconds.
    pub processing_ms: f64,
}

/// How a frame's bytes are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum PixelFormat {
    Jpeg,
    Png,
    /// Raw 8-bit RGB, `3 * width * height` bytes.
    Rgb8,
    /// Raw 8-bit BGR, `3 * width * height` bytes.
    Bgr8,
    /// Raw 8-bit gray, `width * height` bytes.
    Mono8,
}

impl PixelFormat {
    /// Bytes per pixel of a raw format, `None` for encoded ones.
    pub const fn raw_channels(self) -> Option<usize> {
        match self {
            Self::Rgb8 | Self::Bgr8 => Some(3),
            Self::Mono8 => Some(1),
            Self::Jpeg | Self::Png => None,
        }
    }

    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Jpeg => "jpeg",
            Self::Png => "png",
            Self::Rgb8 => "rgb8",
            Self::Bgr8 => "bgr8",
            Self::Mono8 => "mono8",
        }
    }
}

/// An open stream.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct StreamInfo {
    pub stream_id: String,
    pub camera_id: String,
    /// Stamp of the last accepted frame, null before the first.
    pub last_timestamp_ns: Option<i64>,
    /// Frames accepted so far.
    pub frames: u64,
    pub created_at_ms: i64,
}

/// Kalibr `omni` + `radtan` intrinsics as fields.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFields {
    /// Mirror parameter ξ.
    pub xi: f64,
    pub fu: f64,
    pub fv: f64,
    pub pu: f64,
    pub pv: f64,
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

/// A registered camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct CameraView {
    pub id: String,
    pub name: String,
    pub calibration: CalibrationFields,
    /// 4×4 row-major, `p_rig = T_rig_sensor · p_sensor`.
    #[serde(rename = "T_rig_sensor")]
    #[schema(schema_with = matrix4_schema)]
    pub t_rig_sensor: Vec<Vec<f64>>,
    /// The canonical Kalibr camchain of the camera.
    pub camchain_yaml: String,
    pub created_at_ms: i64,
}

/// A registered model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ModelView {
    pub version: String,
    pub model_dir: String,
    /// The model's evaluation metrics (`metrics.json`).
    #[schema(value_type = Object)]
    pub metrics: serde_json::Value,
    pub created_at_ms: i64,
    /// Last promotion, null if never promoted.
    pub promoted_at_ms: Option<i64>,
    /// Marked active in the database.
    pub active: bool,
    /// Loaded and estimating in this server process.
    pub serving: bool,
}

/// The OpenAPI schema of a 4×4 row-major matrix: 4 rows of 4 numbers.
pub fn matrix4_schema() -> utoipa::openapi::schema::Array {
    use utoipa::openapi::schema::{ArrayBuilder, KnownFormat, ObjectBuilder, SchemaFormat, Type};
    let number = ObjectBuilder::new().schema_type(Type::Number).format(Some(SchemaFormat::KnownFormat(KnownFormat::Double)));
    let row = ArrayBuilder::new().items(number).min_items(Some(4)).max_items(Some(4));
    ArrayBuilder::new()
        .items(row)
        .min_items(Some(4))
        .max_items(Some(4))
        .description(Some("4×4 row-major rigid transform, `p_rig = T_rig_sensor · p_sensor`"))
        .build()
}
