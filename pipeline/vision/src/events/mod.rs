//! Event cues: simulated event-camera output from consecutive grayscale
//! frames, real event frames, and the blob statistics other stages use to
//! place detection windows and to measure image motion.
//!
//! - [`EventSimulator`] owns the per-stream log-intensity reference state
//!   and turns each new frame into an [`EventFrame`].
//! - [`EventFrame`] holds signed per-pixel event counts; real event cameras
//!   enter through [`EventFrame::from_counts`] / [`EventFrame::from_events`].
//! - [`EventFrame::blobs`] and [`match_blobs`] group events into connected
//!   blobs (box, size, centroids) and pair them across frames.

mod blobs;
mod contrast;
mod frame;
mod motion;
mod noise;
mod simulator;

pub use blobs::{BlobConfig, EventBlob};
pub use frame::{Event, EventFrame, Polarity};
pub use motion::{BlobMatch, match_blobs};
pub use simulator::{EventConfig, EventSimulator};
