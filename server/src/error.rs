//! The server's one error type, [`ServiceError`], and its two mappings:
//! to an HTTP status ([`ServiceError::http_status`]) and to a gRPC code
//! ([`ServiceError::grpc_code`]). Both are exhaustive matches without a
//! wildcard arm, so a new variant cannot be forgotten by either transport.
//! Every variant has a stable machine-readable [`ServiceError::code`] that
//! both transports send (REST: the `code` of the JSON body; gRPC: metadata
//! `uavcast-error-code` and `TrackResponse.error.code`).

use serde::Serialize;
use utoipa::ToSchema;

use crate::estimator::{EstimatorError, ModelLoadError};

/// The JSON error body of every REST error response.
#[derive(Debug, Clone, Serialize, serde::Deserialize, ToSchema)]
pub struct ErrorBody {
    /// Stable machine-readable code, e.g. `camera_not_found`.
    pub code: String,
    /// Human-readable explanation naming what was wrong.
    pub message: String,
}

/// Everything a request can fail with.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// No API key, or one that is not valid.
    #[error("{0}")]
    Unauthenticated(&'static str),
    /// A valid key whose role does not allow the operation.
    #[error("this operation needs role `{required}`, the key has role `{actual}`")]
    PermissionDenied { required: uavcast_store::Role, actual: uavcast_store::Role },
    /// The request is malformed (bad JSON, missing or contradictory fields).
    #[error("{0}")]
    InvalidRequest(String),
    /// A calibration value is unusable; `field` names it.
    #[error("invalid calibration: {field}: {problem}")]
    InvalidCalibration { field: String, problem: String },
    #[error("no camera with id `{0}`")]
    CameraNotFound(String),
    #[error("a camera named `{0}` already exists")]
    CameraExists(String),
    #[error("no open stream with id `{0}` (closed, expired or never created)")]
    StreamNotFound(String),
    #[error("no model with version `{0}`")]
    ModelNotFound(String),
    #[error("no upload with id `{0}`")]
    UploadNotFound(String),
    #[error("no job with id `{0}`")]
    JobNotFound(String),
    /// An upload was rejected; `code` says which check failed
    /// (`invalid_log`, `invalid_rig`, `invalid_camchain`, `missing_topics`,
    /// `wrong_schema`, `missing_upload_part`) and nothing was kept.
    #[error("upload rejected: {message}")]
    UploadRejected { code: &'static str, message: String },
    /// The frame's stamp equals the last accepted one.
    #[error("duplicate frame: timestamp_ns {timestamp_ns} was already accepted on this stream")]
    DuplicateTimestamp { timestamp_ns: i64 },
    /// The frame's stamp is older than the last accepted one.
    #[error("out-of-order frame: timestamp_ns {timestamp_ns} is before the last accepted {last_ns}")]
    OutOfOrderTimestamp { timestamp_ns: i64, last_ns: i64 },
    /// Width/height/byte count do not match the format or the camera.
    #[error("frame size mismatch: {0}")]
    FrameSizeMismatch(String),
    #[error("undecodable image: {0}")]
    UndecodableImage(String),
    /// A frame format or a request body's media type the service does not take.
    #[error("unsupported format: {0}")]
    UnsupportedFormat(String),
    #[error("invalid event frame: {0}")]
    InvalidEvents(String),
    /// A REST request not answered within `--request-timeout-s`.
    #[error("request timed out: {0}")]
    RequestTimeout(String),
    /// The body exceeds the configured size limit.
    #[error("request body too large: {0}")]
    PayloadTooLarge(String),
    /// The estimator rejected the frame as input.
    #[error("estimator rejected the frame: {0}")]
    EstimatorRejected(String),
    #[error("too many open streams (limit {limit}); close one or wait for idle streams to expire")]
    TooManyStreams { limit: usize },
    /// Admission control: too many frames or requests in flight.
    #[error("server overloaded: {0}; retry later")]
    Overloaded(String),
    /// No model is loaded: the service is not ready to estimate.
    #[error("no model is loaded ({0}); promote a model or ship one in the model directory")]
    ModelUnavailable(String),
    /// The model directory of a promoted model did not load.
    #[error("model `{version}` cannot be loaded: {source}")]
    ModelLoadFailed {
        version: String,
        #[source]
        source: ModelLoadError,
    },
    /// No REST route matches the method and path.
    #[error("no such route: {0}")]
    NoSuchRoute(String),
    /// The path exists but not with this method (the `Allow` header lists
    /// the methods it has).
    #[error("method not allowed: {0}")]
    MethodNotAllowed(String),
    #[error("server is shutting down")]
    ShuttingDown,
    #[error("estimator failed: {0}")]
    EstimatorFailed(String),
    #[error(transparent)]
    Store(#[from] uavcast_store::StoreError),
    #[error("internal error: {0}")]
    Internal(String),
}

impl ServiceError {
    /// The stable code clients match on.
    pub fn code(&self) -> &'static str {
        match self {
            Self::Unauthenticated(_) => "unauthenticated",
            Self::PermissionDenied { .. } => "permission_denied",
            Self::InvalidRequest(_) => "invalid_request",
            Self::InvalidCalibration { .. } => "invalid_calibration",
            Self::CameraNotFound(_) => "camera_not_found",
            Self::CameraExists(_) => "camera_exists",
            Self::StreamNotFound(_) => "stream_not_found",
            Self::ModelNotFound(_) => "model_not_found",
            Self::UploadNotFound(_) => "upload_not_found",
            Self::JobNotFound(_) => "job_not_found",
            Self::UploadRejected { code, .. } => code,
            Self::DuplicateTimestamp { .. } => "duplicate_timestamp",
            Self::OutOfOrderTimestamp { .. } => "out_of_order_timestamp",
            Self::FrameSizeMismatch(_) => "frame_size_mismatch",
            Self::UndecodableImage(_) => "undecodable_image",
            Self::UnsupportedFormat(_) => "unsupported_format",
            Self::InvalidEvents(_) => "invalid_events",
            Self::PayloadTooLarge(_) => "payload_too_large",
            Self::RequestTimeout(_) => "request_timeout",
            Self::EstimatorRejected(_) => "estimator_rejected_frame",
            Self::TooManyStreams { .. } => "too_many_streams",
            Self::Overloaded(_) => "overloaded",
            Self::ModelUnavailable(_) => "model_unavailable",
            Self::ModelLoadFailed { .. } => "model_load_failed",
            Self::NoSuchRoute(_) => "route_not_found",
            Self::MethodNotAllowed(_) => "method_not_allowed",
            Self::ShuttingDown => "shutting_down",
            Self::EstimatorFailed(_) => "estimator_failed",
            Self::Store(_) => "storage_error",
            Self::Internal(_) => "internal",
        }
    }

    /// The HTTP status of the REST response.
    pub fn http_status(&self) -> axum::http::StatusCode {
        use axum::http::StatusCode as S;
        match self {
            Self::Unauthenticated(_) => S::UNAUTHORIZED,
            Self::PermissionDenied { .. } => S::FORBIDDEN,
            Self::InvalidRequest(_) => S::BAD_REQUEST,
            Self::InvalidCalibration { .. } => S::UNPROCESSABLE_ENTITY,
            Self::CameraNotFound(_) | Self::StreamNotFound(_) | Self::ModelNotFound(_) => S::NOT_FOUND,
            Self::UploadNotFound(_) | Self::JobNotFound(_) => S::NOT_FOUND,
            Self::UploadRejected { .. } => S::UNPROCESSABLE_ENTITY,
            Self::NoSuchRoute(_) => S::NOT_FOUND,
            Self::MethodNotAllowed(_) => S::METHOD_NOT_ALLOWED,
            Self::CameraExists(_) => S::CONFLICT,
            Self::DuplicateTimestamp { .. } | Self::OutOfOrderTimestamp { .. } => S::CONFLICT,
            Self::FrameSizeMismatch(_) | Self::UndecodableImage(_) | Self::InvalidEvents(_) => {
                S::UNPROCESSABLE_ENTITY
            }
            Self::EstimatorRejected(_) => S::UNPROCESSABLE_ENTITY,
            Self::UnsupportedFormat(_) => S::UNSUPPORTED_MEDIA_TYPE,
            Self::PayloadTooLarge(_) => S::PAYLOAD_TOO_LARGE,
            Self::RequestTimeout(_) => S::REQUEST_TIMEOUT,
            Self::TooManyStreams { .. } | Self::Overloaded(_) => S::TOO_MANY_REQUESTS,
            Self::ModelUnavailable(_) | Self::ShuttingDown => S::SERVICE_UNAVAILABLE,
            Self::ModelLoadFailed { .. } => S::CONFLICT,
            Self::EstimatorFailed(_) | Self::Store(_) | Self::Internal(_) => S::INTERNAL_SERVER_ERROR,
        }
    }

    /// The gRPC status code.
    pub fn grpc_code(&self) -> tonic::Code {
        use tonic::Code as C;
        match self {
            Self::Unauthenticated(_) => C::Unauthenticated,
            Self::PermissionDenied { .. } => C::PermissionDenied,
            Self::InvalidRequest(_) | Self::InvalidCalibration { .. } => C::InvalidArgument,
            Self::CameraNotFound(_) | Self::StreamNotFound(_) | Self::ModelNotFound(_) => C::NotFound,
            Self::UploadNotFound(_) | Self::JobNotFound(_) => C::NotFound,
            Self::UploadRejected { .. } => C::InvalidArgument,
            Self::NoSuchRoute(_) | Self::MethodNotAllowed(_) => C::Unimplemented,
            Self::CameraExists(_) => C::AlreadyExists,
            Self::DuplicateTimestamp { .. } | Self::OutOfOrderTimestamp { .. } => C::FailedPrecondition,
            Self::FrameSizeMismatch(_) | Self::UndecodableImage(_) | Self::InvalidEvents(_) => C::InvalidArgument,
            Self::EstimatorRejected(_) | Self::UnsupportedFormat(_) => C::InvalidArgument,
            Self::PayloadTooLarge(_) => C::ResourceExhausted,
            Self::RequestTimeout(_) => C::DeadlineExceeded,
            Self::TooManyStreams { .. } | Self::Overloaded(_) => C::ResourceExhausted,
            Self::ModelUnavailable(_) | Self::ShuttingDown => C::Unavailable,
            Self::ModelLoadFailed { .. } => C::FailedPrecondition,
            Self::EstimatorFailed(_) | Self::Store(_) | Self::Internal(_) => C::Internal,
        }
    }

    /// The JSON body (internal details are logged, not sent).
    pub fn body(&self) -> ErrorBody {
        let message = match self {
            Self::Store(_) | Self::Internal(_) | Self::EstimatorFailed(_) => {
                "internal server error; see the server log".to_owned()
            }
            Self::Unauthenticated(_)
            | Self::PermissionDenied { .. }
            | Self::InvalidRequest(_)
            | Self::InvalidCalibration { .. }
            | Self::CameraNotFound(_)
            | Self::CameraExists(_)
            | Self::StreamNotFound(_)
            | Self::ModelNotFound(_)
            | Self::UploadNotFound(_)
            | Self::JobNotFound(_)
            | Self::UploadRejected { .. }
            | Self::DuplicateTimestamp { .. }
            | Self::OutOfOrderTimestamp { .. }
            | Self::FrameSizeMismatch(_)
            | Self::UndecodableImage(_)
            | Self::UnsupportedFormat(_)
            | Self::InvalidEvents(_)
            | Self::PayloadTooLarge(_)
            | Self::RequestTimeout(_)
            | Self::EstimatorRejected(_)
            | Self::TooManyStreams { .. }
            | Self::Overloaded(_)
            | Self::ModelUnavailable(_)
            | Self::ModelLoadFailed { .. }
            | Self::NoSuchRoute(_)
            | Self::MethodNotAllowed(_)
            | Self::ShuttingDown => self.to_string(),
        };
        ErrorBody { code: self.code().to_owned(), message }
    }

    /// True for errors that are the server's fault (logged at error level).
    pub fn is_internal(&self) -> bool {
        self.http_status().is_server_error() && !matches!(self, Self::ModelUnavailable(_) | Self::ShuttingDown)
    }
}

impl From<EstimatorError> for ServiceError {
    fn from(e: EstimatorError) -> Self {
        match e {
            EstimatorError::InvalidInput(m) => Self::EstimatorRejected(m),
            EstimatorError::Failed(m) => Self::EstimatorFailed(m),
        }
    }
}
