//! The shape head: the airframe's size class from its *shape*.
//!
//! f3's size law turns the box's angular size α into a range through the
//! airframe's physical size, which it reads from the class probabilities.
//! The detector's class head sorted airframes by apparent size: a far
//! m300 (1.4 m) and a near Mavic (0.35 m) of equal pixel size got the same
//! class, so one was put too near and the other too far (measured,
//! pipeline/estimator/RESULTS.md, sessions 7–8). At equal apparent size the
//! pixels still differ — a thin cross with a small core against a compact
//! blob — so this head sees only a grey crop of a window `context` box
//! sides across, resampled to `crop_px × crop_px` and normalised
//! ([`crate::samples::shape_crop`]): the window scales with the box, so the
//! apparent size is gone, and it is trained with weights that balance the
//! classes within each apparent-size bin, so what is left to learn is shape.
//!
//! One frame's crop is weak evidence; the online estimator sums the head's
//! log-probabilities along a track and feeds the result back
//! ([`size_blend`]) as the size class f3 reads, with the light (day /
//! night) still the detector's.

use crate::arch::layers::{Act, mlp_multi};
use crate::config::{ModelConfig, ShapeHeadConfig};
use crate::error::{ModelError, Result};
use crate::graph::Graph;

/// `crop [B, P²]` → size-class logits `[B, S]`.
pub fn shape_logits<G: Graph>(g: &mut G, head: &ShapeHeadConfig, crop: &G::T) -> Result<G::T> {
    mlp_multi(g, "shape.mlp", &[("crop", crop)], &head.hidden, head.size_classes, Act::Relu)
}

/// The class probabilities f3 reads: the detector's `probs [B, M, C + 1]`
/// (classes `size + S · light`, the last "no object") with its size
/// replaced, as far as `weight [B, 1]` says, by the track's `size_prior
/// [B, S]` (probabilities):
/// `(1 − w) · p + w · (p(light) ⊗ prior, p(no object))`, where p(light)
/// sums the detector's probabilities over sizes. At `w = 0` f3 sees the
/// detector's class, as without a shape head.
pub fn size_blend<G: Graph>(g: &mut G, cfg: &ModelConfig, probs: &G::T, size_prior: &G::T, weight: &G::T) -> Result<G::T> {
    let head = cfg.shape_head.as_ref().ok_or_else(|| ModelError::InvalidConfig("size_blend needs a shape head".into()))?;
    let shape = g.shape(probs);
    let (b, m, c) = (shape[0], shape[1], cfg.num_classes);
    let s = head.size_classes;
    let lights = c / s;
    let objects = g.slice(probs, 2, 0, c)?;
    let no_object = g.slice(probs, 2, c, c + 1)?;
    let by_light = g.reshape(&objects, &[b, m, lights, s])?;
    let light = g.mean_keepdim(&by_light, 3)?;
    let light = g.affine(&light, s as f32, 0.0)?; // [B, M, L, 1]
    let prior = g.reshape(size_prior, &[b, 1, 1, s])?;
    let mixed = g.mul(&light, &prior)?;
    let mixed = g.reshape(&mixed, &[b, m, c])?;
    let mixed = g.concat(&[&mixed, &no_object], 2)?;
    let w = g.reshape(weight, &[b, 1, 1])?;
    let delta = g.sub(&mixed, probs)?;
    let delta = g.mul(&delta, &w)?;
    g.add(probs, &delta)
}

/// The same blend on plain numbers (one query): what stage 3 is trained
/// with, and what the tests compare the graph against.
pub fn size_blend_values(cfg: &ModelConfig, probs: &[f32], size_prior: &[f32], weight: f32) -> Result<Vec<f32>> {
    let head = cfg.shape_head.as_ref().ok_or_else(|| ModelError::InvalidConfig("size_blend needs a shape head".into()))?;
    let (c, s) = (cfg.num_classes, head.size_classes);
    if probs.len() != c + 1 || size_prior.len() != s {
        return Err(ModelError::InputSize { what: "class / size probabilities".into(), expected: c + 1 + s, actual: probs.len() + size_prior.len() });
    }
    let mut out = probs.to_vec();
    for l in 0..c / s {
        let light: f32 = probs[l * s..(l + 1) * s].iter().sum();
        for (k, prior) in size_prior.iter().enumerate() {
            let i = l * s + k;
            out[i] = (1.0 - weight) * probs[i] + weight * light * prior;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::EncoderKind;
    use crate::graph::{CandleGraph, Params};
    use candle_core::{Device, Tensor};

    fn cfg() -> ModelConfig {
        ModelConfig {
            num_classes: 4,
            shape_head: Some(ShapeHeadConfig { crop_px: 8, context: 3.0, hidden: vec![8], size_classes: 2, reframe: false }),
            ..ModelConfig::tiny(EncoderKind::Mamba)
        }
    }

    #[test]
    fn the_blend_keeps_the_light_and_the_no_object_share_and_takes_the_prior_size() {
        let cfg = cfg();
        // day small 0.5, day large 0.2, night 0.1 / 0.1, no object 0.1.
        let p = [0.5, 0.2, 0.1, 0.1, 0.1];
        let out = size_blend_values(&cfg, &p, &[0.0, 1.0], 1.0).unwrap();
        for (a, b) in out.iter().zip([0.0, 0.7, 0.0, 0.2, 0.1]) {
            assert!((a - b).abs() < 1e-6, "{out:?}");
        }
        assert_eq!(size_blend_values(&cfg, &p, &[0.3, 0.7], 0.0).unwrap(), p.to_vec());
        let mut params = Params::new(0);
        let mut g = CandleGraph::new(&mut params);
        let cpu = &Device::Cpu;
        let probs = Tensor::from_slice(&[p, p].concat(), (1, 2, 5), cpu).unwrap();
        let prior = Tensor::from_slice(&[0.25f32, 0.75], (1, 2), cpu).unwrap();
        let w = Tensor::from_slice(&[0.6f32], (1, 1), cpu).unwrap();
        let y = size_blend(&mut g, &cfg, &probs, &prior, &w).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let want = size_blend_values(&cfg, &p, &[0.25, 0.75], 0.6).unwrap();
        for (a, b) in y.iter().zip(want.iter().chain(&want)) {
            assert!((a - b).abs() < 1e-6, "{y:?} vs {want:?}");
        }
    }
}
