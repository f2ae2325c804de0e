//! uavcast-model: the paper's dual-branch Vision-Mamba detector with its
//! stage-2/3 lifting MLPs and motion head — defined once, trained in Rust
//! (candle), exported to ONNX and served through ONNX Runtime.
//!
//! - [`config`]: architecture and training hyper-parameters;
//! - [`graph`]: the op vocabulary and its two backends (eager candle for
//!   training, ONNX recording for export) — the one definition;
//! - [`arch`]: the architecture (patch embedding, bidirectional Mamba in
//!   chunked SSD form or the transformer ablation, cross-attention fusion,
//!   DETR decoder, f2, f3, motion head);
//! - [`samples`]: what a data builder must provide, and input conventions;
//! - [`hungarian`], [`losses`], [`train`]: stage-wise training;
//! - [`checkpoint`]: parameters as safetensors bytes;
//! - [`export`]: `model.onnx` bytes and the [`export::Manifest`];
//! - [`ort_runtime`]: [`ort_runtime::OrtModel`] and the threaded
//!   [`ort_runtime::InferenceHandle`].
//!
//! The library does no file or network I/O of its own: bytes in, typed values
//! out (ONNX Runtime reads its shared library from a path the caller gives).

pub mod arch;
pub mod checkpoint;
pub mod config;
pub mod error;
pub mod export;
pub mod graph;
pub mod hungarian;
pub mod losses;
pub mod ort_runtime;
pub mod samples;
pub mod serving;
pub mod train;

pub use config::{EncoderKind, ModelConfig, StageConfig, TrainConfig};
pub use error::{ModelError, Result};
