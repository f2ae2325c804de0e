//! Serving through ONNX Runtime: [`OrtModel`] (one session, synchronous) and
//! [`InferenceHandle`] (the session on its own thread, fed by a bounded
//! channel, each request answered through its own reply channel or callback,
//! so an async server never blocks on the model).
//!
//! The runtime library is loaded from a path the caller gives
//! ([`ort::init_from`]); a missing or wrong library is a
//! [`ModelError::OrtLibrary`], never a panic. ONNX Runtime allows one
//! environment per process: the first successful load is shared by every
//! later model.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::thread::JoinHandle;

use ort::environment::Environment;
use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::Tensor;

use crate::arch::{LEGACY_SERVING_INPUTS, RAY_DIM, SERVING_INPUTS, SERVING_OUTPUTS, SHAPE_INPUTS, SHAPE_OUTPUT};
use crate::config::ModelConfig;
use crate::error::{ModelError, Result};
use crate::export::Manifest;
use crate::serving::{ServingInput, ServingOutput};

static ENVIRONMENT: Mutex<Option<(PathBuf, Environment)>> = Mutex::new(None);

/// The process-wide ONNX Runtime environment, loading the library at `library` on first use.
pub fn environment(library: &Path) -> Result<Environment> {
    let mut slot = ENVIRONMENT.lock().map_err(|_| ModelError::Ort("environment lock poisoned".into()))?;
    if let Some((path, env)) = slot.as_ref() {
        if path != library {
            return Err(ModelError::OrtLibrary {
                path: library.to_path_buf(),
                reason: format!("this process already loaded ONNX Runtime from {}", path.display()),
            });
        }
        return Ok(env.clone());
    }
    if !library.is_file() {
        return Err(ModelError::OrtLibrary { path: library.to_path_buf(), reason: "no such file".into() });
    }
    let builder = ort::init_from(library)
        .map_err(|e| ModelError::OrtLibrary { path: library.to_path_buf(), reason: e.to_string() })?;
    let env = builder.with_name("uavcast").with_telemetry(false).build()?;
    *slot = Some((library.to_path_buf(), env.clone()));
    Ok(env)
}

/// Session options.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OrtOptions {
    /// Intra-op threads (the per-frame model is small: 1–2).
    pub intra_threads: usize,
    /// Whether idle intra-op threads spin (lower latency, busy CPU).
    pub spinning: bool,
}

impl Default for OrtOptions {
    fn default() -> Self {
        Self { intra_threads: 1, spinning: false }
    }
}

/// A loaded serving model.
pub struct OrtModel {
    session: Session,
    cfg: ModelConfig,
    /// Exported before stage 3 took `pixel_ray` ([`LEGACY_SERVING_INPUTS`]).
    legacy_inputs: bool,
}

fn builder_err<E: std::fmt::Display>(e: E) -> ModelError {
    ModelError::Ort(e.to_string())
}

impl OrtModel {
    /// Loads `onnx` (as written by [`crate::export::export`]) described by `manifest`.
    pub fn load(library: &Path, onnx: &[u8], manifest: &Manifest, opts: OrtOptions) -> Result<Self> {
        manifest.config.validate()?;
        let env = environment(library)?;
        let mut builder = Session::builder(&env)?
            .with_optimization_level(GraphOptimizationLevel::Level3)
            .map_err(builder_err)?
            .with_intra_threads(opts.intra_threads.max(1))
            .map_err(builder_err)?
            .with_inter_threads(1)
            .map_err(builder_err)?
            .with_intra_op_spinning(opts.spinning)
            .map_err(builder_err)?;
        let session = builder.commit_from_memory(onnx)?;
        let names: Vec<&str> = session.inputs().iter().map(|i| i.name()).collect();
        let legacy_inputs = names == LEGACY_SERVING_INPUTS;
        let expected: Vec<&str> = match manifest.config.shape_head {
            Some(_) => SERVING_INPUTS.iter().chain(&SHAPE_INPUTS).copied().collect(),
            None => SERVING_INPUTS.to_vec(),
        };
        if names != expected && !(legacy_inputs && manifest.config.shape_head.is_none()) {
            return Err(ModelError::Ort(format!("model inputs {names:?}, expected {expected:?} (as its manifest's config says)")));
        }
        Ok(Self { session, cfg: manifest.config.clone(), legacy_inputs })
    }

    /// The architecture this model was exported with.
    pub fn config(&self) -> &ModelConfig {
        &self.cfg
    }

    /// Runs every stage on a batch of crops.
    pub fn run(&mut self, input: &ServingInput) -> Result<ServingOutput> {
        input.validate(&self.cfg)?;
        let (b, s) = (input.batch() as i64, self.cfg.crop_px as i64);
        let rgb = Tensor::from_array((vec![b, 3, s, s], input.rgb.clone()))?;
        let event = Tensor::from_array((vec![b, 1, s, s], input.event.clone()))?;
        let origin = Tensor::from_array((vec![b, 2], input.crop_origin_flat()))?;
        let orb = Tensor::from_array((vec![b, 6], input.x2_orb_flat()))?;
        let time = Tensor::from_array((vec![b, 1], input.track_time_s.clone()))?;
        let shape = input.shape_inputs(&self.cfg);
        let outputs = if self.legacy_inputs {
            self.session.run(ort::inputs![rgb, event, origin, orb, time])?
        } else {
            let ray = Tensor::from_array((vec![b, RAY_DIM as i64], input.pixel_ray_flat()))?;
            match (&self.cfg.shape_head, shape) {
                (Some(h), Some((crop, prior, weight))) => {
                    let crop = Tensor::from_array((vec![b, (h.crop_px * h.crop_px) as i64], crop))?;
                    let prior = Tensor::from_array((vec![b, h.size_classes as i64], prior))?;
                    let weight = Tensor::from_array((vec![b, 1], weight))?;
                    self.session.run(ort::inputs![rgb, event, origin, orb, time, ray, crop, prior, weight])?
                }
                _ => self.session.run(ort::inputs![rgb, event, origin, orb, time, ray])?,
            }
        };
        let mut out = ServingOutput {
            batch: input.batch(),
            queries: self.cfg.num_queries,
            horizons_s: self.cfg.horizons_s.clone(),
            ..Default::default()
        };
        let shape_output = self.cfg.shape_head.as_ref().map(|_| SHAPE_OUTPUT);
        for name in SERVING_OUTPUTS.into_iter().chain(shape_output) {
            let value = outputs.get(name).ok_or_else(|| ModelError::Ort(format!("output `{name}` missing")))?;
            let (_, data) = value.try_extract_tensor::<f32>()?;
            if let Some(slot) = out.field_mut(name) {
                *slot = data.to_vec();
            }
        }
        Ok(out)
    }
}

type Reply = Box<dyn FnOnce(Result<ServingOutput>) + Send>;

struct Job {
    input: ServingInput,
    reply: Reply,
}

/// A reply that has not arrived yet.
pub struct PendingInference(Receiver<Result<ServingOutput>>);

impl PendingInference {
    /// Blocks until the inference thread answers.
    pub fn wait(self) -> Result<ServingOutput> {
        self.0.recv().map_err(|_| ModelError::InferenceStopped)?
    }

    /// The reply if it has arrived.
    pub fn try_take(&self) -> Option<Result<ServingOutput>> {
        self.0.try_recv().ok()
    }
}

/// An [`OrtModel`] running on its own thread.
pub struct InferenceHandle {
    tx: Option<SyncSender<Job>>,
    capacity: usize,
    thread: Option<JoinHandle<()>>,
}

impl InferenceHandle {
    /// Moves `model` to a new thread with a queue of `queue_capacity` waiting requests.
    pub fn spawn(mut model: OrtModel, queue_capacity: usize) -> Result<Self> {
        let capacity = queue_capacity.max(1);
        let (tx, rx) = mpsc::sync_channel::<Job>(capacity);
        let thread = std::thread::Builder::new()
            .name("uavcast-inference".into())
            .spawn(move || {
                while let Ok(job) = rx.recv() {
                    let result = model.run(&job.input);
                    (job.reply)(result);
                }
            })
            .map_err(|e| ModelError::Ort(format!("cannot start the inference thread: {e}")))?;
        Ok(Self { tx: Some(tx), capacity, thread: Some(thread) })
    }

    /// Queues `input`; `reply` is called on the inference thread with the
    /// result (e.g. to complete a tokio oneshot). Fails fast when the queue is full.
    pub fn submit_with<F>(&self, input: ServingInput, reply: F) -> Result<()>
    where
        F: FnOnce(Result<ServingOutput>) + Send + 'static,
    {
        let tx = self.tx.as_ref().ok_or(ModelError::InferenceStopped)?;
        tx.try_send(Job { input, reply: Box::new(reply) }).map_err(|e| match e {
            TrySendError::Full(_) => ModelError::Overloaded { capacity: self.capacity },
            TrySendError::Disconnected(_) => ModelError::InferenceStopped,
        })
    }

    /// Queues `input` and returns a handle to its reply.
    pub fn submit(&self, input: ServingInput) -> Result<PendingInference> {
        let (tx, rx) = mpsc::sync_channel(1);
        self.submit_with(input, move |r| {
            // The caller may have dropped its PendingInference; nothing to do then.
            let _ = tx.send(r);
        })?;
        Ok(PendingInference(rx))
    }

    /// Queues `input` and waits for the answer.
    pub fn infer(&self, input: ServingInput) -> Result<ServingOutput> {
        self.submit(input)?.wait()
    }
}

impl Drop for InferenceHandle {
    fn drop(&mut self) {
        // Closing the channel ends the thread's loop after the queued jobs.
        self.tx.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
