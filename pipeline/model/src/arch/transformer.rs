//! The `transformer-encoder` ablation: standard pre-norm self-attention
//! blocks in place of the Mamba blocks, both branches batched (`[B, 2, L, D]`,
//! weights stacked per branch).

use crate::arch::layers::{attention, layer_norm, token_mlp};
use crate::config::ModelConfig;
use crate::error::Result;
use crate::graph::Graph;

/// `depth` blocks `h ← h + MHA(LN h)`, `h ← h + MLP(LN h)`, then a final LayerNorm.
pub fn transformer_encoder<G: Graph>(g: &mut G, cfg: &ModelConfig, h: &G::T) -> Result<G::T> {
    let d = cfg.dim;
    let mut h = h.clone();
    for i in 0..cfg.depth {
        let name = format!("det.tf{i}");
        let u = layer_norm(g, &format!("{name}.norm1"), &h, d, Some(2), cfg.norm_eps)?;
        let a = attention(g, &format!("{name}.attn"), &u, &u, None, d, cfg.attn_heads, Some(2))?;
        h = g.add(&h, &a)?;
        let u = layer_norm(g, &format!("{name}.norm2"), &h, d, Some(2), cfg.norm_eps)?;
        let m = token_mlp(g, &format!("{name}.mlp"), &u, d, d * cfg.mlp_ratio, Some(2))?;
        h = g.add(&h, &m)?;
    }
    layer_norm(g, "det.enc_norm", &h, d, Some(2), cfg.norm_eps)
}
