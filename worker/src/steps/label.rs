//! The `label` step: `uavcast_label::label_log` over the uploaded log, with
//! the job's τ/λ/K overrides; writes `labels.csv` and `summary.json` (and,
//! where the alignment corrected the camera, `aligned_rig.yaml`, its 4×4
//! also in the outputs as `aligned_t_rig_camera`) as
//! artefacts (and `labels.json`, every field of the rows and the summary,
//! which a pipeline's train step uses instead of labelling again) and reports
//! the run's summary as metrics.
//!
//! Cancellation inside the step: the log is read through a reader that
//! fails once the cancel flag is set, so the labeller stops at its next
//! read (both passes over the log read continuously; the in-memory stages
//! between them are short for logs of minutes).

use std::io::{Read, Seek, SeekFrom};

use serde_json::json;
use uavcast_label::{LabelConfig, Progress, Stage};
use uavcast_store::{LabelOverrides, SeriesPoint};

use super::{CancelFlag, StepContext, StepError, StepOutput, StepRunner};

/// The real labeller.
#[derive(Debug, Default)]
pub struct LabelStep;

/// A reader that errors once the flag is set.
pub(crate) struct Cancellable<R> {
    pub(crate) inner: R,
    pub(crate) cancel: CancelFlag,
}

impl<R: Read> Read for Cancellable<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.cancel.is_set() {
            return Err(std::io::Error::other("job cancelled"));
        }
        self.inner.read(buf)
    }
}

impl<R: Seek> Seek for Cancellable<R> {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

/// The labeller's configuration with `over` applied.
pub fn label_config(over: &LabelOverrides) -> LabelConfig {
    let mut c = LabelConfig::default();
    if let Some(tau) = over.tau_mps {
        c.tknn_tau_mps = tau;
    }
    if let Some(lambda) = over.lambda {
        c.align_lambda = lambda;
    }
    if let Some(k) = over.k {
        c.tknn_k = k as usize;
    }
    if let Some(align) = over.align {
        c.align = align;
    }
    if let Some(tknn) = over.temporal_knn {
        c.temporal_knn = tknn;
    }
    c
}

fn stage_span(stage: Stage) -> (f64, f64, &'static str) {
    match stage {
        Stage::ReadingRangeSensors => (0.0, 0.45, "reading range sensors"),
        Stage::Tracking => (0.45, 0.55, "tracking"),
        Stage::ReadingCamera => (0.55, 0.85, "reading camera frames"),
        Stage::Aligning => (0.85, 0.95, "aligning camera and range sensors"),
        Stage::Labelling => (0.95, 1.0, "writing labels"),
    }
}

impl StepRunner for LabelStep {
    fn name(&self) -> &'static str {
        "label"
    }

    fn run(&self, ctx: &StepContext) -> Result<StepOutput, StepError> {
        let rig = uavcast_geometry::Rig::from_yaml(&ctx.inputs.rig_yaml)
            .map_err(|e| StepError::InvalidInput(format!("rig.yaml: {e}")))?;
        let camera = uavcast_geometry::camchain::parse(&ctx.inputs.camchain_yaml)
            .map_err(|e| StepError::InvalidInput(format!("camchain.yaml: {e}")))?
            .camera;
        let config = label_config(&ctx.label);
        config.validate().map_err(|e| StepError::InvalidInput(e.to_string()))?;
        let file = std::fs::File::open(&ctx.inputs.log_path).map_err(|e| {
            StepError::InvalidInput(format!("the uploaded log {} cannot be opened: {e}", ctx.inputs.log_path.display()))
        })?;
        let reader = Cancellable { inner: std::io::BufReader::with_capacity(1 << 20, file), cancel: ctx.cancel.clone() };
        let progress = ctx.progress.clone();
        let mut report = |p: Progress| {
            let (from, to, what) = stage_span(p.stage);
            let frac = if p.total > 0 { p.done as f64 / p.total as f64 } else { 0.0 };
            progress(from + (to - from) * frac.clamp(0.0, 1.0), what);
        };
        let out = match uavcast_label::label_log(reader, &rig, &camera, &config, &mut report) {
            Ok(out) => out,
            Err(_) if ctx.cancel.is_set() => return Err(StepError::Cancelled),
            Err(e @ (uavcast_label::LabelError::Config { .. }
            | uavcast_label::LabelError::Topic { .. }
            | uavcast_label::LabelError::NotEnoughData(_)
            | uavcast_label::LabelError::Log(_)
            | uavcast_label::LabelError::Image { .. })) => return Err(StepError::InvalidInput(format!("labelling: {e}"))),
            Err(e @ uavcast_label::LabelError::Io(_)) => return Err(StepError::Failed(format!("labelling: {e}"))),
        };
        ctx.cancel.check()?;
        let mut csv = Vec::new();
        uavcast_label::write_labels_csv(&out.rows, &mut csv).map_err(|e| StepError::Failed(format!("labels.csv: {e}")))?;
        let labels_key = format!("{}/labels.csv", ctx.output_prefix);
        // Every field of the rows and the summary, for a pipeline's train step.
        let full_key = format!("{}/labels.json", ctx.output_prefix);
        let full = serde_json::to_vec(&json!({"rows": &out.rows, "summary": &out.summary}))
            .map_err(|e| StepError::Failed(format!("labels.json: {e}")))?;
        let summary_key = format!("{}/summary.json", ctx.output_prefix);
        let summary = serde_json::to_value(&out.summary).unwrap_or_default();
        let store_err = |e: uavcast_store::StoreError| StepError::Failed(format!("storing label artefacts: {e}"));
        ctx.artifacts.put_bytes(&labels_key, &csv).map_err(store_err)?;
        ctx.artifacts.put_bytes(&full_key, &full).map_err(store_err)?;
        ctx.artifacts.put_bytes(&summary_key, summary.to_string().as_bytes()).map_err(store_err)?;
        let s = &out.summary;
        // The camera's pose as the alignment found it, for re-registering
        // the camera (`POST /v1/cameras` takes `t_rig_sensor`).
        let mut outputs = json!({"labels_csv": labels_key, "labels_json": full_key, "summary_json": summary_key, "labels": out.rows.len()});
        if let Some(c) = &s.rotation_correction {
            let aligned = c.aligned_rig(&rig);
            let key = format!("{}/aligned_rig.yaml", ctx.output_prefix);
            ctx.artifacts.put_bytes(&key, aligned.to_yaml().as_bytes()).map_err(store_err)?;
            outputs["aligned_rig_yaml"] = json!(key);
            outputs["aligned_t_rig_camera"] = json!(uavcast_geometry::rig::isometry_to_rows(&aligned.camera.rig_from_camera));
        }
        let mean_score = if out.rows.is_empty() { 0.0 } else { out.rows.iter().map(|r| r.score).sum::<f64>() / out.rows.len() as f64 };
        let metrics = json!({
            "frames": s.frames,
            "labelled": s.labelled,
            "labelled_fraction": if s.frames > 0 { s.labelled as f64 / s.frames as f64 } else { 0.0 },
            "mean_score": mean_score,
            "tracks": s.tracks,
            "track_seconds": s.track_seconds,
            "aligned": s.aligned,
            "align_loss_final": s.align_loss_final,
            "rotation_correction_deg": s.rotation_correction.as_ref().map(|r| r.angle_deg),
            "camera_to_reference_ns": s.camera_to_reference_ns,
            "camera_offset_sigma_ns": s.camera_offset_sigma_ns,
            "camera_clock_determined": s.camera_clock_determined,
            "rotation_sigma_deg": s.rotation_correction.as_ref().map(|r| r.sigma_deg),
        });
        let series = vec![SeriesPoint { series: "label.labelled".into(), step: 0, value: s.labelled as f64 }];
        let logs = vec![(
            "info".to_owned(),
            format!("labelled {} of {} camera frames ({} tracks, aligned: {})", s.labelled, s.frames, s.tracks, s.aligned),
        )];
        Ok(StepOutput {
            outputs,
            metrics,
            series,
            logs,
        })
    }
}
