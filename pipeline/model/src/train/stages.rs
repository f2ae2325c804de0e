//! Per-stage batch losses and the feature statistics (standardisation
//! buffers) each stage fits from its samples before training.

use candle_core::{Device, Tensor};
use rand_chacha::ChaCha8Rng;

use super::BatchLoss;
use crate::arch::{self, RAY_DIM, X2_DIM, X3_DIM, heads};
use crate::config::{ModelConfig, RangeLoss, TrainConfig};
use crate::error::{ModelError, Result};
use crate::graph::{CandleGraph, Params};
use crate::hungarian::{MatchWeights, match_queries};
use crate::losses::{gaussian_nll, giou_loss, mse, weighted_cross_entropy};
use crate::samples::{BoxTarget, DetectionSample, MotionSample, ShapeSample, Stage2Sample, Stage3Sample};

const CPU: &Device = &Device::Cpu;

fn rows_tensor(rows: &[&[f32]], width: usize) -> Result<Tensor> {
    let flat: Vec<f32> = rows.iter().flat_map(|r| r[..width].iter().copied()).collect();
    Ok(Tensor::from_vec(flat, (rows.len(), width), CPU)?)
}

/// Mean and standard deviation per column; a (near-)constant column gets std 1.
fn moments(rows: &[&[f32]], width: usize) -> (Vec<f32>, Vec<f32>) {
    let n = rows.len().max(1) as f64;
    let mut mean = vec![0.0f64; width];
    for r in rows {
        for (m, v) in mean.iter_mut().zip(r.iter()) {
            *m += f64::from(*v) / n;
        }
    }
    let mut var = vec![0.0f64; width];
    for r in rows {
        for ((s, v), m) in var.iter_mut().zip(r.iter()).zip(&mean) {
            *s += (f64::from(*v) - m).powi(2) / n;
        }
    }
    let std = var
        .iter()
        .zip(&mean)
        .map(|(v, m)| {
            let s = v.sqrt();
            if s > 1e-6 * (1.0 + m.abs()) { s as f32 } else { 1.0 }
        })
        .collect();
    (mean.into_iter().map(|m| m as f32).collect(), std)
}

fn fit(params: &mut Params, name: &str, rows: &[&[f32]], width: usize) -> Result<()> {
    let (mean, std) = moments(rows, width);
    params.set_buffer(&format!("{name}.mean"), &mean, &[width])?;
    params.set_buffer(&format!("{name}.std"), &std, &[width])
}

fn buffer(params: &Params, name: &str) -> Result<Tensor> {
    params.get(name).ok_or_else(|| ModelError::Parameter { name: name.into(), problem: "buffer missing".into() })
}

/// Stage 1 loss on the samples `idx`.
pub(crate) fn detector_loss(
    params: &mut Params,
    cfg: &ModelConfig,
    tc: &TrainConfig,
    samples: &[DetectionSample],
    idx: &[usize],
    jitter_rng: &mut ChaCha8Rng,
) -> Result<BatchLoss> {
    let (b, s, m, c1) = (idx.len(), cfg.crop_px, cfg.num_queries, cfg.num_classes + 1);
    let mut rgb: Vec<f32> = idx.iter().flat_map(|&i| samples[i].rgb.iter().copied()).collect();
    for crop in rgb.chunks_exact_mut(3 * s * s) {
        tc.photometric_jitter.apply(crop, s, jitter_rng);
    }
    let evt: Vec<f32> = idx.iter().flat_map(|&i| samples[i].event.iter().copied()).collect();
    let rgb = Tensor::from_vec(rgb, (b, 3, s, s), CPU)?;
    let evt = Tensor::from_vec(evt, (b, 1, s, s), CPU)?;
    let mut g = CandleGraph::new(params);
    let out = arch::detector(&mut g, cfg, &rgb, &evt)?;

    let probs = candle_nn::ops::softmax(&out.logits.detach(), 2)?.flatten_all()?.to_vec1::<f32>()?;
    let boxes = out.boxes.detach().flatten_all()?.to_vec1::<f32>()?;
    let w = MatchWeights { class: tc.match_class_weight, l1: tc.lambda_l1, giou: tc.lambda_giou };
    let mut onehot = vec![0.0f32; b * m * c1];
    let mut weight = vec![tc.no_object_weight; b * m];
    for q in 0..b * m {
        onehot[q * c1 + c1 - 1] = 1.0;
    }
    let (mut sel, mut tgt) = (Vec::new(), Vec::new());
    for (bi, &i) in idx.iter().enumerate() {
        let pb: Vec<[f32; 4]> =
            (0..m).map(|q| boxes[(bi * m + q) * 4..(bi * m + q + 1) * 4].try_into().unwrap_or([0.0; 4])).collect();
        let targets = &samples[i].boxes;
        for (t, q) in match_queries(&probs[bi * m * c1..(bi + 1) * m * c1], &pb, targets, w)? {
            let row = bi * m + q;
            onehot[row * c1 + c1 - 1] = 0.0;
            onehot[row * c1 + targets[t].class] = 1.0;
            weight[row] = 1.0;
            sel.push(row as u32);
            tgt.extend_from_slice(&targets[t].cxcywh);
        }
    }
    let onehot = Tensor::from_vec(onehot, (b, m, c1), CPU)?;
    let weight = Tensor::from_vec(weight, (b, m), CPU)?;
    let ce = weighted_cross_entropy(&out.logits, &onehot, &weight)?;
    let mut total = ce.clone();
    let mut comps = vec![("ce", ce.to_scalar::<f32>()?)];
    if !sel.is_empty() {
        let n = sel.len();
        let sel = Tensor::from_vec(sel, n, CPU)?;
        let pred = out.boxes.reshape((b * m, 4))?.index_select(&sel, 0)?;
        let tgt = Tensor::from_vec(tgt, (n, 4), CPU)?;
        let l1 = ((&pred - &tgt)?.abs()?.sum_all()? / n as f64)?;
        let gl = (giou_loss(&pred, &tgt)?.sum_all()? / n as f64)?;
        comps.push(("l1", l1.to_scalar::<f32>()?));
        comps.push(("giou", gl.to_scalar::<f32>()?));
        total = ((total + (l1 * f64::from(tc.lambda_l1))?)? + (gl * f64::from(tc.lambda_giou))?)?;
    }
    if tc.dense_objectness_weight > 0.0 {
        let logits = &out.proposal_logits;
        let target = dense_targets(cfg, idx.iter().map(|&i| samples[i].boxes.first()));
        let target = Tensor::from_vec(target, (b, cfg.tokens()), CPU)?;
        let ones = Tensor::ones(b, candle_core::DType::F32, CPU)?;
        let l = weighted_cross_entropy(logits, &target, &ones)?;
        comps.push(("dense", l.to_scalar::<f32>()?));
        total = (total + (l * f64::from(tc.dense_objectness_weight))?)?;
    }
    Ok(BatchLoss { total, components: comps })
}

/// One-hot rows `[B · (J + 1)]` of the dense objectness target: index 0 (the
/// class token) for a crop without a drone, else 1 + the row-major index of
/// the patch holding the box centre.
pub(crate) fn dense_targets<'a>(cfg: &ModelConfig, boxes: impl Iterator<Item = Option<&'a BoxTarget>>) -> Vec<f32> {
    let (grid, j1) = (cfg.grid(), cfg.tokens());
    let cell = |v: f32| ((v * grid as f32).floor().max(0.0) as usize).min(grid - 1);
    let mut out = Vec::new();
    for b in boxes {
        let mut row = vec![0.0f32; j1];
        let k = b.map_or(0, |b| 1 + cell(b.cxcywh[1]) * grid + cell(b.cxcywh[0]));
        row[k] = 1.0;
        out.extend(row);
    }
    out
}

/// Fits f2's standardisation from its samples.
pub(crate) fn fit_stage2(params: &mut Params, samples: &[Stage2Sample]) -> Result<()> {
    if samples.is_empty() {
        return Err(ModelError::NoSamples("stage2"));
    }
    let c: Vec<&[f32]> = samples.iter().map(|s| &s.centre_px[..]).collect();
    let o: Vec<&[f32]> = samples.iter().map(|s| &s.x2_orb[..]).collect();
    // Residual of the target w.r.t. f2's base prediction (centre, ORB motion).
    let resid: Vec<[f32; 6]> = samples
        .iter()
        .map(|s| {
            let base = [s.centre_px[0], s.centre_px[1], s.x2_orb[2], s.x2_orb[3], s.x2_orb[4], s.x2_orb[5]];
            std::array::from_fn(|i| s.x2_target[i] - base[i])
        })
        .collect();
    let r: Vec<&[f32]> = resid.iter().map(|r| &r[..]).collect();
    fit(params, "f2.norm_centre", &c, 2)?;
    fit(params, "f2.norm_orb", &o, X2_DIM)?;
    fit(params, "f2.norm_residual", &r, X2_DIM)
}

/// Stage 2 loss: MSE(X̂2, X2) + w · MSE(motion part of X̂2, of X2_ORB), in
/// units of the residual's standard deviation (1.0 = no better than the mean correction).
pub(crate) fn stage2_loss(
    params: &mut Params,
    cfg: &ModelConfig,
    tc: &TrainConfig,
    samples: &[Stage2Sample],
    idx: &[usize],
) -> Result<BatchLoss> {
    let pick = |f: fn(&Stage2Sample) -> &[f32], w| rows_tensor(&idx.iter().map(|&i| f(&samples[i])).collect::<Vec<_>>(), w);
    let centre = pick(|s| &s.centre_px, 2)?;
    let orb = pick(|s| &s.x2_orb, X2_DIM)?;
    let target = pick(|s| &s.x2_target, X2_DIM)?;
    let std = buffer(params, "f2.norm_residual.std")?;
    let mut g = CandleGraph::new(params);
    let pred = heads::f2(&mut g, cfg, &centre, &orb)?;
    let l_x2 = mse(&pred.broadcast_div(&std)?, &target.broadcast_div(&std)?)?;
    let mut comps = vec![("x2_mse", l_x2.to_scalar::<f32>()?)];
    let mut total = l_x2;
    if tc.orb_consistency_weight > 0.0 {
        let p = pred.broadcast_div(&std)?.narrow(1, 2, 4)?;
        let o = orb.broadcast_div(&std)?.narrow(1, 2, 4)?;
        let l_orb = mse(&p, &o)?;
        comps.push(("orb_mse", l_orb.to_scalar::<f32>()?));
        total = (total + (l_orb * f64::from(tc.orb_consistency_weight))?)?;
    }
    Ok(BatchLoss { total, components: comps })
}

/// What f3's MLP predicts for a sample, in physical units:
/// `(ln r + ln α, ṙ, r̈)` from the X3 target and the sample's ray (r the
/// range from the camera centre, α the box's angular size).
fn f3_output_target(s: &Stage3Sample) -> [f32; 3] {
    let x = &s.x3_target;
    let r = range_m(s);
    let o = &s.pixel_ray[2..5];
    let d = [(x[0] - o[0]) / r, (x[1] - o[1]) / r, (x[2] - o[2]) / r];
    let dot = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f32>();
    let range_rate = dot(&x[3..6], &d);
    let speed2 = dot(&x[3..6], &x[3..6]);
    let range_accel = dot(&x[6..9], &d) + (speed2 - range_rate * range_rate) / r;
    [r.ln() + heads::log_angular_size(s.box_size_px, &s.pixel_ray), range_rate, range_accel]
}

/// The target's range from the sample's camera centre, m (at least 1 mm).
fn range_m(s: &Stage3Sample) -> f32 {
    let (x, o) = (&s.x3_target, &s.pixel_ray[2..5]);
    ((x[0] - o[0]).powi(2) + (x[1] - o[1]).powi(2) + (x[2] - o[2]).powi(2)).sqrt().max(1e-3)
}

/// Fits f3's standardisation from its samples.
pub(crate) fn fit_stage3(params: &mut Params, cfg: &ModelConfig, tc: &TrainConfig, samples: &[Stage3Sample]) -> Result<()> {
    if samples.is_empty() {
        return Err(ModelError::NoSamples("stage3"));
    }
    let c1 = cfg.num_classes + 1;
    if let Some(s) = samples.iter().find(|s| s.class_prob.len() != c1) {
        return Err(ModelError::InputSize { what: "Stage3Sample.class_prob".into(), expected: c1, actual: s.class_prob.len() });
    }
    if let Some(s) = samples.iter().find(|s| s.pixel_ray.iter().chain(&s.x3_target).any(|v| !v.is_finite())) {
        return Err(ModelError::InvalidConfig(format!("stage-3 sample with a non-finite ray or target: {s:?}")));
    }
    let a: Vec<&[f32]> = samples.iter().map(|s| &s.x2[..]).collect();
    let b: Vec<&[f32]> = samples.iter().map(|s| &s.box_size_px[..]).collect();
    let angles: Vec<[f32; 1]> = samples.iter().map(|s| [heads::log_angular_size(s.box_size_px, &s.pixel_ray)]).collect();
    let outs: Vec<[f32; 3]> = samples.iter().map(f3_output_target).collect();
    let t: Vec<&[f32]> = samples.iter().map(|s| &s.x3_target[..]).collect();
    fit(params, "f3.norm_x2", &a, X2_DIM)?;
    fit(params, "f3.norm_size", &b, 2)?;
    fit(params, "f3.norm_log_angle", &angles.iter().map(|r| &r[..]).collect::<Vec<_>>(), 1)?;
    if cfg.f3_size_law_hidden.is_some() {
        // The size law's span: the `size_law_quantiles` of the samples'
        // standardised ln α.
        let (mean, std) = moments(&angles.iter().map(|r| &r[..]).collect::<Vec<_>>(), 1);
        let mut z: Vec<f32> = angles.iter().map(|a| (a[0] - mean[0]) / std[0]).filter(|v| v.is_finite()).collect();
        z.sort_by(f32::total_cmp);
        let at = |p: f32| z.get(((z.len().saturating_sub(1)) as f32 * p).round() as usize).copied().unwrap_or(0.0);
        let [lo, hi] = tc.size_law_quantiles;
        params.set_buffer("f3.size_law.log_angle_lo", &[at(lo)], &[1])?;
        params.set_buffer("f3.size_law.log_angle_hi", &[at(hi)], &[1])?;
    }
    fit(params, "f3.norm_out", &outs.iter().map(|r| &r[..]).collect::<Vec<_>>(), 3)?;
    fit(params, "f3.norm_x3", &t, X3_DIM)
}

/// Stage 3 loss: the standardised MSE of what the MLP predicts,
/// `(ln r + ln α, ṙ, r̈)`, against the same quantities of the X3 label.
/// Not the MSE of X3 itself: its velocity `ṙ·d + r·ḋ` grows with r times
/// f2's image-velocity error, and that term alone pulls ranges short
/// (measured: validation ranges 13 m short at 48 m). X3's standardised MSE
/// and ln r's are reported beside it.
pub(crate) fn stage3_loss(
    params: &mut Params,
    cfg: &ModelConfig,
    tc: &TrainConfig,
    samples: &[Stage3Sample],
    idx: &[usize],
) -> Result<BatchLoss> {
    let c1 = cfg.num_classes + 1;
    let x2 = rows_tensor(&idx.iter().map(|&i| &samples[i].x2[..]).collect::<Vec<_>>(), X2_DIM)?;
    let size = rows_tensor(&idx.iter().map(|&i| &samples[i].box_size_px[..]).collect::<Vec<_>>(), 2)?;
    let cls = rows_tensor(&idx.iter().map(|&i| &samples[i].class_prob[..]).collect::<Vec<_>>(), c1)?;
    let ray = rows_tensor(&idx.iter().map(|&i| &samples[i].pixel_ray[..]).collect::<Vec<_>>(), RAY_DIM)?;
    let target = rows_tensor(&idx.iter().map(|&i| &samples[i].x3_target[..]).collect::<Vec<_>>(), X3_DIM)?;
    let ranges: Vec<f32> = idx.iter().map(|&i| range_m(&samples[i])).collect();
    let range = Tensor::from_slice(&ranges, (ranges.len(), 1), CPU)?;
    let outs: Vec<[f32; 3]> = idx.iter().map(|&i| f3_output_target(&samples[i])).collect();
    let outs = rows_tensor(&outs.iter().map(|r| &r[..]).collect::<Vec<_>>(), 3)?;
    let std = buffer(params, "f3.norm_x3.std")?;
    let out_std = buffer(params, "f3.norm_out.std")?;
    let range_std = out_std.narrow(0, 0, 1)?;
    let mut g = CandleGraph::new(params);
    let pred = heads::f3(&mut g, cfg, &x2, &size, &cls, &ray)?;
    // ln r̂ − ln r is the first output's error (ln α cancels).
    let l_range = mse(&pred.log_range.broadcast_div(&range_std)?, &range.log()?.broadcast_div(&range_std)?)?;
    let mut total = mse(&pred.range_state.broadcast_div(&out_std)?, &outs.broadcast_div(&out_std)?)?;
    if tc.stage3_range_loss == RangeLoss::Metres {
        // Replace the ln-range term (a third of the mean) by the range error
        // in metres, in units of the batch's mean range times ln r's spread.
        let mean_range = ranges.iter().sum::<f32>() / ranges.len().max(1) as f32;
        let unit = f64::from(mean_range * range_std.to_vec1::<f32>()?[0]);
        let metres = mse(&(pred.log_range.exp()? / unit)?, &(range / unit)?)?;
        total = ((total - (&l_range / 3.0)?)? + (metres / 3.0)?)?;
    }
    let l_x3 = mse(&pred.x3.broadcast_div(&std)?, &target.broadcast_div(&std)?)?;
    Ok(BatchLoss {
        components: vec![
            ("range_state_mse", total.to_scalar::<f32>()?),
            ("x3_mse", l_x3.to_scalar::<f32>()?),
            ("log_range_mse", l_range.to_scalar::<f32>()?),
        ],
        total,
    })
}

/// One (sample, future) pair of the motion head.
pub(crate) struct MotionRow {
    x3: [f32; 9],
    x2: [f32; 6],
    orb: [f32; 6],
    time: [f32; 1],
    horizon: [f32; 1],
    target: [f32; 3],
}

/// Expands samples into rows, checking horizons.
pub(crate) fn motion_rows(samples: &[MotionSample]) -> Result<Vec<MotionRow>> {
    let mut rows = Vec::new();
    for s in samples {
        for f in &s.futures {
            if !(f.horizon_s.is_finite() && f.horizon_s > 0.0) {
                return Err(ModelError::InvalidConfig(format!("future horizon must be positive, got {}", f.horizon_s)));
            }
            rows.push(MotionRow {
                x3: s.x3,
                x2: s.x2,
                orb: s.x2_orb,
                time: [s.track_time_s],
                horizon: [f.horizon_s],
                target: f.position_m,
            });
        }
    }
    Ok(rows)
}

/// Fits the motion head's standardisation and displacement scale (RMS
/// per-axis displacement per second of horizon).
pub(crate) fn fit_motion(params: &mut Params, rows: &[MotionRow]) -> Result<()> {
    if rows.is_empty() {
        return Err(ModelError::NoSamples("motion"));
    }
    fit(params, "motion.norm_x3", &rows.iter().map(|r| &r.x3[..]).collect::<Vec<_>>(), X3_DIM)?;
    fit(params, "motion.norm_x2", &rows.iter().map(|r| &r.x2[..]).collect::<Vec<_>>(), X2_DIM)?;
    fit(params, "motion.norm_orb", &rows.iter().map(|r| &r.orb[..]).collect::<Vec<_>>(), X2_DIM)?;
    fit(params, "motion.norm_time", &rows.iter().map(|r| &r.time[..]).collect::<Vec<_>>(), 1)?;
    fit(params, "motion.norm_horizon", &rows.iter().map(|r| &r.horizon[..]).collect::<Vec<_>>(), 1)?;
    let ms: f64 = rows
        .iter()
        .map(|r| {
            let d2: f32 = (0..3).map(|a| (r.target[a] - r.x3[a]).powi(2)).sum();
            f64::from(d2 / (3.0 * r.horizon[0] * r.horizon[0]))
        })
        .sum::<f64>()
        / rows.len() as f64;
    let scale = (ms.sqrt() as f32).max(1e-3);
    params.set_buffer("motion.disp_scale", &[scale], &[1])
}

/// Motion-head loss: Gaussian NLL of the normalised displacement.
pub(crate) fn motion_loss(params: &mut Params, cfg: &ModelConfig, rows: &[MotionRow], idx: &[usize]) -> Result<BatchLoss> {
    let pick = |f: fn(&MotionRow) -> &[f32], w| rows_tensor(&idx.iter().map(|&i| f(&rows[i])).collect::<Vec<_>>(), w);
    let x3 = pick(|r| &r.x3, X3_DIM)?;
    let x2 = pick(|r| &r.x2, X2_DIM)?;
    let orb = pick(|r| &r.orb, X2_DIM)?;
    let time = pick(|r| &r.time, 1)?;
    let horizon = pick(|r| &r.horizon, 1)?;
    let target = pick(|r| &r.target, 3)?;
    let mut g = CandleGraph::new(params);
    let mo = heads::motion_head(&mut g, cfg, &x3, &x2, &orb, &time, &horizon)?;
    let disp = (&target - x3.narrow(1, 0, 3)?)?.broadcast_div(&mo.unit_m)?;
    let residual = (disp - &mo.displacement_norm)?;
    let nll = gaussian_nll(&residual, &mo.log_sigma_norm)?;
    let rmse = (&mo.position_m - &target)?.sqr()?.mean_all()?.sqrt()?.to_scalar::<f32>()?;
    Ok(BatchLoss { components: vec![("nll", nll.to_scalar::<f32>()?), ("rmse_m", rmse)], total: nll })
}

/// The shape head's loss: cross-entropy of its size-class logits, each
/// sample weighted by its `weight` (the builder balances the classes within
/// apparent-size bins), normalised by the batch's total weight.
pub(crate) fn shape_loss(params: &mut Params, cfg: &ModelConfig, samples: &[ShapeSample], idx: &[usize]) -> Result<BatchLoss> {
    let head = cfg.shape_head.as_ref().ok_or_else(|| ModelError::InvalidConfig("shape loss without a shape head".into()))?;
    let (p2, s) = (head.crop_px * head.crop_px, head.size_classes);
    let crop = rows_tensor(&idx.iter().map(|&i| &samples[i].crop[..]).collect::<Vec<_>>(), p2)?;
    let mut onehot = vec![0.0f32; idx.len() * s];
    for (r, &i) in idx.iter().enumerate() {
        onehot[r * s + samples[i].size_class] = 1.0;
    }
    let onehot = Tensor::from_vec(onehot, (idx.len(), s), CPU)?;
    let weights: Vec<f32> = idx.iter().map(|&i| samples[i].weight).collect();
    let weights = Tensor::from_vec(weights, idx.len(), CPU)?;
    let mut g = CandleGraph::new(params);
    let logits = arch::shape::shape_logits(&mut g, head, &crop)?;
    let ce = weighted_cross_entropy(&logits, &onehot, &weights)?;
    let accuracy = {
        let l = logits.to_vec2::<f32>()?;
        let hits = idx.iter().zip(&l).filter(|(i, row)| {
            let best = row.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(k, _)| k);
            best == samples[**i].size_class
        });
        hits.count() as f32 / idx.len().max(1) as f32
    };
    Ok(BatchLoss { components: vec![("ce", ce.to_scalar::<f32>()?), ("accuracy", accuracy)], total: ce })
}
