//! The `evaluate` step: a model directory (`model.onnx` + `manifest.json`)
//! loaded with ONNX Runtime and `uavcast_estimator::evaluate` over the
//! uploaded log from the job's `from_ns` — the same entry point as
//! `uavcast eval`. Writes `metrics.json` (the contract's rows) and
//! `estimates.csv` as artefacts and returns the metrics file as
//! `outputs.metrics` (what registration and promotion compare).
//!
//! The model directory is `state.model_dir` (an `evaluate` job's model, or
//! the promoted model when a pipeline compares against it), else the
//! `train` step's output in the same job.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use uavcast_estimator::{EvalLog, EvalOptions};
use uavcast_store::SeriesPoint;

use super::label::Cancellable;
use super::train::job_params;
use super::{StepContext, StepError, StepOutput, StepRunner, estimator_error};

/// The real evaluation step.
#[derive(Clone, Debug)]
pub struct EvaluateStep {
    /// `libonnxruntime.so` (loaded once per process).
    pub ort_library: PathBuf,
    /// Intra-op threads of the evaluation session.
    pub threads: usize,
}

/// The model directory the step evaluates.
fn model_dir(ctx: &StepContext) -> Result<PathBuf, StepError> {
    ctx.state
        .get("model_dir")
        .or_else(|| ctx.state.pointer("/steps/train/model_dir"))
        .and_then(Value::as_str)
        .map(PathBuf::from)
        .ok_or_else(|| StepError::InvalidInput("no model to evaluate (neither a model_dir nor a trained model in this job)".into()))
}

fn read(path: &Path) -> Result<Vec<u8>, StepError> {
    std::fs::read(path).map_err(|e| StepError::InvalidInput(format!("the model file {} cannot be read: {e}", path.display())))
}

/// Camera messages in the upload (for progress), from its channel list.
fn camera_messages(ctx: &StepContext, topic: &str) -> Option<u64> {
    ctx.inputs.channels.as_array()?.iter().find(|c| c.get("topic").and_then(Value::as_str) == Some(topic))?.get("message_count")?.as_u64()
}

impl StepRunner for EvaluateStep {
    fn name(&self) -> &'static str {
        "evaluate"
    }

    fn run(&self, ctx: &StepContext) -> Result<StepOutput, StepError> {
        let params = job_params(ctx)?;
        let rig = uavcast_geometry::Rig::from_yaml(&ctx.inputs.rig_yaml)
            .map_err(|e| StepError::InvalidInput(format!("rig.yaml: {e}")))?;
        let camera = uavcast_geometry::camchain::parse(&ctx.inputs.camchain_yaml)
            .map_err(|e| StepError::InvalidInput(format!("camchain.yaml: {e}")))?
            .camera;
        if rig.ground_truth_topic.is_none() {
            return Err(StepError::InvalidInput(
                "evaluating needs ground truth: rig.yaml names no ground_truth topic".into(),
            ));
        }
        let dir = model_dir(ctx)?;
        let onnx = read(&dir.join("model.onnx"))?;
        let manifest = String::from_utf8(read(&dir.join("manifest.json"))?)
            .map_err(|_| StepError::InvalidInput(format!("{} is not UTF-8", dir.join("manifest.json").display())))?;
        (ctx.progress)(0.0, "loading the model");
        let (mut model, manifest) = uavcast_estimator::load_ort(&self.ort_library, &onnx, &manifest, self.threads)
            .map_err(|e| StepError::InvalidInput(format!("loading {} with ONNX Runtime ({}): {e}", dir.display(), self.ort_library.display())))?;
        let version = format!("sha256:{}", manifest.model_sha256);
        let file = std::fs::File::open(&ctx.inputs.log_path).map_err(|e| {
            StepError::InvalidInput(format!("the uploaded log {} cannot be opened: {e}", ctx.inputs.log_path.display()))
        })?;
        let reader = Cancellable { inner: std::io::BufReader::with_capacity(1 << 20, file), cancel: ctx.cancel.clone() };
        let total = camera_messages(ctx, &rig.camera.topic);
        let mut logs = vec![EvalLog { name: format!("upload {}", ctx.inputs.upload_id), reader, rig, camera, tags: Vec::new() }];
        let options = EvalOptions { from_ns: params.from_ns, ..EvalOptions::default() };
        let progress = ctx.progress.clone();
        let mut last = 0usize;
        let mut report = |p: uavcast_estimator::evaluate::EvalProgress| {
            if p.frames >= last + 10 {
                last = p.frames;
                let frac = total.map_or(0.5, |t| p.frames as f64 / t.max(1) as f64);
                progress(frac.clamp(0.0, 0.97), &format!("evaluating: {} frames", p.frames));
            }
        };
        let output = match uavcast_estimator::evaluate(&mut model, &mut [], &mut logs, &options, &mut report) {
            Ok(o) => o,
            Err(_) if ctx.cancel.is_set() => return Err(StepError::Cancelled),
            Err(e) => return Err(estimator_error("evaluating", e, false)),
        };
        ctx.cancel.check()?;
        let metrics = serde_json::to_value(&output.metrics).map_err(|e| StepError::Failed(format!("metrics.json: {e}")))?;
        let mut csv = Vec::new();
        let rows: Vec<_> = output.estimates.into_iter().flatten().collect();
        uavcast_estimator::write_estimates_csv(&rows, &mut csv).map_err(|e| StepError::Failed(format!("estimates.csv: {e}")))?;
        let metrics_key = format!("{}/metrics.json", ctx.output_prefix);
        let estimates_key = format!("{}/estimates.csv", ctx.output_prefix);
        let store_err = |e: uavcast_store::StoreError| StepError::Failed(format!("storing evaluation artefacts: {e}"));
        let pretty = serde_json::to_string_pretty(&metrics).unwrap_or_default();
        ctx.artifacts.put_bytes(&metrics_key, pretty.as_bytes()).map_err(store_err)?;
        ctx.artifacts.put_bytes(&estimates_key, &csv).map_err(store_err)?;
        let mut series = Vec::new();
        let mut lines = Vec::new();
        for row in &output.metrics.rows {
            let r = serde_json::to_value(row).unwrap_or_default();
            for (k, h) in ["E0s", "E1s", "E2s", "E3s", "E4s", "E5s"].iter().enumerate() {
                if let Some(v) = r.pointer(&format!("/rmse/{h}")).and_then(Value::as_f64).filter(|v| v.is_finite()) {
                    series.push(SeriesPoint { series: format!("evaluate.{}.rmse", row.method), step: k as i64, value: v });
                }
            }
            lines.push(format!(
                "{}: {} frames, RMSE E0s {} E3s {} E5s {}",
                row.method,
                row.frames,
                r.pointer("/rmse/E0s").map_or_else(|| "-".into(), Value::to_string),
                r.pointer("/rmse/E3s").map_or_else(|| "-".into(), Value::to_string),
                r.pointer("/rmse/E5s").map_or_else(|| "-".into(), Value::to_string),
            ));
        }
        let logs = vec![("info".to_owned(), format!("evaluated {version} on {} frames: {}", rows.len(), lines.join("; ")))];
        Ok(StepOutput {
            outputs: json!({
                "model_version": version,
                "model_dir": dir.display().to_string(),
                "metrics_json": metrics_key,
                "estimates_csv": estimates_key,
                "metrics": metrics,
            }),
            metrics: json!({
                "rows": metrics.get("rows").cloned().unwrap_or(json!([])),
                "frames": rows.len(),
                "skipped_frames": output.skipped_frames,
                "mean_windows": output.mean_windows,
            }),
            series,
            logs,
        })
    }
}
