//! Stage-wise training in Rust (candle, CPU): stage 1 the detector (DETR
//! loss), stage 2 f2 (MSE on X2 / X2_ORB), stage 3 f3 (MSE on X3), then the
//! motion head (Gaussian NLL). Each stage optimises only its own parameters
//! (AdamW, linear warm-up then cosine decay, global-norm clipping); batches
//! are drawn by a seeded ChaCha RNG, parameters are seeded by name, so a run
//! is reproducible. Losses come back per step in [`StageReport`]s.

mod stages;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use candle_core::{Device, Tensor, Var, backprop::GradStore};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::arch::{self, RAY_DIM};
use crate::checkpoint;
use crate::config::{ModelConfig, StageConfig, TrainConfig};
use crate::error::{ModelError, Result};
use crate::graph::{CandleGraph, Params};
use crate::samples::{DetectionSample, MotionSample, ShapeSample, Stage2Sample, Stage3Sample, TrainingSet};
use crate::serving::{Forecast, ServingInput, ServingOutput};

/// The training stages, each owning the parameters under its prefix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// Stage 1: `det.*`.
    Detector,
    /// Stage 2: `f2.*`.
    Stage2,
    /// Stage 3: `f3.*`.
    Stage3,
    /// Motion head: `motion.*`.
    Motion,
    /// The shape head: `shape.*`.
    Shape,
}

impl Stage {
    /// Parameter-name prefix of the stage.
    pub fn prefix(self) -> &'static str {
        match self {
            Stage::Detector => "det.",
            Stage::Stage2 => "f2.",
            Stage::Stage3 => "f3.",
            Stage::Motion => "motion.",
            Stage::Shape => "shape.",
        }
    }

    fn label(self) -> &'static str {
        match self {
            Stage::Detector => "detector",
            Stage::Stage2 => "stage2",
            Stage::Stage3 => "stage3",
            Stage::Motion => "motion",
            Stage::Shape => "shape",
        }
    }
}

/// Loss curve and timing of one stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageReport {
    /// Which stage.
    pub stage: Stage,
    /// Training samples available (rows, for the motion head: sample × future).
    pub samples: usize,
    /// Total loss per optimiser step.
    pub loss: Vec<f32>,
    /// Named loss components per step (e.g. `ce`, `l1`, `giou`).
    pub components: Vec<(String, Vec<f32>)>,
    /// Wall time of the stage, seconds.
    pub seconds: f64,
    /// Mean wall time of one optimiser step, milliseconds.
    pub step_ms: f64,
}

/// Reports of every stage that ran.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainReport {
    /// In training order.
    pub stages: Vec<StageReport>,
}

/// Loss of one batch: the total and its named components.
pub(crate) struct BatchLoss {
    pub total: Tensor,
    pub components: Vec<(&'static str, f32)>,
}

/// Owns the parameters and trains them.
pub struct Trainer {
    cfg: ModelConfig,
    train: TrainConfig,
    params: Params,
    stop: Option<Arc<AtomicBool>>,
}

impl Trainer {
    /// Fresh parameters (seeded by `train.seed`) for `cfg`.
    pub fn new(cfg: ModelConfig, train: TrainConfig) -> Result<Self> {
        cfg.validate()?;
        train.validate()?;
        let mut t = Self { params: Params::new(train.seed), cfg, train, stop: None };
        t.materialise()?;
        Ok(t)
    }

    /// Continues from a checkpoint written by [`Trainer::checkpoint`].
    pub fn from_checkpoint(bytes: &[u8], train: TrainConfig) -> Result<Self> {
        train.validate()?;
        let (cfg, params) = checkpoint::load(bytes)?;
        let mut t = Self { cfg, train, params, stop: None };
        t.materialise()?; // fails if a stored shape disagrees with the config
        Ok(t)
    }

    /// A flag checked before every optimiser step: once set, the running
    /// stage ends with [`ModelError::Stopped`] (a cancelled job stops within
    /// one step, not at the end of the stage).
    pub fn set_stop_flag(&mut self, flag: Arc<AtomicBool>) {
        self.stop = Some(flag);
    }

    /// An independent copy of the model as it stands (its checkpoint read
    /// back: the same bytes), for the serving forward on another thread.
    /// It has no stop flag.
    pub fn copy_for_inference(&self) -> Result<Self> {
        Self::from_checkpoint(&self.checkpoint()?, self.train.clone())
    }

    /// The architecture.
    pub fn config(&self) -> &ModelConfig {
        &self.cfg
    }

    /// The training hyper-parameters.
    pub fn train_config(&self) -> &TrainConfig {
        &self.train
    }

    /// Current parameters and buffers.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Safetensors bytes of every parameter and buffer (see [`crate::checkpoint`]).
    pub fn checkpoint(&self) -> Result<Vec<u8>> {
        checkpoint::save(&self.cfg, &self.params)
    }

    /// Creates every parameter and buffer by tracing the serving graph once.
    fn materialise(&mut self) -> Result<()> {
        let input = ServingInput {
            rgb: vec![0.0; 3 * self.cfg.crop_px * self.cfg.crop_px],
            event: vec![0.0; self.cfg.crop_px * self.cfg.crop_px],
            crop_origin_px: vec![[0.0; 2]],
            x2_orb: vec![[0.0; 6]],
            track_time_s: vec![0.0],
            pixel_ray: vec![crate::serving::NEUTRAL_RAY],
            ..Default::default()
        };
        self.forward(&input).map(|_| ())
    }

    /// The serving graph evaluated in candle (the reference ONNX Runtime must match).
    pub fn forward(&mut self, input: &ServingInput) -> Result<ServingOutput> {
        input.validate(&self.cfg)?;
        let (b, s) = (input.batch(), self.cfg.crop_px);
        let cpu = &Device::Cpu;
        let rgb = Tensor::from_slice(&input.rgb, (b, 3, s, s), cpu)?;
        let event = Tensor::from_slice(&input.event, (b, 1, s, s), cpu)?;
        let origin = Tensor::from_slice(&input.crop_origin_flat(), (b, 2), cpu)?;
        let orb = Tensor::from_slice(&input.x2_orb_flat(), (b, 6), cpu)?;
        let time = Tensor::from_slice(&input.track_time_s, (b, 1), cpu)?;
        let ray = Tensor::from_slice(&input.pixel_ray_flat(), (b, RAY_DIM), cpu)?;
        let shape = match (&self.cfg.shape_head, input.shape_inputs(&self.cfg)) {
            (Some(h), Some((crop, prior, weight))) => Some((
                Tensor::from_vec(crop, (b, h.crop_px * h.crop_px), cpu)?,
                Tensor::from_vec(prior, (b, h.size_classes), cpu)?,
                Tensor::from_vec(weight, (b, 1), cpu)?,
            )),
            _ => None,
        };
        let shape_in = shape.as_ref().map(|(crop, size_prior, weight)| arch::ShapeInputs { crop, size_prior, weight });
        let mut g = CandleGraph::inference(&mut self.params);
        let o = arch::serving(&mut g, &self.cfg, &rgb, &event, &origin, &orb, &time, &ray, shape_in)?;
        let flat = |t: &Tensor| -> Result<Vec<f32>> { Ok(t.flatten_all()?.to_vec1::<f32>()?) };
        Ok(ServingOutput {
            batch: b,
            queries: self.cfg.num_queries,
            horizons_s: self.cfg.horizons_s.clone(),
            class_logits: flat(&o.class_logits)?,
            boxes: flat(&o.boxes)?,
            object_prob: flat(&o.object_prob)?,
            x2: flat(&o.x2)?,
            x3: flat(&o.x3)?,
            future_position_m: flat(&o.future_position_m)?,
            future_sigma_m: flat(&o.future_sigma_m)?,
            shape_logits: o.shape_logits.as_ref().map(flat).transpose()?.unwrap_or_default(),
        })
    }

    /// f2 alone: X2 from a box centre (pixels) and X2_ORB — what a data
    /// builder feeds stage 3 with.
    pub fn predict_x2(&mut self, centre_px: [f32; 2], x2_orb: [f32; 6]) -> Result<[f32; 6]> {
        let c = Tensor::from_slice(&centre_px, (1, 2), &Device::Cpu)?;
        let o = Tensor::from_slice(&x2_orb, (1, 6), &Device::Cpu)?;
        let mut g = CandleGraph::inference(&mut self.params);
        let y = arch::heads::f2(&mut g, &self.cfg, &c, &o)?.flatten_all()?.to_vec1::<f32>()?;
        Ok(std::array::from_fn(|i| y[i]))
    }

    /// f3 alone: X3 from X2, box size (pixels), class probabilities and the
    /// viewing ray at a reference pixel.
    pub fn predict_x3(&mut self, x2: [f32; 6], box_size_px: [f32; 2], class_prob: &[f32], pixel_ray: &[f32; RAY_DIM]) -> Result<[f32; 9]> {
        let c1 = self.cfg.num_classes + 1;
        if class_prob.len() != c1 {
            return Err(ModelError::InputSize { what: "class_prob".into(), expected: c1, actual: class_prob.len() });
        }
        let a = Tensor::from_slice(&x2, (1, 6), &Device::Cpu)?;
        let s = Tensor::from_slice(&box_size_px, (1, 2), &Device::Cpu)?;
        let p = Tensor::from_slice(class_prob, (1, c1), &Device::Cpu)?;
        let r = Tensor::from_slice(pixel_ray, (1, RAY_DIM), &Device::Cpu)?;
        let mut g = CandleGraph::inference(&mut self.params);
        let y = arch::heads::f3(&mut g, &self.cfg, &a, &s, &p, &r)?.x3.flatten_all()?.to_vec1::<f32>()?;
        Ok(std::array::from_fn(|i| y[i]))
    }

    /// Sets the per-horizon σ calibration (`motion.sigma_scale`, one factor
    /// per configured horizon, each finite and positive).
    pub fn set_sigma_scale(&mut self, scale: &[f32]) -> Result<()> {
        let k = self.cfg.horizons_s.len();
        if scale.len() != k || scale.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(ModelError::InvalidConfig(format!("sigma scale needs {k} positive factors, got {scale:?}")));
        }
        self.params.set_buffer("motion.sigma_scale", scale, &[k])
    }

    /// Sets how the online estimator weighs the motion head against the
    /// constant-velocity forecast ([`ModelConfig::forecast_head_weight`]).
    pub fn set_forecast_head_weight(&mut self, weight: Option<Vec<f32>>) -> Result<()> {
        let cfg = ModelConfig { forecast_head_weight: weight, ..self.cfg.clone() };
        cfg.validate()?;
        self.cfg = cfg;
        Ok(())
    }

    /// Records the training camera's angular resolution
    /// ([`ModelConfig::training_rad_per_px`]).
    pub fn set_training_rad_per_px(&mut self, rad_per_px: Option<f64>) -> Result<()> {
        let cfg = ModelConfig { training_rad_per_px: rad_per_px, ..self.cfg.clone() };
        cfg.validate()?;
        self.cfg = cfg;
        Ok(())
    }

    /// The per-horizon σ calibration (ones before [`Trainer::set_sigma_scale`]).
    pub fn sigma_scale(&self) -> Vec<f32> {
        self.params
            .get("motion.sigma_scale")
            .and_then(|t| t.to_vec1::<f32>().ok())
            .unwrap_or_else(|| vec![1.0; self.cfg.horizons_s.len()])
    }

    /// The motion head alone at the configured horizons (σ calibrated).
    pub fn forecast(&mut self, x3: &[f32; 9], x2: &[f32; 6], x2_orb: &[f32; 6], track_time_s: f32) -> Result<Vec<Forecast>> {
        let k = self.cfg.horizons_s.len();
        let cpu = &Device::Cpu;
        let h = Tensor::from_slice(&self.cfg.horizons_s, (k, 1), cpu)?;
        let (a, b, c) = (Tensor::from_slice(x3, (1, 9), cpu)?, Tensor::from_slice(x2, (1, 6), cpu)?, Tensor::from_slice(x2_orb, (1, 6), cpu)?);
        let t = Tensor::from_slice(&[track_time_s], (1, 1), cpu)?;
        let mut g = CandleGraph::inference(&mut self.params);
        let mo = arch::heads::motion_head(&mut g, &self.cfg, &a, &b, &c, &t, &h)?;
        let pos = mo.position_m.flatten_all()?.to_vec1::<f32>()?;
        let mut sig = mo.sigma_m.flatten_all()?.to_vec1::<f32>()?;
        if let Some(scale) = self.params.get("motion.sigma_scale").and_then(|t| t.to_vec1::<f32>().ok()) {
            sig.iter_mut().zip(scale).for_each(|(s, c)| *s *= c);
        }
        Ok((0..k)
            .map(|i| Forecast { horizon_s: self.cfg.horizons_s[i], position_m: [pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]], sigma_m: sig[i] })
            .collect())
    }

    /// Trains every stage that has samples, in order.
    pub fn train_all(&mut self, set: &TrainingSet) -> Result<TrainReport> {
        let mut r = TrainReport::default();
        if !set.detection.is_empty() {
            r.stages.push(self.train_detector(&set.detection)?);
        }
        if !set.stage2.is_empty() {
            r.stages.push(self.train_stage2(&set.stage2)?);
        }
        if !set.stage3.is_empty() {
            r.stages.push(self.train_stage3(&set.stage3)?);
        }
        if !set.motion.is_empty() {
            r.stages.push(self.train_motion(&set.motion)?);
        }
        if !set.shape.is_empty() && self.cfg.shape_head.is_some() {
            r.stages.push(self.train_shape(&set.shape)?);
        }
        Ok(r)
    }

    /// Stage 1: DETR loss on crop pairs and boxes.
    pub fn train_detector(&mut self, samples: &[DetectionSample]) -> Result<StageReport> {
        for s in samples {
            s.validate(&self.cfg)?;
        }
        let (cfg, tc) = (self.cfg.clone(), self.train.clone());
        let sc = tc.detector.clone();
        // The jitter's own stream, so that batches are drawn as without it.
        let mut jitter_rng = ChaCha8Rng::seed_from_u64(tc.seed ^ crate::graph::fnv1a(b"photometric jitter"));
        self.run(Stage::Detector, &sc, samples.len(), |params, idx| {
            stages::detector_loss(params, &cfg, &tc, samples, idx, &mut jitter_rng)
        })
    }

    /// Stage 2: f2 on box centres and X2_ORB against X2 (fits its feature statistics first).
    pub fn train_stage2(&mut self, samples: &[Stage2Sample]) -> Result<StageReport> {
        stages::fit_stage2(&mut self.params, samples)?;
        let (cfg, tc) = (self.cfg.clone(), self.train.clone());
        let sc = tc.stage2.clone();
        self.run(Stage::Stage2, &sc, samples.len(), |params, idx| {
            stages::stage2_loss(params, &cfg, &tc, samples, idx)
        })
    }

    /// Stage 3: f3 on X2, box size and class probabilities against X3.
    pub fn train_stage3(&mut self, samples: &[Stage3Sample]) -> Result<StageReport> {
        stages::fit_stage3(&mut self.params, &self.cfg, &self.train, samples)?;
        let (cfg, tc) = (self.cfg.clone(), self.train.clone());
        let sc = tc.stage3.clone();
        self.run(Stage::Stage3, &sc, samples.len(), |params, idx| stages::stage3_loss(params, &cfg, &tc, samples, idx))
    }

    /// Motion head: Gaussian NLL of future positions.
    pub fn train_motion(&mut self, samples: &[MotionSample]) -> Result<StageReport> {
        let rows = stages::motion_rows(samples)?;
        stages::fit_motion(&mut self.params, &rows)?;
        let cfg = self.cfg.clone();
        let sc = self.train.motion.clone();
        self.run(Stage::Motion, &sc, rows.len(), |params, idx| stages::motion_loss(params, &cfg, &rows, idx))
    }

    /// The shape head: weighted cross-entropy of the size class (samples of
    /// weight 0 are left out).
    pub fn train_shape(&mut self, samples: &[ShapeSample]) -> Result<StageReport> {
        let head = self.cfg.shape_head.clone().ok_or_else(|| ModelError::InvalidConfig("this model has no shape head".into()))?;
        let p2 = head.crop_px * head.crop_px;
        if let Some(s) = samples.iter().find(|s| s.crop.len() != p2 || s.size_class >= head.size_classes || !(s.weight.is_finite() && s.weight >= 0.0)) {
            return Err(ModelError::InvalidConfig(format!(
                "shape sample with {} crop values (expected {p2}), class {} (of {}), weight {}",
                s.crop.len(),
                s.size_class,
                head.size_classes,
                s.weight
            )));
        }
        let kept: Vec<usize> = (0..samples.len()).filter(|&i| samples[i].weight > 0.0).collect();
        let (cfg, tc) = (self.cfg.clone(), self.train.clone());
        let sc = tc.shape.clone();
        self.run(Stage::Shape, &sc, kept.len(), |params, idx| {
            let idx: Vec<usize> = idx.iter().map(|&i| kept[i]).collect();
            stages::shape_loss(params, &cfg, samples, &idx)
        })
    }

    /// The shape head alone: size-class logits of one [`crate::samples::shape_crop`].
    pub fn predict_shape(&mut self, crop: &[f32]) -> Result<Vec<f32>> {
        let head = self.cfg.shape_head.clone().ok_or_else(|| ModelError::InvalidConfig("this model has no shape head".into()))?;
        let p2 = head.crop_px * head.crop_px;
        if crop.len() != p2 {
            return Err(ModelError::InputSize { what: "shape crop".into(), expected: p2, actual: crop.len() });
        }
        let c = Tensor::from_slice(crop, (1, p2), &Device::Cpu)?;
        let mut g = CandleGraph::inference(&mut self.params);
        Ok(arch::shape::shape_logits(&mut g, &head, &c)?.flatten_all()?.to_vec1::<f32>()?)
    }

    /// The optimisation loop shared by all stages.
    fn run<F>(&mut self, stage: Stage, sc: &StageConfig, n: usize, mut batch_loss: F) -> Result<StageReport>
    where
        F: FnMut(&mut Params, &[usize]) -> Result<BatchLoss>,
    {
        if n == 0 {
            return Err(ModelError::NoSamples(stage.label()));
        }
        let named = self.params.vars_with_prefix(stage.prefix());
        let vars: Vec<Var> = named.iter().map(|(_, v)| v.clone()).collect();
        // Decoupled weight decay on weight matrices only; norms, biases,
        // embeddings, queries and the SSM's A, Δ bias and D are not decayed
        // (as in Mamba and DETR).
        let (decayed, plain): (Vec<_>, Vec<_>) = named.into_iter().partition(|(n, _)| decays(n));
        let lr = sc.learning_rate;
        let mut opts = [
            AdamW::new(decayed.into_iter().map(|(_, v)| v).collect(), ParamsAdamW { lr, weight_decay: sc.weight_decay, ..Default::default() })?,
            AdamW::new(plain.into_iter().map(|(_, v)| v).collect(), ParamsAdamW { lr, weight_decay: 0.0, ..Default::default() })?,
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(self.train.seed ^ crate::graph::fnv1a(stage.label().as_bytes()));
        let mut order: Vec<usize> = Vec::new();
        let mut report = StageReport {
            stage,
            samples: n,
            loss: Vec::with_capacity(sc.steps),
            components: Vec::new(),
            seconds: 0.0,
            step_ms: 0.0,
        };
        let start = Instant::now();
        for step in 0..sc.steps {
            if self.stop.as_ref().is_some_and(|f| f.load(Ordering::Relaxed)) {
                return Err(ModelError::Stopped { stage: stage.label(), step });
            }
            let mut idx = Vec::with_capacity(sc.batch_size);
            while idx.len() < sc.batch_size.min(n) {
                if order.is_empty() {
                    order = (0..n).collect();
                    order.shuffle(&mut rng);
                }
                idx.push(order.pop().unwrap_or(0));
            }
            for o in &mut opts {
                o.set_learning_rate(schedule(sc, step));
            }
            let bl = batch_loss(&mut self.params, &idx)?;
            let loss = bl.total.to_scalar::<f32>()?;
            if !loss.is_finite() {
                return Err(ModelError::Diverged { stage: stage.label(), step, loss });
            }
            let mut grads = bl.total.backward()?;
            clip(&mut grads, &vars, sc.grad_clip_norm)?;
            for o in &mut opts {
                o.step(&grads)?;
            }
            report.loss.push(loss);
            for (name, v) in bl.components {
                match report.components.iter_mut().find(|(n, _)| n == name) {
                    Some((_, series)) => series.push(v),
                    None => report.components.push((name.to_string(), vec![v])),
                }
            }
        }
        report.seconds = start.elapsed().as_secs_f64();
        report.step_ms = 1e3 * report.seconds / sc.steps.max(1) as f64;
        Ok(report)
    }
}

/// Whether a parameter gets weight decay: the weight matrices of linear layers and the convolution.
fn decays(name: &str) -> bool {
    name.ends_with(".w") || name.contains(".w_")
}

/// Learning rate at `step`: linear warm-up, then cosine decay to 10 %.
fn schedule(sc: &StageConfig, step: usize) -> f64 {
    let lr = sc.learning_rate;
    if step < sc.warmup_steps {
        return lr * (step + 1) as f64 / sc.warmup_steps as f64;
    }
    let span = sc.steps.saturating_sub(sc.warmup_steps).max(1) as f64;
    let p = (step - sc.warmup_steps) as f64 / span;
    lr * (0.1 + 0.9 * 0.5 * (1.0 + (std::f64::consts::PI * p).cos()))
}

/// Scales the stage's gradients so their global L2 norm is at most `max_norm`.
fn clip(grads: &mut GradStore, vars: &[Var], max_norm: f32) -> Result<()> {
    if max_norm <= 0.0 {
        return Ok(());
    }
    let mut sq = 0.0f32;
    for v in vars {
        if let Some(g) = grads.get(v.as_tensor()) {
            sq += g.sqr()?.sum_all()?.to_scalar::<f32>()?;
        }
    }
    let norm = sq.sqrt();
    if norm > max_norm {
        let scale = f64::from(max_norm / norm);
        for v in vars {
            if let Some(g) = grads.get(v.as_tensor()) {
                let scaled = (g * scale)?;
                grads.insert(v.as_tensor(), scaled);
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
