//! DETR-style decoder with an encoder proposal (as in two-stage
//! Deformable DETR, in a soft, exportable form):
//!
//! 1. **proposal**: a linear objectness logit per fused token; its softmax
//!    over the J + 1 tokens (the class token standing for "no drone in this
//!    crop") weights a pooled proposal feature and a reference point (the
//!    expected patch centre; the class token's is the crop centre);
//! 2. **queries**: M learned object queries, each plus the projected
//!    proposal feature, attend (self-attention, then cross-attention to the
//!    fused tokens with learned memory positions, then an MLP; pre-norm)
//!    over `decoder_layers` layers;
//! 3. **heads**: class logits (C + 1, the last is "no object"; plus a
//!    learned row times the proposal's class-token weight) and a box
//!    `(cx, cy, w, h)`: the centre is the reference point moved by at most
//!    ±2 patches (`(σ(h) − ½) · 4 / grid`), the size `σ(h) ∈ (0, 1)`, all in
//!    crop units.
//!
//! Why: with learned queries alone, DETR's set loss must teach every query to
//! find a 1–10 px target by content before the class head can learn
//! anything. Measured on the simulator (`examples/detector_lab`, 600 steps ×
//! 16 crops): the class cross-entropy did not move (0.61 → 0.62) and the best
//! query hit the drone within 8 px on 10–16 % of crops. The proposal, also
//! trained by the dense objectness loss of stage 1, hands each query the
//! drone token's feature and position directly.

use crate::arch::layers::{attention, layer_norm, linear, token_mlp};
use crate::config::ModelConfig;
use crate::error::Result;
use crate::graph::{Graph, Init, Unary};

/// Decoder outputs.
pub struct DetrOut<T> {
    /// `[B, M, C + 1]` class logits.
    pub logits: T,
    /// `[B, M, 4]` boxes `(cx, cy, w, h)` in crop units.
    pub boxes: T,
    /// `[B, J + 1]` proposal logits (token 0: no drone; then the patches in
    /// row-major grid order).
    pub proposal_logits: T,
}

/// `[J + 1, 2]` reference point of each token in crop units: the crop centre
/// for the class token, then each patch's centre.
fn token_centres(cfg: &ModelConfig) -> Vec<f32> {
    let grid = cfg.grid();
    let mut c = vec![0.5, 0.5];
    for r in 0..grid {
        for col in 0..grid {
            c.push((col as f32 + 0.5) / grid as f32);
            c.push((r as f32 + 0.5) / grid as f32);
        }
    }
    c
}

/// Runs the decoder over `memory [B, J + 1, D]`.
pub fn detr_decoder<G: Graph>(g: &mut G, cfg: &ModelConfig, memory: &G::T) -> Result<DetrOut<G::T>> {
    let (d, m, heads, eps) = (cfg.dim, cfg.num_queries, cfg.attn_heads, cfg.norm_eps);
    let (b, j1) = (g.shape(memory)[0], cfg.tokens());
    // No bias: the softmax over tokens is shift-invariant (a bias would get no gradient).
    let w = g.param("det.proposal.w", &[d, 1], Init::FanIn { fan_in: d })?;
    let logit = g.matmul(memory, &w)?;
    let proposal_logits = g.reshape(&logit, &[b, j1])?;
    let row = g.reshape(&logit, &[b, 1, j1])?;
    let weight = g.softmax(&row, 2)?;
    let pooled = g.matmul(&weight, memory)?; // [B, 1, D]
    let centres = g.constant("det.token_centres", &token_centres(cfg), &[j1, 2])?;
    let reference = g.matmul(&weight, &centres)?; // [B, 1, 2]

    let queries = g.param("det.dec.queries", &[m, d], Init::Normal { std: 1.0 })?;
    let content = linear(g, "det.dec.proposal_in", &pooled, d, d, None)?;
    let mut z = g.add(&queries, &content)?; // [B, M, D]
    let mem_pos = g.param("det.dec.mem_pos", &[j1, d], Init::Normal { std: 0.02 })?;
    for i in 0..cfg.decoder_layers {
        let name = format!("det.dec{i}");
        let u = layer_norm(g, &format!("{name}.norm1"), &z, d, None, eps)?;
        let a = attention(g, &format!("{name}.self"), &u, &u, None, d, heads, None)?;
        z = g.add(&z, &a)?;
        let u = layer_norm(g, &format!("{name}.norm2"), &z, d, None, eps)?;
        let a = attention(g, &format!("{name}.cross"), &u, memory, Some(&mem_pos), d, heads, None)?;
        z = g.add(&z, &a)?;
        let u = layer_norm(g, &format!("{name}.norm3"), &z, d, None, eps)?;
        let f = token_mlp(g, &format!("{name}.mlp"), &u, d, d * cfg.mlp_ratio, None)?;
        z = g.add(&z, &f)?;
    }
    let z = layer_norm(g, "det.dec.norm", &z, d, None, eps)?;
    // The class head also sees the proposal's "no drone" weight (the class
    // token's share), through a learned row added to the logits.
    let none = g.slice(&weight, 2, 0, 1)?; // [B, 1, 1]
    let from_proposal = g.param("det.class_from_proposal", &[1, cfg.num_classes + 1], Init::Zeros)?;
    let bias = g.matmul(&none, &from_proposal)?; // [B, 1, C + 1]
    let logits = linear(g, "det.class_head", &z, d, cfg.num_classes + 1, None)?;
    let logits = g.add(&logits, &bias)?;
    let h = linear(g, "det.box_head.l0", &z, d, d, None)?;
    let h = g.unary(&h, Unary::Relu)?;
    let h = linear(g, "det.box_head.l1", &h, d, d, None)?;
    let h = g.unary(&h, Unary::Relu)?;
    let h = linear(g, "det.box_head.out", &h, d, 4, None)?;
    let s = g.unary(&h, Unary::Sigmoid)?;
    let shift = g.slice(&s, 2, 0, 2)?;
    let shift = g.affine(&shift, 4.0 / cfg.grid() as f32, -2.0 / cfg.grid() as f32)?;
    let centre = g.add(&reference, &shift)?;
    let size = g.slice(&s, 2, 2, 4)?;
    let boxes = g.concat(&[&centre, &size], 2)?;
    Ok(DetrOut { logits, boxes, proposal_logits })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn token_centres_put_the_class_token_at_the_crop_centre_then_patches_row_major() {
        let cfg = ModelConfig::tiny(crate::config::EncoderKind::Mamba); // 16 px, 4-px patches: 4 × 4
        let c = token_centres(&cfg);
        assert_eq!(c.len(), 2 * cfg.tokens());
        assert_eq!(&c[..2], &[0.5, 0.5]);
        assert_eq!(&c[2..4], &[0.125, 0.125]); // patch (row 0, col 0)
        assert_eq!(&c[4..6], &[0.375, 0.125]); // patch (row 0, col 1)
        assert_eq!(&c[2 * 5..2 * 5 + 2], &[0.125, 0.375]); // patch (row 1, col 0)
    }
}
