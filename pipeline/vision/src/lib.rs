//! `uavcast-vision`: the image-space cues of the pipeline, used by offline
//! labelling (ORB motion to align projected LiDAR tracks, paper section
//! III-D) and by the online estimator (event cues and ORB around the
//! predicted track).
//!
//! - [`events`]: event-camera frames simulated from consecutive grayscale
//!   frames (or taken from a real camera) and their blobs.
//! - [`foreground`]: a per-pixel running background for static cameras
//!   and the pixels that stand out of it (the estimator's acquisition cue).
//! - [`saliency`]: the pixels that stand out of their own neighbourhood in
//!   one frame (acquiring a target that has not moved since the stream began).
//! - [`orb`]: OpenCV-compatible ORB keypoints and descriptors over a scale
//!   pyramid, optionally on a crop; Hamming matching; ORB flow and the 6-D
//!   motion states `X2_ORB`.
//! - [`GrayView`] / [`Rect`]: the borrowed grayscale input and pixel
//!   rectangles; [`VisionError`]: the crate's one error type.
//!
//! The crate is pure: no file, network or clock access; every input is
//! validated and every failure is a [`VisionError`], never a panic.

mod error;
pub mod events;
pub mod foreground;
mod image;
pub mod orb;
pub mod saliency;

pub use error::VisionError;
pub use image::{GrayView, Rect};
