//! Training losses on candle tensors (training only; never exported), all
//! from ops with a backward:
//!
//! - DETR: weighted cross-entropy over all queries (matched → their class,
//!   the rest → "no object" with weight `no_object_weight`), plus λ1·L1 and
//!   λ2·(1 − GIoU) on matched boxes, normalised by the number of targets;
//! - MSE for stages 2 and 3 (in standardised units);
//! - Gaussian negative log-likelihood for the motion head, isotropic in 3-D:
//!   `½‖r‖² e^{−2s} + 3s` per sample with `s = log σ`, which is minimised by
//!   the calibrated σ (`σ² = E‖r‖²/3`).

use candle_core::{D, Tensor};

use crate::error::Result;

/// `log softmax` along the last axis (the max is subtracted, detached, for stability).
pub fn log_softmax_last(x: &Tensor) -> Result<Tensor> {
    let max = x.max_keepdim(D::Minus1)?.detach();
    let shifted = x.broadcast_sub(&max)?;
    let lse = shifted.exp()?.sum_keepdim(D::Minus1)?.log()?;
    Ok(shifted.broadcast_sub(&lse)?)
}

/// Σ w · CE(logits, onehot) / Σ w. `logits, onehot: [.., C]`, `weights: [..]`.
pub fn weighted_cross_entropy(logits: &Tensor, onehot: &Tensor, weights: &Tensor) -> Result<Tensor> {
    let logp = log_softmax_last(logits)?;
    let ce = (logp * onehot)?.sum(D::Minus1)?.neg()?;
    let num = (ce * weights)?.sum_all()?;
    let den = weights.sum_all()?;
    Ok(num.broadcast_div(&den)?)
}

fn xyxy(b: &Tensor) -> Result<(Tensor, Tensor, Tensor, Tensor)> {
    let cx = b.narrow(1, 0, 1)?;
    let cy = b.narrow(1, 1, 1)?;
    let hw = (b.narrow(1, 2, 1)? * 0.5)?;
    let hh = (b.narrow(1, 3, 1)? * 0.5)?;
    Ok(((&cx - &hw)?, (&cy - &hh)?, (&cx + &hw)?, (&cy + &hh)?))
}

/// `1 − GIoU` per row of `pred, target: [N, 4]` `(cx, cy, w, h)` → `[N, 1]`.
pub fn giou_loss(pred: &Tensor, target: &Tensor) -> Result<Tensor> {
    let (px0, py0, px1, py1) = xyxy(pred)?;
    let (tx0, ty0, tx1, ty1) = xyxy(target)?;
    let area_p = ((&px1 - &px0)? * (&py1 - &py0)?)?;
    let area_t = ((&tx1 - &tx0)? * (&ty1 - &ty0)?)?;
    let iw = (px1.minimum(&tx1)? - px0.maximum(&tx0)?)?.relu()?;
    let ih = (py1.minimum(&ty1)? - py0.maximum(&ty0)?)?.relu()?;
    let inter = (iw * ih)?;
    let union = ((area_p + area_t)? - &inter)?;
    let union = (union + 1e-7)?;
    let cw = (px1.maximum(&tx1)? - px0.minimum(&tx0)?)?;
    let ch = (py1.maximum(&ty1)? - py0.minimum(&ty0)?)?;
    let enclosing = ((cw * ch)? + 1e-7)?;
    let iou = (&inter / &union)?;
    let giou = (iou - ((&enclosing - &union)? / &enclosing)?)?;
    Ok(giou.affine(-1.0, 1.0)?)
}

/// Mean squared error over all entries.
pub fn mse(pred: &Tensor, target: &Tensor) -> Result<Tensor> {
    Ok((pred - target)?.sqr()?.mean_all()?)
}

/// Isotropic 3-D Gaussian NLL (up to a constant), averaged over rows:
/// `residual [N, 3]`, `log_sigma [N, 1]`, both in the same units.
pub fn gaussian_nll(residual: &Tensor, log_sigma: &Tensor) -> Result<Tensor> {
    let sq = residual.sqr()?.sum_keepdim(1)?;
    let inv_var = (log_sigma * -2.0)?.exp()?;
    let nll = ((sq * inv_var)? * 0.5)? + (log_sigma * 3.0)?;
    Ok(nll?.mean_all()?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn giou_loss_matches_scalar_giou() {
        let p = [[0.5f32, 0.5, 1.0, 1.0], [0.5, 0.5, 1.0, 1.0], [0.3, 0.4, 0.2, 0.1]];
        let t = [[0.5f32, 0.5, 1.0, 1.0], [1.0, 0.5, 1.0, 1.0], [0.35, 0.42, 0.1, 0.3]];
        let pt = Tensor::new(&p, &Device::Cpu).unwrap();
        let tt = Tensor::new(&t, &Device::Cpu).unwrap();
        let l = giou_loss(&pt, &tt).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        for i in 0..3 {
            let want = 1.0 - crate::hungarian::giou(p[i], t[i]);
            assert!((l[i] - want).abs() < 1e-5, "row {i}: {} vs {want}", l[i]);
        }
    }

    #[test]
    fn nll_is_minimised_by_the_calibrated_sigma() {
        // Residuals with E‖r‖² = 3·0.25 → optimal σ = 0.5.
        let r = Tensor::new(&[[0.5f32, -0.5, 0.5], [-0.5, 0.5, -0.5]], &Device::Cpu).unwrap();
        let at = |s: f32| {
            let ls = Tensor::new(&[[s.ln()], [s.ln()]], &Device::Cpu).unwrap();
            gaussian_nll(&r, &ls).unwrap().to_scalar::<f32>().unwrap()
        };
        assert!(at(0.5) < at(0.45) && at(0.5) < at(0.55));
    }
}
