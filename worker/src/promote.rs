//! The `register` step of a pipeline, and the promotion rule.
//!
//! The trained model is registered with its evaluation, and the evaluation
//! is also recorded in `model_evaluations` under an *evaluation key*: the
//! SHA-256 of the evaluation log's digest and `from_ns`. Two models are
//! compared only on the same key; when the active model has no evaluation
//! on these logs yet, the evaluate step is run for it first.
//!
//! **Rule** ([`beats`]): the candidate is promoted when no model is active,
//! or when, on the `uavcast` row of `metrics.json`, the mean of its RMSE at
//! E0s, E3s and E5s is strictly lower than the active model's *and* none of
//! those three is more than 5 % worse. A candidate without those values is
//! never promoted automatically; an admin can still promote any model.

use std::sync::Arc;

use serde_json::{Value, json};
use uavcast_store::{JobParams, NewModel, StepRecord, StoreError};

use crate::executor::{Attempt, JobError, call_step};
use crate::steps::StepInputs;

/// Horizons the rule compares.
pub const RULE_HORIZONS: [&str; 3] = ["E0s", "E3s", "E5s"];
/// Largest worsening of one horizon a promoted candidate may have.
pub const MAX_HORIZON_REGRESSION: f64 = 0.05;

fn rmse(metrics: &Value, key: &str) -> Option<f64> {
    metrics.get("rows")?.as_array()?.iter().find(|r| r.get("method").and_then(Value::as_str) == Some("uavcast"))?
        .get("rmse")?.get(key)?.as_f64().filter(|x| x.is_finite())
}

/// Whether `candidate` beats `current` (see the module docs), and why.
pub fn beats(candidate: &Value, current: &Value) -> (bool, String) {
    let c: Option<Vec<f64>> = RULE_HORIZONS.iter().map(|k| rmse(candidate, k)).collect();
    let Some(c) = c else { return (false, "the candidate's metrics lack uavcast RMSE at E0s/E3s/E5s".into()) };
    let Some(o) = RULE_HORIZONS.iter().map(|k| rmse(current, k)).collect::<Option<Vec<f64>>>() else {
        return (true, "the active model's metrics lack uavcast RMSE at E0s/E3s/E5s".into());
    };
    let (mc, mo) = (c.iter().sum::<f64>() / 3.0, o.iter().sum::<f64>() / 3.0);
    if let Some(i) = (0..3).find(|&i| c[i] > o[i] * (1.0 + MAX_HORIZON_REGRESSION)) {
        return (false, format!("{} RMSE {:.3} m is more than 5 % worse than the active model's {:.3} m", RULE_HORIZONS[i], c[i], o[i]));
    }
    if mc < mo {
        (true, format!("mean RMSE over E0s/E3s/E5s {mc:.3} m < active {mo:.3} m"))
    } else {
        (false, format!("mean RMSE over E0s/E3s/E5s {mc:.3} m ≥ active {mo:.3} m"))
    }
}

/// The evaluation key of a log and start stamp.
pub fn eval_key(log_sha256: &str, from_ns: Option<i64>) -> String {
    use sha2::Digest;
    uavcast_store::hex(&sha2::Sha256::digest(format!("{log_sha256}\nfrom_ns={from_ns:?}").as_bytes()))
}

/// Registers the pipeline's model and promotes it if the rule says so.
pub(crate) async fn register(a: &Arc<Attempt>, params: &JobParams, inputs: &Arc<StepInputs>, checkpoint: &mut Value) -> Result<(), JobError> {
    if checkpoint.pointer("/steps/register").is_some() {
        return Ok(());
    }
    let store = &a.shared.store;
    let train = checkpoint.pointer("/steps/train").cloned().unwrap_or(json!({}));
    let metrics = checkpoint.pointer("/steps/evaluate/metrics").cloned().unwrap_or(json!({}));
    let version = train.get("model_version").and_then(Value::as_str).map_or_else(|| format!("model-{}", a.job.id), str::to_owned);
    let model_dir = train
        .get("model_dir")
        .and_then(Value::as_str)
        .ok_or_else(|| JobError::Permanent("the train step reported no model_dir".into()))?
        .to_owned();
    let mut registered_by = None;
    match store.register_model(&NewModel { version: version.clone(), model_dir: model_dir.clone(), metrics: metrics.clone() }).await {
        Ok(_) => {}
        Err(StoreError::Conflict { .. }) => {
            // The same bytes (the version is the model.onnx digest): a retry of
            // this step, or another job that trained the identical model.
            let existing = store.get_model(&version).await?;
            if let Some(m) = existing.filter(|m| m.model_dir != model_dir) {
                registered_by = Some(m.model_dir);
            }
        }
        Err(e) => return Err(e.into()),
    }
    let key = eval_key(&inputs.log_sha256, params.from_ns);
    store.record_model_evaluation(&version, &key, &metrics, Some(&a.job.id)).await?;
    let (promote, reason) = match store.active_model().await? {
        None => (true, "no model is active".to_owned()),
        Some(active) if active.version == version => (false, "already active".to_owned()),
        Some(active) => {
            let current = match store.model_evaluation(&active.version, &key).await? {
                Some(m) => m,
                None => {
                    let state = json!({"params": a.job.params, "model_dir": active.model_dir, "model_version": active.version});
                    let out = call_step(a, &a.shared.steps.evaluate, "evaluate-active", &params.label, inputs, state, (3, 4)).await?;
                    let m = out.outputs.get("metrics").cloned().unwrap_or(out.metrics);
                    store.record_model_evaluation(&active.version, &key, &m, Some(&a.job.id)).await?;
                    m
                }
            };
            let (ok, why) = beats(&metrics, &current);
            (ok, format!("against `{}`: {why}", active.version))
        }
    };
    if promote {
        store.promote_model(&version).await?;
    }
    let mut outcome = json!({"model_version": version, "promoted": promote, "reason": reason, "eval_key": key});
    if let Some(dir) = &registered_by {
        outcome["already_registered_with"] = json!(dir);
    }
    checkpoint["steps"]["register"] = outcome.clone();
    let record = StepRecord {
        checkpoint: checkpoint.clone(),
        outputs: json!({"register": outcome}),
        metrics: json!({"evaluation": metrics}),
        logs: vec![("info".into(), format!("registered model `{version}`; promoted: {promote} ({reason})"))],
        ..StepRecord::default()
    };
    store.complete_step(&a.job.id, &a.token, &record).await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(e0: f64, e3: f64, e5: f64) -> Value {
        json!({"rows": [{"method": "uavcast", "rmse": {"E0s": e0, "E3s": e3, "E5s": e5}}, {"method": "cv-extrapolation", "rmse": {"E0s": 0.0}}]})
    }

    #[test]
    fn the_rule_needs_a_lower_mean_and_no_big_regression() {
        assert!(beats(&m(1.0, 2.0, 3.0), &m(1.1, 2.1, 3.1)).0);
        assert!(!beats(&m(1.0, 2.0, 3.0), &m(1.0, 2.0, 3.0)).0, "a tie is not promoted");
        assert!(!beats(&m(0.1, 2.0, 3.2), &m(1.0, 2.0, 3.0)).0, "E5s 6.7 % worse");
        assert!(!beats(&json!({}), &m(1.0, 2.0, 3.0)).0);
        assert!(beats(&m(1.0, 2.0, 3.0), &json!({})).0);
        assert_ne!(eval_key("a", None), eval_key("a", Some(1)));
    }
}
