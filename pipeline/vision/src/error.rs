//! The crate's single error type, [`VisionError`].
//!
//! Every fallible public function returns `Result<_, VisionError>`; messages
//! say what was expected and what was found.

use crate::image::Rect;

/// Everything that can go wrong in `uavcast-vision`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VisionError {
    /// An image or frame with zero width or height.
    #[error("image is empty: {width}x{height} (both sides must be at least 1)")]
    EmptyImage {
        /// Width that was given.
        width: usize,
        /// Height that was given.
        height: usize,
    },

    /// Row stride shorter than the row.
    #[error("row stride {stride} is smaller than the image width {width}")]
    StrideTooSmall {
        /// Stride that was given (bytes between row starts).
        stride: usize,
        /// Width of the image in pixels.
        width: usize,
    },

    /// A pixel buffer too short for the declared geometry.
    #[error(
        "pixel buffer holds {actual} bytes but a {width}x{height} image with stride {stride} needs {required}"
    )]
    BufferTooSmall {
        /// Bytes the geometry needs.
        required: usize,
        /// Bytes the buffer holds.
        actual: usize,
        /// Declared width.
        width: usize,
        /// Declared height.
        height: usize,
        /// Declared stride.
        stride: usize,
    },

    /// Image dimensions whose pixel count does not fit in memory arithmetic.
    #[error("image dimensions {width}x{height} overflow the address space")]
    ImageTooLarge {
        /// Declared width.
        width: usize,
        /// Declared height.
        height: usize,
    },

    /// A region of interest that is empty or not inside the image.
    #[error("region {roi} is empty or does not lie inside the {width}x{height} image")]
    RoiOutOfBounds {
        /// The offending region.
        roi: Rect,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },

    /// A frame whose size differs from the stream it is fed into.
    #[error(
        "frame is {actual_width}x{actual_height} but the stream is {expected_width}x{expected_height}"
    )]
    SizeMismatch {
        /// Size the stream was started with.
        expected_width: usize,
        /// Size the stream was started with.
        expected_height: usize,
        /// Size of the frame that was given.
        actual_width: usize,
        /// Size of the frame that was given.
        actual_height: usize,
    },

    /// An event-count buffer whose length does not match its frame size.
    #[error("event buffer holds {actual} counts but a {width}x{height} frame needs {expected}")]
    EventBufferLength {
        /// `width * height`.
        expected: usize,
        /// Length that was given.
        actual: usize,
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
    },

    /// A real-camera event whose pixel lies outside the sensor.
    #[error("event at ({x}, {y}) lies outside the {width}x{height} sensor")]
    EventOutOfBounds {
        /// Event column.
        x: u32,
        /// Event row.
        y: u32,
        /// Sensor width.
        width: usize,
        /// Sensor height.
        height: usize,
    },

    /// A configuration value outside its valid range.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// Name of the parameter (the field name).
        name: &'static str,
        /// What is wrong with it, including the value found.
        reason: String,
    },

    /// Keypoints and descriptors of different lengths.
    #[error("{keypoints} keypoints but {descriptors} descriptors")]
    FeatureLengthMismatch {
        /// Number of keypoints.
        keypoints: usize,
        /// Number of descriptors.
        descriptors: usize,
    },

    /// Frame stamps that do not increase.
    #[error("timestamps must increase strictly, found {previous_ns} ns followed by {next_ns} ns")]
    NonIncreasingTimestamps {
        /// The earlier frame's stamp.
        previous_ns: i64,
        /// The later frame's stamp.
        next_ns: i64,
    },
}

impl VisionError {
    pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Self {
        Self::InvalidParameter {
            name,
            reason: reason.into(),
        }
    }
}
