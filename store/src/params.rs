//! Job parameters: what each [`JobKind`] accepts, validated once here so
//! that every way of submitting a job (REST, gRPC, the CLI helpers) and the
//! worker agree. Stored as JSON in `jobs.params_json`.

use serde::{Deserialize, Serialize};

use crate::JobKind;

/// Labelling parameters a job may override (the rest are
/// `uavcast_label::LabelConfig::default()`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelOverrides {
    /// τ: largest mean temporal gradient kept by Temporal-KNN, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau_mps: Option<f64>,
    /// λ of the alignment loss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lambda: Option<f64>,
    /// K: Temporal-KNN neighbours.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k: Option<u32>,
    /// `false` = `--no-align`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub align: Option<bool>,
    /// `false` = `--no-tknn`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub temporal_knn: Option<bool>,
}

/// The grid of a `sweep` job: every combination of the listed values (an
/// empty list keeps the default).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepGrid {
    #[serde(default)]
    pub tau_mps: Vec<f64>,
    #[serde(default)]
    pub lambda: Vec<f64>,
    #[serde(default)]
    pub k: Vec<u32>,
}

/// Most settings of one sweep.
pub const MAX_SWEEP_SETTINGS: usize = 256;

impl SweepGrid {
    /// The settings, in a fixed order (τ outermost, K innermost).
    pub fn settings(&self) -> Vec<LabelOverrides> {
        let opt = |v: &[f64]| if v.is_empty() { vec![None] } else { v.iter().copied().map(Some).collect() };
        let ks: Vec<Option<u32>> = if self.k.is_empty() { vec![None] } else { self.k.iter().copied().map(Some).collect() };
        let mut out = Vec::new();
        for tau in opt(&self.tau_mps) {
            for lambda in opt(&self.lambda) {
                for &k in &ks {
                    out.push(LabelOverrides { tau_mps: tau, lambda, k, ..LabelOverrides::default() });
                }
            }
        }
        out
    }
}

/// Architecture presets a training job may start from scratch with.
pub const MODEL_PRESETS: &[&str] = &["default", "tiny", "tiny-transformer"];

/// Training settings a `train` or `pipeline` job may choose (the rest are
/// `uavcast_model::TrainConfig::default()`); the worker maps them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingParams {
    /// Architecture of a fresh model: `default` (`ModelConfig::default()`),
    /// `tiny` (`ModelConfig::tiny(Mamba)`), `tiny-transformer`. Needs
    /// `from_scratch` (a model trained from a checkpoint keeps its architecture).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// Optimiser steps of every one of the four stages (default: TrainConfig's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u32>,
    /// Samples per step of every stage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub batch_size: Option<u32>,
    /// Seed of initialisation and batch sampling.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// Most optimiser steps per stage a job may ask for.
pub const MAX_TRAIN_STEPS: u32 = 1_000_000;

impl TrainingParams {
    pub fn validate(&self, from_scratch: bool) -> Result<(), String> {
        if let Some(m) = &self.model {
            if !MODEL_PRESETS.contains(&m.as_str()) {
                return Err(format!("params.training.model: unknown preset `{m}`: expected one of {}", MODEL_PRESETS.join(", ")));
            }
            if !from_scratch {
                return Err("params.training.model: an architecture applies only with \"from_scratch\": true".into());
            }
        }
        if let Some(s) = self.steps
            && !(1..=MAX_TRAIN_STEPS).contains(&s)
        {
            return Err(format!("params.training.steps: expected 1–{MAX_TRAIN_STEPS}, got {s}"));
        }
        if let Some(b) = self.batch_size
            && !(1..=4096).contains(&b)
        {
            return Err(format!("params.training.batch_size: expected 1–4096, got {b}"));
        }
        Ok(())
    }
}

/// The parameters of a job, by kind (`params_json`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobParams {
    /// Labelling overrides (`label`, `train`, `pipeline`, and the base of a `sweep`).
    #[serde(default)]
    pub label: LabelOverrides,
    /// The sweep grid (`sweep` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<SweepGrid>,
    /// Train on messages stamped before this, ns (`train`, `pipeline`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub until_ns: Option<i64>,
    /// Evaluate on frames stamped from this, ns (`evaluate`, `pipeline`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_ns: Option<i64>,
    /// Train from scratch instead of from the shipped/active model.
    #[serde(default)]
    pub from_scratch: bool,
    /// The model to evaluate (`evaluate`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_version: Option<String>,
    /// Training settings (`train`, `pipeline`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training: Option<TrainingParams>,
}

fn finite_positive(field: &str, v: Option<f64>) -> Result<(), String> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(format!("{field}: expected a positive number, got {x}")),
        Some(_) | None => Ok(()),
    }
}

impl LabelOverrides {
    pub fn validate(&self, prefix: &str) -> Result<(), String> {
        finite_positive(&format!("{prefix}tau_mps"), self.tau_mps)?;
        finite_positive(&format!("{prefix}lambda"), self.lambda)?;
        if let Some(k) = self.k
            && !(1..=64).contains(&k)
        {
            return Err(format!("{prefix}k: expected 1–64, got {k}"));
        }
        Ok(())
    }

    /// `self` with the values `over` sets.
    pub fn with(&self, over: &LabelOverrides) -> LabelOverrides {
        LabelOverrides {
            tau_mps: over.tau_mps.or(self.tau_mps),
            lambda: over.lambda.or(self.lambda),
            k: over.k.or(self.k),
            align: over.align.or(self.align),
            temporal_knn: over.temporal_knn.or(self.temporal_knn),
        }
    }
}

impl JobParams {
    /// Parses and checks the parameters of a `kind` job; the message names
    /// the offending field.
    pub fn parse(kind: JobKind, value: &serde_json::Value) -> Result<Self, String> {
        let value = if value.is_null() { serde_json::json!({}) } else { value.clone() };
        let params: JobParams = serde_json::from_value(value).map_err(|e| format!("params: {e}"))?;
        params.label.validate("params.label.")?;
        match (kind, &params.sweep) {
            (JobKind::Sweep, None) => return Err("params.sweep: a sweep job needs a grid {tau_mps, lambda, k}".into()),
            (JobKind::Sweep, Some(grid)) => {
                for (i, s) in grid.settings().iter().enumerate() {
                    s.validate(&format!("params.sweep[{i}]."))?;
                }
                let n = grid.settings().len();
                if n > MAX_SWEEP_SETTINGS {
                    return Err(format!("params.sweep: {n} settings, at most {MAX_SWEEP_SETTINGS}"));
                }
            }
            (JobKind::Label | JobKind::Train | JobKind::Evaluate | JobKind::Pipeline, Some(_)) => {
                return Err(format!("params.sweep: only sweep jobs take a grid, not {kind} jobs"));
            }
            (JobKind::Label | JobKind::Train | JobKind::Evaluate | JobKind::Pipeline, None) => {}
        }
        if let Some(t) = &params.training {
            if !matches!(kind, JobKind::Train | JobKind::Pipeline) {
                return Err(format!("params.training: only train and pipeline jobs train, not {kind} jobs"));
            }
            t.validate(params.from_scratch)?;
        }
        if let (Some(u), Some(f)) = (params.until_ns, params.from_ns)
            && kind == JobKind::Pipeline
            && f < u
        {
            return Err(format!("params.from_ns: evaluation from {f} ns overlaps training until {u} ns (from_ns < until_ns)"));
        }
        if kind == JobKind::Evaluate && params.model_version.as_deref().is_none_or(str::is_empty) {
            return Err("params.model_version: an evaluate job names the model to evaluate".into());
        }
        Ok(params)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn grids_expand_and_bad_params_name_the_field() {
        let p = JobParams::parse(JobKind::Sweep, &json!({"sweep": {"tau_mps": [1.0, 3.0], "k": [1, 2, 4]}})).unwrap();
        assert_eq!(p.sweep.unwrap().settings().len(), 6);
        let e = JobParams::parse(JobKind::Sweep, &json!({"sweep": {"k": [0]}})).unwrap_err();
        assert!(e.contains("params.sweep[0].k"), "{e}");
        let e = JobParams::parse(JobKind::Label, &json!({"label": {"tau": 1}})).unwrap_err();
        assert!(e.contains("tau"), "{e}");
        assert!(JobParams::parse(JobKind::Label, &json!(null)).is_ok());
        assert!(JobParams::parse(JobKind::Evaluate, &json!({})).unwrap_err().contains("model_version"));
        let tiny = json!({"from_scratch": true, "training": {"model": "tiny", "steps": 5}});
        assert_eq!(JobParams::parse(JobKind::Pipeline, &tiny).unwrap().training.unwrap().steps, Some(5));
        let e = JobParams::parse(JobKind::Pipeline, &json!({"training": {"model": "tiny"}})).unwrap_err();
        assert!(e.contains("from_scratch"), "{e}");
        let e = JobParams::parse(JobKind::Train, &json!({"from_scratch": true, "training": {"model": "huge"}})).unwrap_err();
        assert!(e.contains("params.training.model") && e.contains("tiny"), "{e}");
        let e = JobParams::parse(JobKind::Label, &json!({"training": {}})).unwrap_err();
        assert!(e.contains("params.training"), "{e}");
        let e = JobParams::parse(JobKind::Train, &json!({"training": {"steps": 0}})).unwrap_err();
        assert!(e.contains("params.training.steps"), "{e}");
        let e = JobParams::parse(JobKind::Pipeline, &json!({"until_ns": 10, "from_ns": 5})).unwrap_err();
        assert!(e.contains("from_ns"), "{e}");
    }
}
