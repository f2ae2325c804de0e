//! [`CropModel`]: what the online estimator needs of a model — its
//! configuration and one batched call of the serving graph. Implemented by
//! ONNX Runtime ([`OrtModel`]), by the model on its inference thread
//! ([`SharedModel`] over an [`InferenceHandle`]) and by the candle trainer
//! (the reference forward, used while training).

use std::path::Path;
use std::sync::Arc;

use uavcast_model::ModelConfig;
use uavcast_model::export::Manifest;
use uavcast_model::ort_runtime::{InferenceHandle, OrtModel, OrtOptions};
use uavcast_model::serving::{ServingInput, ServingOutput};
use uavcast_model::train::Trainer;

use crate::error::Result;

/// A model the estimator can run on a batch of crops.
pub trait CropModel {
    /// The architecture (crop size, horizons, event scaling).
    fn config(&self) -> &ModelConfig;
    /// Runs every stage on the crops.
    fn run(&mut self, input: &ServingInput) -> Result<ServingOutput>;
}

impl CropModel for OrtModel {
    fn config(&self) -> &ModelConfig {
        OrtModel::config(self)
    }
    fn run(&mut self, input: &ServingInput) -> Result<ServingOutput> {
        Ok(OrtModel::run(self, input)?)
    }
}

impl CropModel for Trainer {
    fn config(&self) -> &ModelConfig {
        Trainer::config(self)
    }
    fn run(&mut self, input: &ServingInput) -> Result<ServingOutput> {
        Ok(self.forward(input)?)
    }
}

impl<T: CropModel + ?Sized> CropModel for &mut T {
    fn config(&self) -> &ModelConfig {
        (**self).config()
    }
    fn run(&mut self, input: &ServingInput) -> Result<ServingOutput> {
        (**self).run(input)
    }
}

impl<T: CropModel + ?Sized> CropModel for Box<T> {
    fn config(&self) -> &ModelConfig {
        (**self).config()
    }
    fn run(&mut self, input: &ServingInput) -> Result<ServingOutput> {
        (**self).run(input)
    }
}

/// A model on its own inference thread, shared by many streams: each call
/// queues the batch and waits for its answer (fails fast when the queue is full).
#[derive(Clone)]
pub struct SharedModel {
    handle: Arc<InferenceHandle>,
    cfg: ModelConfig,
}

impl SharedModel {
    /// Wraps a running handle of a model with configuration `cfg`.
    pub fn new(handle: Arc<InferenceHandle>, cfg: ModelConfig) -> Self {
        Self { handle, cfg }
    }

    /// Moves `model` onto its own thread with `queue_capacity` waiting batches.
    pub fn spawn(model: OrtModel, queue_capacity: usize) -> Result<Self> {
        let cfg = model.config().clone();
        Ok(Self { handle: Arc::new(InferenceHandle::spawn(model, queue_capacity)?), cfg })
    }
}

impl CropModel for SharedModel {
    fn config(&self) -> &ModelConfig {
        &self.cfg
    }
    fn run(&mut self, input: &ServingInput) -> Result<ServingOutput> {
        Ok(self.handle.infer(input.clone())?)
    }
}

/// Loads `model.onnx` bytes with their `manifest.json` text into ONNX
/// Runtime (library at `library`), with `threads` intra-op threads.
pub fn load_ort(library: &Path, onnx: &[u8], manifest_json: &str, threads: usize) -> Result<(OrtModel, Manifest)> {
    let manifest = Manifest::from_json(manifest_json)?;
    let model = OrtModel::load(library, onnx, &manifest, OrtOptions { intra_threads: threads.max(1), spinning: false })?;
    Ok((model, manifest))
}
