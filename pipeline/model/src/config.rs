//! [`ModelConfig`]: every architecture size, with validation, and
//! [`TrainConfig`]: every optimisation hyper-parameter.
//!
//! Input conventions (see also [`crate::samples`]):
//! - the RGB crop is `crop_px × crop_px` full-resolution pixels, channel-first,
//!   each value `u8 / 127.5 − 1` (so in `[−1, 1]`);
//! - the event crop is the same window of the event frame (signed per-pixel
//!   event counts), each value `clamp(count / event_count_scale, −1, 1)`;
//! - boxes are `(cx, cy, w, h)` normalised to the crop (`0..1`, origin at the
//!   crop's top-left pixel corner, x to the right, y down).

use serde::{Deserialize, Serialize};

pub use crate::augment::PhotometricJitter;
use crate::error::{ModelError, Result};

/// Which sequence mixer each branch's encoder uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EncoderKind {
    /// Bidirectional Vision-Mamba blocks (selective state-space, chunked SSD form).
    Mamba,
    /// Standard pre-norm self-attention blocks (the ablation).
    TransformerEncoder,
}

/// Architecture sizes. One value of this type fully determines the graph
/// (all but `forecast_head_weight`, which the σ calibration fits for the
/// online estimator).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Sequence mixer of the two encoders.
    pub encoder: EncoderKind,
    /// Side of the square detector crop, full-resolution pixels.
    pub crop_px: usize,
    /// Side of one square patch, pixels (`crop_px` must be a multiple).
    pub patch_px: usize,
    /// Token width D.
    pub dim: usize,
    /// Encoder blocks per branch.
    pub depth: usize,
    /// Mamba: inner width E = `expand · dim`.
    pub mamba_expand: usize,
    /// Mamba: width of one SSD head (E must be a multiple); heads share B and C.
    pub mamba_head_dim: usize,
    /// Mamba: state size N of the selective SSM.
    pub mamba_state: usize,
    /// Mamba: kernel length of the causal depthwise convolution.
    pub mamba_conv_kernel: usize,
    /// Mamba: SSD chunk length (the sequence is zero-padded, with Δ = 0, to a multiple).
    pub ssd_chunk: usize,
    /// Attention heads (transformer encoder, cross-attention, decoder).
    pub attn_heads: usize,
    /// Hidden width of every token MLP, as a multiple of `dim`.
    pub mlp_ratio: usize,
    /// DETR decoder layers.
    pub decoder_layers: usize,
    /// DETR object queries M.
    pub num_queries: usize,
    /// Object classes C (the class head has C + 1 logits; the last is "no
    /// object"): the drone's size classes, by day and at night when there
    /// are twice as many (see the estimator's data set).
    pub num_classes: usize,
    /// Stage-2 MLP f2 hidden widths (paper: L6 → R → L128 → R → L6).
    pub f2_hidden: Vec<usize>,
    /// Stage-3 MLP f3 hidden widths (paper: L128 → R → L64 → R → L9).
    pub f3_hidden: Vec<usize>,
    /// The size law's hidden widths: `Some` gives f3 a second MLP that
    /// predicts `ln r + ln α` from the box's angular size α and the class
    /// probabilities alone (f3's main MLP then predicts only the range
    /// rates); `None` (manifests written before it) predicts all three from
    /// every input. See [`crate::arch::heads::f3`].
    #[serde(default)]
    pub f3_size_law_hidden: Option<Vec<usize>>,
    /// The shape head: `Some` adds a classifier of the drone's airframe
    /// size class from a size-normalised grey crop, whose evidence the
    /// online estimator accumulates along a track and feeds back as the
    /// size class f3's size law reads ([`crate::arch::shape`]); `None`
    /// (manifests written before it) leaves f3 the detector's class.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape_head: Option<ShapeHeadConfig>,
    /// Motion head hidden widths.
    pub motion_hidden: Vec<usize>,
    /// Forecast horizons baked into the serving graph, seconds.
    pub horizons_s: Vec<f32>,
    /// Not part of the graph: per horizon, the weight `w` the online
    /// estimator gives the motion head's displacement against the position
    /// filter's constant-velocity one (`w · d_head + (1 − w) · v · h`),
    /// fitted by least squares with the σ calibration on held-out logs
    /// against later pseudo-labels; `None` (manifests written before it,
    /// or no calibration) is the head alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forecast_head_weight: Option<Vec<f32>>,
    /// Not part of the graph: the angular resolution of the camera the
    /// training logs were recorded with, radians per pixel at its principal
    /// point (the median over the training logs). The online estimator
    /// serves a camera of another resolution through a canonical camera at
    /// this one (`uavcast_estimator::optics`); `None` (manifests written
    /// before it) serves every camera at its own pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training_rad_per_px: Option<f64>,
    /// Event count that maps to ±1 at the event-branch input.
    pub event_count_scale: f32,
    /// Feed event cues to the event branch; `false` (the `no-events`
    /// ablation) feeds it zeros in training and serving alike.
    #[serde(default = "yes")]
    pub use_events: bool,
    /// LayerNorm epsilon.
    pub norm_eps: f32,
}

/// The shape head's sizes ([`crate::arch::shape`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeHeadConfig {
    /// Side of the size-normalised grey crop, pixels
    /// ([`crate::samples::shape_crop`]).
    pub crop_px: usize,
    /// The crop's window is this many box sides across, about the box centre.
    pub context: f32,
    /// Hidden widths of its MLP.
    pub hidden: Vec<usize>,
    /// Airframe size classes S: the detector's classes are S sizes × L
    /// lights, class `size + S · light` (`num_classes` a multiple of S).
    pub size_classes: usize,
    /// Cut the crop again about the target's own contrast (see
    /// [`crate::samples::shape_crop`]; absent in manifests before it: no).
    #[serde(default)]
    pub reframe: bool,
}

impl ShapeHeadConfig {
    /// The measured experiment's sizes: a 16 × 16 crop of a window three
    /// box sides across, one hidden layer of 64, two size classes.
    pub fn standard() -> Self {
        Self { crop_px: 16, context: 3.0, hidden: vec![64], size_classes: 2, reframe: true }
    }
}

impl Default for ModelConfig {
    /// The serving default, sized by the measurements of
    /// `UAVCAST_BENCH_SIZING=1 cargo bench -p uavcast-model` on the 2-core
    /// machine: a 48 × 48 full-resolution crop in 6-px patches (64 tokens +
    /// class token, SSD chunks of 16), D = 64, 2 bidirectional Mamba blocks
    /// per branch (E = 128, two SSD heads of 64, N = 16), ~0.34 M
    /// parameters: ~2 ms per crop in ONNX Runtime (one thread) against 11 ms
    /// for the earlier 64-px / 4-px-patch / depth-4 encoder, and a detector
    /// training step of 8 crops 4× cheaper (1.2 s vs 5.1 s with candle's
    /// default threading; ~0.27 s with one candle thread, which `uavcast
    /// train` sets). Two object queries: a crop holds at most one drone, and
    /// with six the class head had not separated drone from background
    /// after 600 steps (class CE 0.48 → 0.53; with two 0.51 → 0.17, best
    /// query within 8 px on 68 / 90 % of held-out crops vs 65 / 79 %;
    /// `examples/detector_lab`).
    fn default() -> Self {
        Self {
            encoder: EncoderKind::Mamba,
            crop_px: 48,
            patch_px: 6,
            dim: 64,
            depth: 2,
            mamba_expand: 2,
            mamba_head_dim: 64,
            mamba_state: 16,
            mamba_conv_kernel: 4,
            ssd_chunk: 16,
            attn_heads: 4,
            mlp_ratio: 2,
            decoder_layers: 2,
            num_queries: 2,
            // Two airframe size classes (the data set's label-free
            // `size_class_bounds_m`: small quadcopters and large ones), each
            // by day and at night (`night_below_grey`).
            num_classes: 4,
            f2_hidden: vec![6, 128],
            f3_hidden: vec![128, 64],
            // Measured on ten unseen flights (pipeline/estimator/RESULTS.md,
            // session 6): with every input, f3's ranges of correctly
            // detected drones were 1.6–2.6× too far at 9–15 m and 0.5–0.8×
            // at 35–48 m although the detector's boxes were within 0.9–1.13
            // of the true size; its MLP also saw where in the image, and
            // how fast, the training flights were. With the size law, range
            // RMSE there fell on 8 of the 10 logs (s205 4.2 → 0.9 m, s202
            // 9.4 → 4.7 m).
            f3_size_law_hidden: Some(vec![32]),
            // Off: measured (pipeline/estimator/RESULTS.md, session 9).
            // Model J (this recipe with a shape head, crop not reframed)
            // fixed the far m300s (s214 15.3 → 2.2 m, s218 17.0 → 4.8 m on
            // correct detections) but misclassed others (s208 9.9 → 13.9,
            // s209 5.4 → 12.4 m): E0s 9.30 → 11.62 m on s201–s210; model K
            // (`ShapeHeadConfig::standard`, reframed) 12.34 m there.
            shape_head: None,
            motion_hidden: vec![128, 128],
            horizons_s: vec![1.0, 2.0, 3.0, 4.0, 5.0],
            forecast_head_weight: None,
            training_rad_per_px: None,
            event_count_scale: 4.0,
            use_events: true,
            norm_eps: 1e-5,
        }
    }
}

fn yes() -> bool {
    true
}

impl ModelConfig {
    /// A very small configuration for tests: 16 × 16 crop, 4-px patches, D = 16.
    pub fn tiny(encoder: EncoderKind) -> Self {
        Self {
            encoder,
            crop_px: 16,
            patch_px: 4,
            dim: 16,
            depth: 1,
            mamba_expand: 2,
            mamba_head_dim: 8,
            mamba_state: 4,
            mamba_conv_kernel: 3,
            ssd_chunk: 8,
            attn_heads: 2,
            mlp_ratio: 2,
            decoder_layers: 1,
            num_queries: 3,
            num_classes: 1,
            f2_hidden: vec![16, 16],
            f3_hidden: vec![16, 16],
            f3_size_law_hidden: Some(vec![8]),
            shape_head: None,
            motion_hidden: vec![16, 16],
            horizons_s: vec![1.0, 2.0, 3.0, 4.0, 5.0],
            forecast_head_weight: None,
            training_rad_per_px: None,
            event_count_scale: 4.0,
            use_events: true,
            norm_eps: 1e-5,
        }
    }

    /// Patches per side.
    pub fn grid(&self) -> usize {
        self.crop_px / self.patch_px
    }

    /// Tokens per branch including the class token: J + 1.
    pub fn tokens(&self) -> usize {
        self.grid() * self.grid() + 1
    }

    /// Sequence length inside the Mamba encoder: `tokens()` rounded up to a
    /// multiple of `ssd_chunk` (the transformer encoder does not pad).
    pub fn padded_tokens(&self) -> usize {
        match self.encoder {
            EncoderKind::Mamba => self.tokens().div_ceil(self.ssd_chunk) * self.ssd_chunk,
            EncoderKind::TransformerEncoder => self.tokens(),
        }
    }

    /// Mamba inner width E.
    pub fn mamba_inner(&self) -> usize {
        self.mamba_expand * self.dim
    }

    /// Number of SSD heads H = E / head_dim.
    pub fn mamba_heads(&self) -> usize {
        self.mamba_inner() / self.mamba_head_dim.max(1)
    }

    /// Checks every size and relation; call before building anything.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(ModelError::InvalidConfig(m));
        let positive = [
            ("crop_px", self.crop_px),
            ("patch_px", self.patch_px),
            ("dim", self.dim),
            ("depth", self.depth),
            ("mamba_expand", self.mamba_expand),
            ("mamba_head_dim", self.mamba_head_dim),
            ("mamba_state", self.mamba_state),
            ("mamba_conv_kernel", self.mamba_conv_kernel),
            ("ssd_chunk", self.ssd_chunk),
            ("attn_heads", self.attn_heads),
            ("mlp_ratio", self.mlp_ratio),
            ("decoder_layers", self.decoder_layers),
            ("num_queries", self.num_queries),
            ("num_classes", self.num_classes),
        ];
        for (name, v) in positive {
            if v == 0 {
                return bad(format!("{name} must be positive, got 0"));
            }
        }
        if !self.crop_px.is_multiple_of(self.patch_px) {
            return bad(format!(
                "crop_px ({}) must be a multiple of patch_px ({})",
                self.crop_px, self.patch_px
            ));
        }
        if !self.mamba_inner().is_multiple_of(self.mamba_head_dim) {
            return bad(format!(
                "mamba inner width {} (expand {} × dim {}) must be a multiple of mamba_head_dim {}",
                self.mamba_inner(),
                self.mamba_expand,
                self.dim,
                self.mamba_head_dim
            ));
        }
        if !self.dim.is_multiple_of(self.attn_heads) {
            return bad(format!(
                "dim ({}) must be a multiple of attn_heads ({})",
                self.dim, self.attn_heads
            ));
        }
        for (name, h) in [
            ("f2_hidden", &self.f2_hidden),
            ("f3_hidden", &self.f3_hidden),
            ("motion_hidden", &self.motion_hidden),
        ]
        .into_iter()
        .chain(self.f3_size_law_hidden.as_ref().map(|h| ("f3_size_law_hidden", h)))
        {
            if h.is_empty() || h.contains(&0) {
                return bad(format!("{name} must list positive widths, got {h:?}"));
            }
        }
        if let Some(h) = &self.shape_head {
            if h.crop_px < 4 || h.size_classes == 0 || !self.num_classes.is_multiple_of(h.size_classes) {
                return bad(format!(
                    "shape_head needs crop_px ≥ 4 and size_classes dividing num_classes ({}), got crop_px {} size_classes {}",
                    self.num_classes, h.crop_px, h.size_classes
                ));
            }
            if !(h.context.is_finite() && h.context >= 1.0) || h.hidden.is_empty() || h.hidden.contains(&0) {
                return bad(format!("shape_head needs context ≥ 1 and positive hidden widths, got {} / {:?}", h.context, h.hidden));
            }
        }
        if self.horizons_s.is_empty() || self.horizons_s.iter().any(|h| !(h.is_finite() && *h > 0.0)) {
            return bad(format!("horizons_s must be positive seconds, got {:?}", self.horizons_s));
        }
        if let Some(w) = &self.forecast_head_weight
            && (w.len() != self.horizons_s.len() || w.iter().any(|v| !(0.0..=1.0).contains(v)))
        {
            return bad(format!("forecast_head_weight needs one weight in [0, 1] per horizon ({}), got {w:?}", self.horizons_s.len()));
        }
        if !(self.event_count_scale.is_finite() && self.event_count_scale > 0.0) {
            return bad(format!("event_count_scale must be positive, got {}", self.event_count_scale));
        }
        if !(self.norm_eps.is_finite() && self.norm_eps > 0.0) {
            return bad(format!("norm_eps must be positive, got {}", self.norm_eps));
        }
        if let Some(r) = self.training_rad_per_px
            && !(r.is_finite() && r > 0.0 && r < 1.0)
        {
            return bad(format!("training_rad_per_px must be in (0, 1) radians per pixel, got {r}"));
        }
        Ok(())
    }
}

/// Optimisation hyper-parameters of one training stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageConfig {
    /// Optimiser steps.
    pub steps: usize,
    /// Samples per step.
    pub batch_size: usize,
    /// AdamW learning rate.
    pub learning_rate: f64,
    /// AdamW decoupled weight decay.
    pub weight_decay: f64,
    /// Global gradient-norm clip (0 disables).
    pub grad_clip_norm: f32,
    /// Linear warm-up steps before the cosine decay.
    pub warmup_steps: usize,
}

impl StageConfig {
    fn new(steps: usize, batch_size: usize, learning_rate: f64) -> Self {
        Self { steps, batch_size, learning_rate, weight_decay: 1e-4, grad_clip_norm: 1.0, warmup_steps: steps / 20 }
    }
}

/// Hyper-parameters of the four training stages and of the losses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Seed of parameter initialisation and batch sampling.
    pub seed: u64,
    /// Stage 1: detector (DETR loss).
    pub detector: StageConfig,
    /// Stage 2: f2 (MSE on X2 / X2_ORB).
    pub stage2: StageConfig,
    /// Stage 3: f3 (MSE on X3).
    pub stage3: StageConfig,
    /// Motion head (Gaussian NLL on future positions).
    pub motion: StageConfig,
    /// The shape head (size-balanced cross-entropy; absent in manifests
    /// written before it existed: the default).
    #[serde(default = "default_shape_stage")]
    pub shape: StageConfig,
    /// DETR λ1: weight of the L1 box loss (loss and matching cost).
    pub lambda_l1: f32,
    /// DETR λ2: weight of the GIoU loss (loss and matching cost).
    pub lambda_giou: f32,
    /// DETR: weight of the class term in the matching cost.
    pub match_class_weight: f32,
    /// DETR: cross-entropy weight of the "no object" class.
    pub no_object_weight: f32,
    /// Stage 2: weight of the X2_ORB motion-consistency MSE beside the X2 MSE.
    pub orb_consistency_weight: f32,
    /// Stage 1: weight of the dense objectness loss on the decoder's
    /// proposal logits — cross-entropy over "class token = no drone, else
    /// the patch holding the box centre". It gives the encoder a direct
    /// per-token signal, which DETR's set loss alone delivers slowly (0
    /// disables; absent in manifests written before it existed).
    #[serde(default)]
    pub dense_objectness_weight: f32,
    /// Stage 3: how the range error is scored (absent in manifests written
    /// before it existed: log).
    #[serde(default)]
    pub stage3_range_loss: RangeLoss,
    /// Stage 3: the quantiles of the training boxes' ln α between which
    /// f3's size law may vary with α (outside them it is held at the edge,
    /// `f3.size_law.log_angle_lo/hi`). Equal quantiles hold it at one α
    /// everywhere, so the law is `r = K(class) / α`: the physical relation,
    /// which regression on noisy box sides cannot bend (see
    /// `pipeline/estimator/RESULTS.md`, session 23). Absent in manifests
    /// written before it existed: the 1st and 99th percentiles.
    #[serde(default = "default_size_law_quantiles")]
    pub size_law_quantiles: [f32; 2],
    /// Stage 1: the photometric jitter of each batch's RGB crops
    /// ([`crate::augment`]). Absent in manifests written before it existed:
    /// off.
    #[serde(default = "PhotometricJitter::off")]
    pub photometric_jitter: PhotometricJitter,
}

fn default_size_law_quantiles() -> [f32; 2] {
    [0.01, 0.99]
}

/// How stage 3 scores its range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RangeLoss {
    /// Squared error of ln r + ln α (relative error, every range alike).
    #[default]
    Log,
    /// Squared error of r in metres (what E0s measures; far targets weigh more).
    Metres,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            // The shipped model's setting. Its whole 40-log training run
            // (labelling, these steps on one candle thread, the other
            // stages, σ calibration) took 19 min 18 s on the 2-core machine.
            detector: StageConfig::new(2500, 16, 1e-3),
            stage2: StageConfig::new(2000, 64, 1e-3),
            stage3: StageConfig::new(2000, 64, 1e-3),
            motion: StageConfig::new(2000, 64, 1e-3),
            shape: default_shape_stage(),
            lambda_l1: 5.0,
            lambda_giou: 2.0,
            match_class_weight: 1.0,
            no_object_weight: 0.1,
            orb_consistency_weight: 0.1,
            dense_objectness_weight: 1.0,
            stage3_range_loss: RangeLoss::Log,
            size_law_quantiles: default_size_law_quantiles(),
            photometric_jitter: PhotometricJitter::standard(),
        }
    }
}

fn default_shape_stage() -> StageConfig {
    StageConfig::new(1500, 128, 1e-3)
}

impl TrainConfig {
    /// Checks every stage.
    pub fn validate(&self) -> Result<()> {
        for (name, s) in [
            ("detector", &self.detector),
            ("stage2", &self.stage2),
            ("stage3", &self.stage3),
            ("motion", &self.motion),
            ("shape", &self.shape),
        ] {
            if s.batch_size == 0 {
                return Err(ModelError::InvalidConfig(format!("{name}.batch_size must be positive")));
            }
            if !(s.learning_rate.is_finite() && s.learning_rate > 0.0) {
                return Err(ModelError::InvalidConfig(format!(
                    "{name}.learning_rate must be positive, got {}",
                    s.learning_rate
                )));
            }
        }
        self.photometric_jitter.validate().map_err(ModelError::InvalidConfig)?;
        let [lo, hi] = self.size_law_quantiles;
        if !(0.0 <= lo && lo <= hi && hi <= 1.0) {
            return Err(ModelError::InvalidConfig(format!(
                "size_law_quantiles must be two quantiles 0 ≤ lo ≤ hi ≤ 1, got [{lo}, {hi}]"
            )));
        }
        Ok(())
    }
}
