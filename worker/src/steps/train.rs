//! The `train` step: `uavcast_estimator::train` over the uploaded log (the
//! same entry point as `uavcast train`), with the job's labelling overrides,
//! `until_ns` and training settings ([`uavcast_store::TrainingParams`]).
//! Writes `model.onnx`, `manifest.json` and `checkpoint.safetensors` into an
//! attempt-specific artefact directory and reports the model version as the
//! service names it (`sha256:<model.onnx digest>`), the directory, sample
//! counts and the loss curves.
//!
//! Initial weights: `from_scratch` → fresh weights of the chosen preset;
//! otherwise the checkpoint of the first of `state.init_model_dir` (the
//! executor passes the promoted model's directory) and the shipped default
//! model directory that has one, else fresh weights (said in the log).
//!
//! Labels: in a pipeline, the `label` step's `labels.json` (same job, same
//! overrides) is handed to training, so the log is labelled once; without
//! it (a `train` job), or with `until_ns` (training must not see labels
//! made with data after it), or when it cannot be read, training labels the
//! log itself (said in the run's log).

use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use uavcast_estimator::{PrecomputedLabels, TrainLog, TrainOptions, TrainProgress};
use uavcast_model::train::Stage;
use uavcast_model::{EncoderKind, ModelConfig, TrainConfig};
use uavcast_store::{JobParams, SeriesPoint, TrainingParams};

use super::label::{Cancellable, label_config};
use super::{StepContext, StepError, StepOutput, StepRunner, estimator_error};

/// The real training step.
#[derive(Clone, Debug)]
pub struct TrainStep {
    /// The shipped default model (`models/default`), used for initial weights
    /// unless the job trains from scratch.
    pub default_model_dir: PathBuf,
    /// `TrainOptions::max_sample_bytes` of every job.
    pub max_sample_bytes: u64,
}

/// Most points of one loss curve stored per stage (longer curves are thinned evenly).
pub const MAX_CURVE_POINTS: usize = 500;

/// The job parameters carried in a step's state.
pub(crate) fn job_params(ctx: &StepContext) -> Result<JobParams, StepError> {
    let raw = ctx.state.get("params").cloned().unwrap_or(Value::Null);
    let raw = if raw.is_null() { json!({}) } else { raw };
    serde_json::from_value(raw).map_err(|e| StepError::InvalidInput(format!("params: {e}")))
}

/// The architecture and hyper-parameters a job's [`TrainingParams`] select.
pub fn training_configs(t: &TrainingParams) -> Result<(ModelConfig, TrainConfig), StepError> {
    let model = match t.model.as_deref() {
        None | Some("default") => ModelConfig::default(),
        Some("tiny") => ModelConfig::tiny(EncoderKind::Mamba),
        Some("tiny-transformer") => ModelConfig::tiny(EncoderKind::TransformerEncoder),
        Some(other) => return Err(StepError::InvalidInput(format!("params.training.model: unknown preset `{other}`"))),
    };
    let mut train = TrainConfig::default();
    if let Some(seed) = t.seed {
        train.seed = seed;
    }
    for stage in [&mut train.detector, &mut train.stage2, &mut train.stage3, &mut train.motion, &mut train.shape] {
        if let Some(steps) = t.steps {
            stage.steps = steps as usize;
            stage.warmup_steps = stage.steps / 20;
        }
        if let Some(b) = t.batch_size {
            stage.batch_size = b as usize;
        }
    }
    train.validate().map_err(|e| StepError::InvalidInput(format!("params.training: {e}")))?;
    Ok((model, train))
}

fn stage_name(s: Stage) -> &'static str {
    match s {
        Stage::Detector => "detector",
        Stage::Stage2 => "stage2",
        Stage::Stage3 => "stage3",
        Stage::Motion => "motion",
        Stage::Shape => "shape",
    }
}

/// Where each training phase sits in the step's progress (fractions).
fn stage_start(stage: &str) -> f64 {
    match stage {
        "detector" => 0.40,
        "shape" => 0.72,
        "stage2" => 0.75,
        "stage3" => 0.85,
        _ => 0.92,
    }
}

/// The labels this job's `label` step stored, if it ran and they parse.
fn label_step_labels(ctx: &StepContext, logs: &mut Vec<(String, String)>) -> Option<PrecomputedLabels> {
    let key = ctx.state.get("steps")?.get("label")?.get("labels_json")?.as_str()?;
    let parsed = ctx
        .artifacts
        .get_bytes(key)
        .map_err(|e| e.to_string())
        .and_then(|b| serde_json::from_slice::<PrecomputedLabels>(&b).map_err(|e| e.to_string()));
    match parsed {
        Ok(p) => {
            logs.push(("info".into(), format!("training on the label step's {} labels ({key})", p.rows.len())));
            Some(p)
        }
        Err(e) => {
            logs.push(("warn".into(), format!("the label step's {key} is unusable ({e}); labelling again")));
            None
        }
    }
}

fn read_checkpoint(dir: &Path) -> Option<Vec<u8>> {
    std::fs::read(dir.join("checkpoint.safetensors")).ok()
}

/// Thins `loss` to at most [`MAX_CURVE_POINTS`] points, keeping step numbers.
pub(crate) fn curve(series: &str, loss: &[f32]) -> Vec<SeriesPoint> {
    let stride = loss.len().div_ceil(MAX_CURVE_POINTS).max(1);
    let mut out: Vec<SeriesPoint> = loss
        .iter()
        .enumerate()
        .step_by(stride)
        .map(|(i, v)| SeriesPoint { series: series.to_owned(), step: i as i64, value: f64::from(*v) })
        .collect();
    if let Some(last) = loss.len().checked_sub(1)
        && out.last().is_some_and(|p| p.step != last as i64)
    {
        out.push(SeriesPoint { series: series.to_owned(), step: last as i64, value: f64::from(loss[last]) });
    }
    out.retain(|p| p.value.is_finite());
    out
}

impl StepRunner for TrainStep {
    fn name(&self) -> &'static str {
        "train"
    }

    fn run(&self, ctx: &StepContext) -> Result<StepOutput, StepError> {
        let params = job_params(ctx)?;
        let training = params.training.clone().unwrap_or_default();
        training.validate(params.from_scratch).map_err(StepError::InvalidInput)?;
        let (model, train) = training_configs(&training)?;
        let rig = uavcast_geometry::Rig::from_yaml(&ctx.inputs.rig_yaml)
            .map_err(|e| StepError::InvalidInput(format!("rig.yaml: {e}")))?;
        let camera = uavcast_geometry::camchain::parse(&ctx.inputs.camchain_yaml)
            .map_err(|e| StepError::InvalidInput(format!("camchain.yaml: {e}")))?
            .camera;
        let label = label_config(&ctx.label);
        label.validate().map_err(|e| StepError::InvalidInput(e.to_string()))?;

        let mut logs_out: Vec<(String, String)> = Vec::new();
        let (init_checkpoint, init_from) = if params.from_scratch {
            (None, "fresh weights (from_scratch)".to_owned())
        } else {
            let candidates: Vec<PathBuf> = ctx
                .state
                .get("init_model_dir")
                .and_then(Value::as_str)
                .map(PathBuf::from)
                .into_iter()
                .chain(std::iter::once(self.default_model_dir.clone()))
                .collect();
            match candidates.iter().find_map(|d| read_checkpoint(d).map(|c| (c, d.clone()))) {
                Some((bytes, dir)) => (Some(bytes), format!("checkpoint of {}", dir.display())),
                None => {
                    let tried: Vec<String> = candidates.iter().map(|d| d.display().to_string()).collect();
                    logs_out.push((
                        "warn".into(),
                        format!("no checkpoint.safetensors in {}; training from fresh weights", tried.join(", ")),
                    ));
                    (None, "fresh weights (no checkpoint to start from)".to_owned())
                }
            }
        };

        let file = std::fs::File::open(&ctx.inputs.log_path).map_err(|e| {
            StepError::InvalidInput(format!("the uploaded log {} cannot be opened: {e}", ctx.inputs.log_path.display()))
        })?;
        let reader = Cancellable { inner: std::io::BufReader::with_capacity(1 << 20, file), cancel: ctx.cancel.clone() };
        let mut logs = vec![TrainLog { name: format!("upload {}", ctx.inputs.upload_id), reader, rig, camera }];
        let precomputed = if params.until_ns.is_some() { None } else { label_step_labels(ctx, &mut logs_out) };
        let options = TrainOptions {
            until_ns: params.until_ns,
            label,
            model,
            train,
            init_checkpoint,
            description: format!("uavcast worker job {} (upload {}, log sha256 {})", ctx.job_id, ctx.inputs.upload_id, ctx.inputs.log_sha256),
            precomputed_labels: vec![precomputed],
            stop: Some(ctx.cancel.shared()),
            max_sample_bytes: self.max_sample_bytes,
            ..TrainOptions::default()
        };
        let progress = ctx.progress.clone();
        let mut report = |p: TrainProgress| match p {
            TrainProgress::Labelling { stage, done, total, .. } => {
                let frac = if total > 0 { done as f64 / total as f64 } else { 0.0 };
                progress(0.3 * frac.clamp(0.0, 1.0), &format!("labelling for training: {stage}"));
            }
            TrainProgress::Frames { frames, .. } => progress(0.35, &format!("building the training set: {frames} camera frames read")),
            TrainProgress::Stage { stage, samples } => {
                progress(stage_start(stage), &format!("training stage {stage} on {samples} samples"));
            }
            TrainProgress::Calibrating { frames, .. } => progress(0.95, &format!("σ calibration: {frames} frames estimated")),
        };
        let trained = match uavcast_estimator::train(&mut logs, &options, &mut report) {
            Ok(t) => t,
            Err(_) if ctx.cancel.is_set() => return Err(StepError::Cancelled),
            Err(e) => return Err(estimator_error("training", e, true)),
        };
        ctx.cancel.check()?;
        (ctx.progress)(0.98, "writing the model");
        let manifest_json = trained.manifest.to_json().map_err(|e| StepError::Failed(format!("manifest.json: {e}")))?;
        let dir_key = format!("{}/model", ctx.output_prefix);
        let store_err = |e: uavcast_store::StoreError| StepError::Failed(format!("storing the model: {e}"));
        ctx.artifacts.put_bytes(&format!("{dir_key}/model.onnx"), &trained.onnx).map_err(store_err)?;
        ctx.artifacts.put_bytes(&format!("{dir_key}/checkpoint.safetensors"), &trained.checkpoint).map_err(store_err)?;
        // The manifest last: a directory with a manifest is complete.
        ctx.artifacts.put_bytes(&format!("{dir_key}/manifest.json"), manifest_json.as_bytes()).map_err(store_err)?;
        let manifest_path = ctx.artifacts.local_path(&format!("{dir_key}/manifest.json")).map_err(store_err)?;
        let model_dir = manifest_path
            .parent()
            .map(Path::to_path_buf)
            .ok_or_else(|| StepError::Failed("the model directory has no parent".into()))?;
        let model_dir = std::fs::canonicalize(&model_dir)
            .map_err(|e| StepError::Failed(format!("resolving {}: {e}", model_dir.display())))?;
        let version = format!("sha256:{}", trained.manifest.model_sha256);

        let mut series = Vec::new();
        let mut stages = serde_json::Map::new();
        if let Some(r) = &trained.manifest.training.report {
            for s in &r.stages {
                let name = stage_name(s.stage);
                series.extend(curve(&format!("train.{name}.loss"), &s.loss));
                stages.insert(
                    name.to_owned(),
                    json!({
                        "samples": s.samples,
                        "steps": s.loss.len(),
                        "loss_first": s.loss.first().copied().map(f64::from).filter(|v| v.is_finite()),
                        "loss_last": s.loss.last().copied().map(f64::from).filter(|v| v.is_finite()),
                        "seconds": s.seconds,
                        "step_ms": s.step_ms,
                    }),
                );
            }
        }
        let d = &trained.dataset;
        let metrics = json!({
            "parameters": trained.manifest.parameters,
            "labelled_frames": trained.label_summaries.iter().map(|s| s.labelled).sum::<usize>(),
            "dataset": {"frames_read": d.frames_read, "frames_labelled": d.frames_labelled, "positives": d.positives,
                        "event_negatives": d.event_negatives, "foreground_negatives": d.foreground_negatives, "random_negatives": d.random_negatives, "orb_states": d.orb_states},
            "stage2_from_detector": trained.stage2_from_detector,
            "stage2_from_labels": trained.stage2_from_labels,
            "motion_samples": trained.motion_samples,
            "stages": stages,
        });
        logs_out.push((
            "info".into(),
            format!(
                "trained model {version} ({} parameters, from {init_from}) on {} labelled frames; {} motion samples",
                trained.manifest.parameters,
                d.frames_labelled,
                trained.motion_samples
            ),
        ));
        Ok(StepOutput {
            outputs: json!({
                "model_version": version,
                "model_dir": model_dir.display().to_string(),
                "model_key": dir_key,
                "init": init_from,
                "architecture_hash": trained.manifest.architecture_hash,
            }),
            metrics,
            series,
            logs: logs_out,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_are_thinned_but_keep_the_last_step_and_presets_map() {
        let loss: Vec<f32> = (0..1234).map(|i| i as f32).collect();
        let c = curve("x", &loss);
        assert!(c.len() <= MAX_CURVE_POINTS + 1, "{}", c.len());
        assert_eq!(c.first().map(|p| p.step), Some(0));
        assert_eq!(c.last().map(|p| (p.step, p.value)), Some((1233, 1233.0)));
        assert_eq!(curve("x", &[1.0, 2.0]).len(), 2);
        let (m, t) = training_configs(&TrainingParams { model: Some("tiny".into()), steps: Some(7), ..TrainingParams::default() }).unwrap();
        assert_eq!(m, ModelConfig::tiny(EncoderKind::Mamba));
        assert_eq!([t.detector.steps, t.stage2.steps, t.stage3.steps, t.motion.steps], [7; 4]);
        let (m, t) = training_configs(&TrainingParams::default()).unwrap();
        assert_eq!((m, t), (ModelConfig::default(), TrainConfig::default()));
    }
}
