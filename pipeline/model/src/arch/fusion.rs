//! Cross-modal fusion: cross-attention with image tokens as queries and event
//! tokens as keys and values (𝔽 = softmax(𝕀_img W_Q (𝕀_evt W_K)ᵀ/√d) 𝕀_evt W_V,
//! multi-head), added to the image tokens, then the residual-MLP Fusion Block
//! `MLP(LN x) + x`.

use crate::arch::layers::{attention, layer_norm, token_mlp};
use crate::config::ModelConfig;
use crate::error::Result;
use crate::graph::Graph;

/// `enc [B, 2, L', D]` (L' ≥ J + 1; padding is dropped here) → fused tokens `[B, J + 1, D]`.
pub fn fuse<G: Graph>(g: &mut G, cfg: &ModelConfig, enc: &G::T) -> Result<G::T> {
    let s = g.shape(enc);
    let (b, d, j1) = (s[0], cfg.dim, cfg.tokens());
    let real = g.slice(enc, 2, 0, j1)?;
    let img = g.slice(&real, 1, 0, 1)?;
    let img = g.reshape(&img, &[b, j1, d])?;
    let evt = g.slice(&real, 1, 1, 2)?;
    let evt = g.reshape(&evt, &[b, j1, d])?;
    let f = attention(g, "det.xattn", &img, &evt, None, d, cfg.attn_heads, None)?;
    let x = g.add(&img, &f)?;
    let u = layer_norm(g, "det.fusion.norm", &x, d, None, cfg.norm_eps)?;
    let m = token_mlp(g, "det.fusion.mlp", &u, d, d * cfg.mlp_ratio, None)?;
    g.add(&x, &m)
}
