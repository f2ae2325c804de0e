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
//! - [`augment`]: the photometric jitter of stage 1's RGB crops;
//! - [`serving`]: typed inputs/outputs of the per-crop serving graph;
//! - [`hungarian`], [`losses`], [`train`]: stage-wise training;
//! - [`checkpoint`]: parameters as safetensors bytes;
//! - [`export`]: `model.onnx` bytes and the [`export::Manifest`];
//! - [`ort_runtime`]: [`ort_runtime::OrtModel`] and the threaded
//!   [`ort_runtime::InferenceHandle`].
//!
//! The library does no file or network I/O of its own: bytes in, typed values
//! out (ONNX Runtime reads its shared library from a path the caller gives).
//!
//! # Design notes
//!
//! - One definition: [`arch`] is generic over [`graph::Graph`]. Training runs
//!   it eagerly on candle tensors ([`graph::CandleGraph`]); export records the
//!   same calls as ONNX nodes ([`graph::OnnxGraph`]); a test checks ONNX
//!   Runtime against the candle forward (relative difference ~1e−7).
//!   Interpreting the exported graph with `candle_onnx::simple_eval` for
//!   training was measured too: it needs two rewrites (candle's MatMul takes
//!   ≤ 2 batch axes and no broadcast strides; candle-onnx has no
//!   constant-mode Pad — see `graph/onnx/lowering.rs`) and is no faster than
//!   the native backend (both are bound by the same candle kernels), so the
//!   native backend trains and the interpreter is kept for the bench only.
//! - The Mamba encoder is Vim's bidirectional block with Mamba-2's selective
//!   SSM (scalar A per head; Δ, B, C from the input) in the chunked SSD form,
//!   the four streams (2 branches × 2 directions) batched in one set of ops.
//! - Serving graph: one call per crop runs detector, f2, f3 and the motion
//!   head for every query; the caller picks the query (highest
//!   `object_prob`, or the one its tracker gates). The caller also gives
//!   each crop's viewing ray (`pixel_ray`, from its camera calibration):
//!   f3 estimates only the range along it, so the model does not have to
//!   learn the fisheye's inverse (which the coordinate-regressing f3 did
//!   3.5–9.5° wrong on held-out logs).

pub mod arch;
pub mod augment;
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

pub use config::{EncoderKind, ModelConfig, RangeLoss, StageConfig, TrainConfig};
pub use error::{ModelError, Result};
