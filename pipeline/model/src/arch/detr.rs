//! DETR-style decoder: M learned object queries attend (self-attention, then
//! cross-attention to the fused tokens, then an MLP; pre-norm) over
//! `decoder_layers` layers; two parallel heads give class logits
//! (C + 1, the last is "no object") and a box `(cx, cy, w, h) ∈ [0, 1]⁴`
//! normalised to the crop.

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
}

/// Runs the decoder over `memory [B, J + 1, D]`.
pub fn detr_decoder<G: Graph>(g: &mut G, cfg: &ModelConfig, memory: &G::T) -> Result<DetrOut<G::T>> {
    let (d, m, heads, eps) = (cfg.dim, cfg.num_queries, cfg.attn_heads, cfg.norm_eps);
    let mut z = g.param("det.dec.queries", &[m, d], Init::Normal { std: 1.0 })?;
    let mem_pos = g.param("det.dec.mem_pos", &[cfg.tokens(), d], Init::Normal { std: 0.02 })?;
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
    let logits = linear(g, "det.class_head", &z, d, cfg.num_classes + 1, None)?;
    let h = linear(g, "det.box_head.l0", &z, d, d, None)?;
    let h = g.unary(&h, Unary::Relu)?;
    let h = linear(g, "det.box_head.l1", &h, d, d, None)?;
    let h = g.unary(&h, Unary::Relu)?;
    let h = linear(g, "det.box_head.out", &h, d, 4, None)?;
    let boxes = g.unary(&h, Unary::Sigmoid)?;
    Ok(DetrOut { logits, boxes })
}
