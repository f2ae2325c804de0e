//! `train`: logs → pseudo-labels → samples → the four training stages →
//! `model.onnx` bytes, manifest and a checkpoint (for `--init` later).
//!
//! Per log: with `until_ns`, a copy holding only messages stamped before it
//! ([`crate::logcut`]; the ground-truth topic is never copied); the
//! labeller ([`uavcast_label::label_log`]); the data-set pass
//! ([`crate::dataset`]). Every pixel the model learns from is in its
//! **canonical camera** ([`crate::optics`]): the resolution of the model
//! trained from (`init_checkpoint`, when it records one), else the median
//! over the logs' cameras; each log's crops and pixel quantities (label
//! pixels, image velocities, rays) are scaled from its own camera to it, as
//! serving scales them. Then, stage-wise as the paper trains:
//!
//! 1. the detector on positive and negative crops;
//! 2. f2 on **detected** centres: the trained stage-1 model runs on each
//!    labelled frame's probe crop, and its best query is used when it is
//!    confident and within `stage2_gate_px` of the label — the centres, box
//!    sizes and class probabilities f2/f3 will see online. Frames where it
//!    misses fall back to the label pixel jittered by the label's own σ and
//!    the label's box size (counted in [`TrainedModel`]). X2_ORB is the ORB
//!    state, or — as online — the α-β pixel track's motion over the
//!    preceding centres when ORB had no keypoint on the target;
//!    targets: the label pixel, its image velocity and the velocity's
//!    central difference;
//! 3. f3 on f2's X2 (the trained f2), box size, class probabilities → the label's X3;
//! 4. the motion head on f3's X3 (the trained f3) → label positions 1–5 s
//!    later, where a label exists within `future_tolerance_s` of that time;
//! 5. σ calibration ([`crate::calibrate`]): the online estimator with the
//!    trained model over the **calibration logs**, forecasts against later
//!    labels, one σ factor per horizon. With `calibration_holdout_every = k`
//!    every k-th labelled log is kept out of stages 1–4 and only calibrates,
//!    so σ is fitted to errors on flights the model did not learn; with 0 (or
//!    fewer than two labelled logs) the training logs calibrate themselves.

use std::io::{Read, Seek, SeekFrom};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use nalgebra::{Vector2, Vector3};
use uavcast_geometry::{MeiCamera, Rig, RigCamera};
use uavcast_label::{LabelConfig, LabelOutput, LabelRow, LabelSummary};
use uavcast_model::export::{Manifest, TrainingDescription, export};
use uavcast_model::samples::{FutureTarget, MotionSample, Stage2Sample, Stage3Sample};
use uavcast_model::arch::RAY_DIM;
use uavcast_model::serving::{NEUTRAL_RAY, ServingInput};
use uavcast_model::train::{TrainReport, Trainer};
use uavcast_model::{ModelConfig, TrainConfig};

use crate::calibrate::{self, SigmaCalibration};
use crate::dataset::{DatasetConfig, DatasetStats, LabelledFrame};
use crate::frame::CameraStream;
use crate::online::{EstimatorConfig, StreamState};
use crate::optics::Optics;
use crate::error::{EstimatorError, Result};
use crate::track::{PixelTrack, PixelTrackConfig};

mod pool;
mod prepare;

/// One training log with its rig.
pub struct TrainLog<R> {
    pub name: String,
    pub reader: R,
    pub rig: Rig,
    pub camera: MeiCamera,
}

impl<R> TrainLog<R> {
    /// The log's camera on its rig (as the rig file gives it).
    pub fn rig_camera(&self) -> RigCamera {
        RigCamera::on_rig(self.camera, &self.rig)
    }
}

/// Settings of a training run.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Only messages stamped before this, ns.
    pub until_ns: Option<i64>,
    pub label: LabelConfig,
    pub dataset: DatasetConfig,
    /// The architecture of a fresh model (ignored with `init_checkpoint`).
    pub model: ModelConfig,
    pub train: TrainConfig,
    /// Continue from these parameters (a checkpoint written by an earlier run).
    pub init_checkpoint: Option<Vec<u8>>,
    /// Least `object_prob` of a stage-1 detection used for stage 2.
    pub detector_threshold: f32,
    /// A detection counts for stage 2 within this distance of the label, px.
    pub stage2_gate_px: f64,
    /// A future label must lie this close to `t + horizon`, s.
    pub future_tolerance_s: f64,
    /// Labels further apart than this start a new track, s.
    pub segment_gap_s: f64,
    /// Free-form provenance written into the manifest.
    pub description: String,
    /// Fit the per-horizon σ calibration afterwards ([`crate::calibrate`]),
    /// running `estimator` over the calibration logs.
    pub calibrate_sigma: bool,
    /// Every k-th log with labels (the k-th, 2k-th, … in order) is held out
    /// of training and only calibrates σ (see the module docs); 0: the
    /// training logs calibrate σ in-sample. Default 8: measured on ten
    /// unseen flights, in-sample calibration gave 29–33 % of errors within
    /// 1σ and held-out calibration 51–60 % (pipeline/estimator/RESULTS.md).
    pub calibration_holdout_every: usize,
    /// Threads that label logs and build their data sets side by side (0:
    /// one per core). Each log's labels and samples are the same whatever
    /// the count.
    pub prepare_threads: usize,
    /// The online estimator's settings the calibration runs with (the
    /// serving defaults).
    pub estimator: EstimatorConfig,
    /// Labels already made for log `i` with the same `label` config and the
    /// whole log (e.g. a pipeline's `label` step): used instead of labelling
    /// again. Ignored with `until_ns` — then the log is relabelled from its
    /// cut copy, so nothing after `until_ns` informs training.
    pub precomputed_labels: Vec<Option<PrecomputedLabels>>,
    /// Checked before every optimiser step ([`Trainer::set_stop_flag`]):
    /// once set, training ends with `ModelError::Stopped`.
    pub stop: Option<Arc<AtomicBool>>,
    /// Learn in the canonical camera (see the module docs). Off: every log
    /// is learnt at its own pixels and the model records the median camera's
    /// resolution, whatever the init model's (before session 22).
    pub canonical_camera: bool,
    /// The most memory the training samples may take, bytes: beyond it the
    /// data set takes every k-th labelled frame (the `train::prepare` module; the
    /// manifest's description says so). Default 8 GiB, on a 24-GiB machine;
    /// the shipped model's 52 logs need at most 5.8 GB.
    pub max_sample_bytes: u64,
}

/// One log's labels and summary, as [`uavcast_label::label_log`] returned them.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct PrecomputedLabels {
    pub rows: Vec<LabelRow>,
    pub summary: LabelSummary,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            until_ns: None,
            label: LabelConfig::default(),
            dataset: DatasetConfig::default(),
            model: ModelConfig::default(),
            train: TrainConfig::default(),
            init_checkpoint: None,
            detector_threshold: 0.5,
            stage2_gate_px: 8.0,
            future_tolerance_s: 0.021,
            segment_gap_s: 0.5,
            description: String::new(),
            precomputed_labels: Vec::new(),
            stop: None,
            calibrate_sigma: true,
            calibration_holdout_every: 8,
            prepare_threads: 0,
            estimator: EstimatorConfig::default(),
            canonical_camera: true,
            max_sample_bytes: 8 << 30,
        }
    }
}

/// Progress reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum TrainProgress {
    Labelling { log: usize, stage: String, done: u64, total: u64 },
    Frames { log: usize, frames: usize },
    Stage { stage: &'static str, samples: usize },
    /// σ calibration: frames of log `log` run through the online estimator.
    Calibrating { log: usize, frames: usize },
}

/// What a training run returns; the caller writes `model.onnx`,
/// `manifest.json` and (for later `--init`) `checkpoint.safetensors`.
#[derive(Clone, Debug)]
pub struct TrainedModel {
    pub onnx: Vec<u8>,
    pub manifest: Manifest,
    pub checkpoint: Vec<u8>,
    pub label_summaries: Vec<LabelSummary>,
    pub dataset: DatasetStats,
    pub stage2_from_detector: usize,
    pub stage2_from_labels: usize,
    pub motion_samples: usize,
    pub sigma_calibration: Option<SigmaCalibration>,
}

struct LogData {
    /// Index into the `logs` given to [`train`].
    log: usize,
    labels: Vec<LabelRow>,
    frames: Vec<LabelledFrame>,
    camera: RigCamera,
    /// The log's camera against the model's canonical camera.
    optics: Optics,
    /// The log's class, size and light (the class of the log's boxes).
    class: usize,
}

fn seek0<R: Seek>(r: &mut R) -> Result<()> {
    r.seek(SeekFrom::Start(0)).map(|_| ()).map_err(|e| EstimatorError::Io { what: "log (seek)", source: e })
}

/// Trains a model on the logs (see the module docs).
pub fn train<R: Read + Seek + Send>(logs: &mut [TrainLog<R>], options: &TrainOptions, progress: &mut dyn FnMut(TrainProgress)) -> Result<TrainedModel> {
    let mut trainer = match &options.init_checkpoint {
        Some(bytes) => Trainer::from_checkpoint(bytes, options.train.clone())?,
        None => Trainer::new(options.model.clone(), options.train.clone())?,
    };
    if let Some(flag) = &options.stop {
        trainer.set_stop_flag(Arc::clone(flag));
    }
    // The pixels the model learns from (`crate::optics`): the init model's,
    // else the training cameras' resolution (their median).
    let mut resolutions: Vec<f64> = logs.iter().filter_map(|l| crate::optics::centre_rad_per_px(&l.rig_camera())).collect();
    resolutions.sort_by(f64::total_cmp);
    let median = resolutions.get(resolutions.len() / 2).copied();
    let canonical = match trainer.config().training_rad_per_px {
        Some(r) if options.canonical_camera && options.init_checkpoint.is_some() => Some(r),
        _ => median,
    };
    trainer.set_training_rad_per_px(canonical)?;
    let cfg = trainer.config().clone();
    let holdout_every = options.calibration_holdout_every;
    if options.max_sample_bytes == 0 {
        return Err(EstimatorError::config("max_sample_bytes", "must be positive: the most bytes the training samples may take"));
    }
    if holdout_every == 1 {
        return Err(EstimatorError::config("calibration_holdout_every", "1 would hold every log out of training (0: calibrate in-sample; k ≥ 2: every k-th labelled log)"));
    }
    let mut detection = Vec::new();
    let mut shape = Vec::new();
    // Training logs, and the logs held out to calibrate σ only.
    let mut data = Vec::new();
    let mut calibration = Vec::new();
    let mut labelled_logs = 0usize;
    let mut stats = DatasetStats::default();
    let mut summaries = Vec::new();
    let threads = match options.prepare_threads {
        0 => std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get),
        t => t,
    };
    let labelled: Vec<LabelOutput> =
        prepare::per_log(logs, threads, progress, |li, log, p| prepare::label_one(li, log, options, p)).into_iter().collect::<Result<_>>()?;
    // The samples' memory: every labelled frame's crops, or every k-th
    // frame's where they would not fit (the `prepare` module).
    let labelled_frames: u64 = labelled.iter().map(|l| l.rows.len() as u64).sum();
    let bytes_per_frame = options.dataset.max_bytes_per_frame(&cfg);
    let stride = prepare::memory_stride(labelled_frames, bytes_per_frame, options.dataset.frame_stride, options.max_sample_bytes);
    let thinned_text = if stride > options.dataset.frame_stride.max(1) {
        format!(
            "; data set thinned to one labelled frame in {stride}: {labelled_frames} labelled frames of up to {bytes_per_frame} B of samples each exceed max_sample_bytes {}",
            options.max_sample_bytes
        )
    } else {
        String::new()
    };
    let sets = prepare::per_log(logs, threads, progress, |li, log, p| prepare::build_one(li, log, &labelled[li], stride, options, &cfg, p));
    for (li, ((log, labels), set)) in logs.iter().zip(labelled).zip(sets).enumerate() {
        let set = set?;
        summaries.push(labels.summary);
        let mut rows = labels.rows;
        rows.sort_by_key(|l| l.timestamp_ns);
        labelled_logs += usize::from(!rows.is_empty());
        let held_out = !rows.is_empty() && holdout_every >= 2 && labelled_logs.is_multiple_of(holdout_every);
        let d = LogData { log: li, labels: rows, frames: set.frames, camera: log.rig_camera(), optics: set.optics, class: set.class };
        if held_out {
            calibration.push(d);
        } else {
            stats.add(&set.stats);
            detection.extend(set.detection);
            shape.extend(set.shape);
            data.push(d);
        }
    }
    if stats.positives == 0 {
        return Err(EstimatorError::NotEnoughData(format!(
            "no labelled camera frames in {} log(s) (labels: {:?})",
            logs.len(),
            summaries.iter().map(|s| s.labelled).collect::<Vec<_>>()
        )));
    }
    let mut report = TrainReport::default();
    progress(TrainProgress::Stage { stage: "detector", samples: detection.len() });
    report.stages.push(trainer.train_detector(&detection)?);
    drop(detection);
    let shape_samples = shape.len();
    if cfg.shape_head.is_some() && !shape.is_empty() {
        crate::dataset::balance_shape_weights(&mut shape);
        progress(TrainProgress::Stage { stage: "shape", samples: shape.len() });
        report.stages.push(trainer.train_shape(&shape)?);
    }
    drop(shape);

    let mut rng = ChaCha8Rng::seed_from_u64(options.train.seed ^ 0x5eed);
    let mut s2 = Vec::new();
    let mut extra: Vec<([f32; 2], Vec<f32>, &LogData)> = Vec::new();
    let (mut from_detector, mut from_labels) = (0, 0);
    // The probes of every training log, the logs split over copies of the model.
    let probes = {
        let mut copies = inference_copies(&trainer, threads.min(data.len()))?;
        let mut workers: Vec<&mut Trainer> = std::iter::once(&mut trainer).chain(copies.iter_mut()).collect();
        pool::ordered(&mut workers, data.iter().collect(), progress, |t, _, d, _| detect_probes(t, &d.frames, d.optics.scale, options))
    };
    for (d, detected) in data.iter().zip(probes) {
        let (scale, detected) = (d.optics.scale, detected?);
        let mut track: Option<PixelTrack> = None;
        let mut prev_ns: Option<i64> = None;
        let tcfg = PixelTrackConfig::default();
        for (f, det) in d.frames.iter().zip(detected) {
            let l = &f.label;
            let t = l.timestamp_ns;
            let (centre, size, class_prob) = match det {
                Some(x) => {
                    from_detector += 1;
                    x
                }
                None => {
                    from_labels += 1;
                    let n = Normal::new(0.0, (l.pixel_sigma_px * scale).max(0.5)).map_err(|e| EstimatorError::config("pixel_sigma_px", e.to_string()))?;
                    let c = [l.pixel[0] * scale + n.sample(&mut rng), l.pixel[1] * scale + n.sample(&mut rng)];
                    let mut p = vec![0.0; cfg.num_classes + 1];
                    p[d.class] = options.detector_threshold;
                    p[cfg.num_classes] = 1.0 - options.detector_threshold;
                    (c, [f.box_size_px; 2], p)
                }
            };
            if prev_ns.is_none_or(|p| (t - p) as f64 * 1e-9 > options.segment_gap_s) {
                track = None;
            }
            prev_ns = Some(t);
            let fallback = match &track {
                Some(tr) => tr.motion_state(t),
                None => [centre[0] as f32, centre[1] as f32, 0.0, 0.0, 0.0, 0.0],
            };
            match &mut track {
                Some(tr) => tr.update(&tcfg, t, centre),
                None => track = Some(PixelTrack::start(t, centre)),
            }
            let x2_orb = f.x2_orb.unwrap_or(fallback);
            let accel = pixel_acceleration(&d.labels, l);
            let c = [centre[0] as f32, centre[1] as f32];
            let x2_target = [l.pixel[0], l.pixel[1], l.pixel_velocity_px_per_s[0], l.pixel_velocity_px_per_s[1], accel[0], accel[1]];
            s2.push(Stage2Sample { centre_px: c, x2_orb, x2_target: x2_target.map(|v| (v * scale) as f32) });
            extra.push((size, class_prob, d));
        }
    }
    progress(TrainProgress::Stage { stage: "stage2", samples: s2.len() });
    report.stages.push(trainer.train_stage2(&s2)?);

    let mut s3 = Vec::new();
    let labels_of: Vec<&LabelRow> = data.iter().flat_map(|d| d.frames.iter().map(|f| &f.label)).collect();
    for ((s, (size, class_prob, d)), l) in s2.iter().zip(&extra).zip(&labels_of) {
        let x2 = trainer.predict_x2(s.centre_px, s.x2_orb)?;
        let x3_target = [l.position_in_rig_m, l.velocity_in_rig_mps, l.acceleration_in_rig_mps2].concat();
        // With a shape head, f3 is served the track's size class (the
        // shape evidence, [`uavcast_model::arch::shape`]); it learns with
        // the log's label-free one, beside the detector's light.
        let class_prob = match &cfg.shape_head {
            Some(h) => {
                let mut prior = vec![0.0; h.size_classes];
                prior[d.class % h.size_classes] = 1.0;
                uavcast_model::arch::shape::size_blend_values(&cfg, class_prob, &prior, 1.0)?
            }
            None => class_prob.clone(),
        };
        s3.push(Stage3Sample {
            x2,
            box_size_px: *size,
            class_prob,
            pixel_ray: d.optics.ray_row(label_ray(&d.camera, l)?),
            x3_target: std::array::from_fn(|i| x3_target[i] as f32),
        });
    }
    progress(TrainProgress::Stage { stage: "stage3", samples: s3.len() });
    report.stages.push(trainer.train_stage3(&s3)?);

    let mut motion = Vec::new();
    let mut segment_start: Option<(i64, i64)> = None;
    for ((s2s, s3s), ((_, _, d), l)) in s2.iter().zip(&s3).zip(extra.iter().zip(&labels_of)) {
        let t = l.timestamp_ns;
        segment_start = match segment_start {
            Some((start, prev)) if t > prev && ((t - prev) as f64) * 1e-9 <= options.segment_gap_s => Some((start, t)),
            _ => Some((t, t)),
        };
        let start = segment_start.map_or(t, |s| s.0);
        let futures: Vec<FutureTarget> = cfg
            .horizons_s
            .iter()
            .filter_map(|&h| {
                future_label(&d.labels, t + (f64::from(h) * 1e9) as i64, options.future_tolerance_s)
                    .map(|p| FutureTarget { horizon_s: h, position_m: p.map(|v| v as f32) })
            })
            .collect();
        if futures.is_empty() {
            continue;
        }
        let x3 = trainer.predict_x3(s3s.x2, s3s.box_size_px, &s3s.class_prob, &s3s.pixel_ray)?;
        motion.push(MotionSample { x3, x2: s3s.x2, x2_orb: s2s.x2_orb, track_time_s: (t - start) as f32 * 1e-9, futures });
    }
    if !motion.is_empty() {
        progress(TrainProgress::Stage { stage: "motion", samples: motion.len() });
        report.stages.push(trainer.train_motion(&motion)?);
        // A weight fitted for an earlier head (`--init`) does not hold for this one.
        trainer.set_forecast_head_weight(None)?;
    }
    let sigma_calibration = if options.calibrate_sigma && !motion.is_empty() {
        // Held-out logs when there are any, else the training logs in-sample.
        let on = if calibration.is_empty() { &data } else { &calibration };
        let c = calibrate_sigma(&mut trainer, threads, logs, on, options, progress)?;
        trainer.set_forecast_head_weight(Some(c.head_weight.clone()))?;
        trainer.set_sigma_scale(&c.scale)?;
        Some(c)
    } else {
        None
    };
    let calibration_text = sigma_calibration.as_ref().map_or(String::new(), |c| {
        format!(
            "; σ calibration on {} (online estimator vs pseudo-labels): head weight {:?}, scale {:?}, pairs {:?}, coverage {:?} → {:?}",
            if calibration.is_empty() {
                "the training logs".to_string()
            } else {
                format!("held-out logs {:?}", calibration.iter().map(|d| d.log).collect::<Vec<_>>())
            },
            c.head_weight,
            c.scale,
            c.pairs,
            c.coverage_before.iter().map(|v| (v * 1000.0).round() / 1000.0).collect::<Vec<_>>(),
            c.coverage_after.iter().map(|v| (v * 1000.0).round() / 1000.0).collect::<Vec<_>>()
        )
    });
    let description = TrainingDescription {
        data: format!(
            "{}{}logs: {}; until_ns: {:?}; labelled frames per log: {:?}; stage-2 centres from the detector: {from_detector}, from jittered labels: {from_labels}{thinned_text}{calibration_text}",
            options.description,
            if options.description.is_empty() { "" } else { "; " },
            logs.iter().map(|l| l.name.as_str()).collect::<Vec<_>>().join(", "),
            options.until_ns,
            summaries.iter().map(|s| s.labelled).collect::<Vec<_>>(),
        ),
        samples: [
            ("detector", stats.positives + stats.event_negatives + stats.foreground_negatives + stats.random_negatives),
            ("shape", shape_samples),
            ("stage2", s2.len()),
            ("stage3", s3.len()),
            ("motion", motion.len()),
        ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
        train_config: Some(trainer.train_config().clone()),
        report: Some(report),
    };
    // The config as calibrated (it carries the fitted head weight).
    let exported = export(trainer.config(), trainer.params(), description)?;
    Ok(TrainedModel {
        onnx: exported.onnx,
        manifest: exported.manifest,
        checkpoint: trainer.checkpoint()?,
        label_summaries: summaries,
        dataset: stats,
        stage2_from_detector: from_detector,
        stage2_from_labels: from_labels,
        motion_samples: motion.len(),
        sigma_calibration,
    })
}

/// Copies of the model for `workers` threads besides the trainer's own
/// (none for one worker).
fn inference_copies(trainer: &Trainer, workers: usize) -> Result<Vec<Trainer>> {
    (1..workers).map(|_| Ok(trainer.copy_for_inference()?)).collect()
}

/// Runs the online estimator with the trained model over every given log's
/// camera frames (before `until_ns`) and fits the σ factors. The logs are
/// split over `threads` copies of the model; their pairs are taken in log
/// order, so the fit is the same whatever the count.
fn calibrate_sigma<R: Read + Seek + Send>(
    trainer: &mut Trainer,
    threads: usize,
    logs: &mut [TrainLog<R>],
    data: &[LogData],
    options: &TrainOptions,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<SigmaCalibration> {
    let horizons = trainer.config().horizons_s.clone();
    // Pairs need labels: a log the labelling found nothing in adds none.
    let mut readers: Vec<Option<&mut TrainLog<R>>> = logs.iter_mut().map(Some).collect();
    let mut items = Vec::new();
    for d in data.iter().filter(|d| !d.labels.is_empty()) {
        let log = readers.get_mut(d.log).and_then(Option::take);
        let log = log.ok_or_else(|| EstimatorError::config("training", format!("σ calibration: log {} is not one of the logs, or is given twice", d.log)))?;
        items.push((log, d));
    }
    let mut copies = inference_copies(trainer, threads.min(items.len()))?;
    let mut workers: Vec<&mut Trainer> = std::iter::once(trainer).chain(copies.iter_mut()).collect();
    let per_log = pool::ordered(&mut workers, items, progress, |t, _, (log, d), p| calibration_pairs(t, log, d, horizons.len(), options, p));
    let mut pairs = vec![Vec::new(); horizons.len()];
    for log_pairs in per_log {
        for (all, more) in pairs.iter_mut().zip(log_pairs?) {
            all.extend(more);
        }
    }
    Ok(calibrate::fit(&horizons, &pairs, 30))
}

/// The σ pairs of one log, per horizon: the online estimator's forecasts
/// against the log's pseudo-labels.
fn calibration_pairs<R: Read + Seek>(
    trainer: &mut Trainer,
    log: &mut TrainLog<R>,
    d: &LogData,
    horizons: usize,
    options: &TrainOptions,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<Vec<Vec<calibrate::SigmaPair>>> {
    let mut pairs = vec![Vec::new(); horizons];
    seek0(&mut log.reader)?;
    let mut state = StreamState::new(options.estimator.clone(), log.rig_camera())?;
    let mut frames = 0;
    for frame in CameraStream::new(&mut log.reader, &log.rig.camera.topic, None, options.until_ns) {
        let frame = match frame {
            Ok(f) => f,
            Err(EstimatorError::Image { .. }) => continue,
            Err(e) => return Err(e),
        };
        let e = state.step(trainer, frame.as_ref()?, None)?;
        if e.detected {
            calibrate::collect_pairs(&e, &d.labels, options.future_tolerance_s, &mut pairs);
        }
        frames += 1;
        if frames % 300 == 0 {
            progress(TrainProgress::Calibrating { log: d.log, frames });
        }
    }
    Ok(pairs)
}

/// Stage 3's ray for a label: the ray from the camera centre to the 3-D
/// label, with the per-pixel derivatives at the label's pixel. Referenced
/// to the label pixel, so f3 sees the ray that agrees with the 3-D label
/// even where the rig file's extrinsic is off (the alignment found the
/// pixel; the LiDAR the position), moved by f2's pixel error to first order.
fn label_ray(camera: &RigCamera, l: &LabelRow) -> Result<[f32; RAY_DIM]> {
    camera
        .pixel_ray(Vector2::from(l.pixel))
        .and_then(|r| r.towards(&Vector3::from(l.position_in_rig_m)))
        .map(|r| r.to_row())
        .ok_or_else(|| {
            EstimatorError::NotEnoughData(format!(
                "label at {} ns: pixel {:?} has no viewing ray in the camera model, or the position is the camera centre",
                l.timestamp_ns, l.pixel
            ))
        })
}

type Detection = ([f64; 2], [f32; 2], Vec<f32>);

/// The stage-1 model on each frame's probe crop: its most confident query
/// when confident and near the label, in canonical pixels (`scale` of them
/// per native pixel of the labels).
fn detect_probes(trainer: &mut Trainer, frames: &[LabelledFrame], scale: f64, o: &TrainOptions) -> Result<Vec<Option<Detection>>> {
    let s = trainer.config().crop_px as f64;
    let mut out = Vec::with_capacity(frames.len());
    for chunk in frames.chunks(16) {
        let input = ServingInput {
            rgb: chunk.iter().flat_map(|f| f.probe.rgb.iter().copied()).collect(),
            event: chunk.iter().flat_map(|f| f.probe.event.iter().copied()).collect(),
            crop_origin_px: chunk.iter().map(|f| f.probe_origin_px).collect(),
            x2_orb: chunk.iter().map(|f| f.x2_orb.unwrap_or([0.0; 6])).collect(),
            track_time_s: vec![0.0; chunk.len()],
            // Only the detector's outputs are read here.
            pixel_ray: vec![NEUTRAL_RAY; chunk.len()],
            ..Default::default()
        };
        let res = trainer.forward(&input)?;
        for (b, f) in chunk.iter().enumerate() {
            let det = res.best_query(b).and_then(|q| {
                let [cx, cy, w, h] = q.box_cxcywh.map(f64::from);
                let c = [f64::from(f.probe_origin_px[0]) + cx * s, f64::from(f.probe_origin_px[1]) + cy * s];
                let near = (c[0] - f.label.pixel[0] * scale).hypot(c[1] - f.label.pixel[1] * scale) <= o.stage2_gate_px;
                (q.object_prob >= o.detector_threshold && near).then(|| (c, [(w * s) as f32, (h * s) as f32], softmax(&q.class_logits)))
            });
            out.push(det);
        }
    }
    Ok(out)
}

fn softmax(x: &[f32]) -> Vec<f32> {
    let m = x.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let e: Vec<f32> = x.iter().map(|v| (v - m).exp()).collect();
    let z: f32 = e.iter().sum();
    e.into_iter().map(|v| v / z).collect()
}

/// Central difference of the label's image velocity over its neighbours (≤ 0.1 s away), px/s².
fn pixel_acceleration(labels: &[LabelRow], l: &LabelRow) -> [f64; 2] {
    let i = labels.partition_point(|x| x.timestamp_ns < l.timestamp_ns);
    let (Some(a), Some(b)) = (i.checked_sub(1).and_then(|j| labels.get(j)), labels.get(i + 1)) else { return [0.0; 2] };
    let dt = (b.timestamp_ns - a.timestamp_ns) as f64 * 1e-9;
    if dt <= 0.0 || dt > 0.2 {
        return [0.0; 2];
    }
    [0, 1].map(|k| (b.pixel_velocity_px_per_s[k] - a.pixel_velocity_px_per_s[k]) / dt)
}

/// The label position at `t_ns` (nearest label within `tol_s`).
fn future_label(labels: &[LabelRow], t_ns: i64, tol_s: f64) -> Option<[f64; 3]> {
    label_near(labels, t_ns, tol_s).map(|x| x.position_in_rig_m)
}

/// The label nearest `t_ns` within `tol_s` (labels sorted by stamp).
pub(crate) fn label_near(labels: &[LabelRow], t_ns: i64, tol_s: f64) -> Option<&LabelRow> {
    let i = labels.partition_point(|x| x.timestamp_ns < t_ns);
    [i.checked_sub(1), Some(i)]
        .into_iter()
        .flatten()
        .filter_map(|j| labels.get(j))
        .filter(|x| ((x.timestamp_ns - t_ns).abs() as f64) * 1e-9 <= tol_s)
        .min_by_key(|x| (x.timestamp_ns - t_ns).abs())
}
