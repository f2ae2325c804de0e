//! Dual-branch patch embedding (paper eq. for 𝕀⁰_img, 𝕀⁰_evt): each crop is
//! cut into P × P patches, flattened and projected to D by its own Λ, a
//! learned class token is prepended and a learned positional embedding added.
//! The two branches come out stacked as `[B, 2, L, D]` (branch 0 = RGB,
//! branch 1 = event), zero-padded along L to `cfg.padded_tokens()`.

use crate::arch::layers::linear;
use crate::config::ModelConfig;
use crate::error::Result;
use crate::graph::{Graph, Init};

/// `[B, C, H, W]` → `[B, J, P·P·C]`, patches in row-major grid order, each
/// flattened as (row in patch, column in patch, channel).
pub fn patchify<G: Graph>(g: &mut G, x: &G::T, patch: usize) -> Result<G::T> {
    let s = g.shape(x);
    let (b, c, h, w) = (s[0], s[1], s[2], s[3]);
    let (gh, gw) = (h / patch, w / patch);
    let y = g.reshape(x, &[b, c, gh, patch, gw, patch])?;
    let y = g.transpose(&y, &[0, 2, 4, 3, 5, 1])?;
    g.reshape(&y, &[b, gh * gw, patch * patch * c])
}

fn embed_branch<G: Graph>(g: &mut G, cfg: &ModelConfig, name: &str, x: &G::T) -> Result<G::T> {
    let d = cfg.dim;
    let j = cfg.grid() * cfg.grid();
    let patches = patchify(g, x, cfg.patch_px)?;
    let width = *g.shape(&patches).last().unwrap_or(&1);
    let tokens = linear(g, &format!("{name}.proj"), &patches, width, d, None)?;
    // [cls; tokens] + E_pos, written as pad-then-add so no batch-sized
    // constant is needed: row 0 of the padded tokens is zero.
    let tokens = g.pad_zeros(&tokens, 1, 1, 0)?;
    let cls = g.param(&format!("{name}.cls"), &[1, d], Init::Normal { std: 0.02 })?;
    let cls_rows = g.pad_zeros(&cls, 0, 0, j)?;
    let pos = g.param(&format!("{name}.pos"), &[j + 1, d], Init::Normal { std: 0.02 })?;
    let add = g.add(&cls_rows, &pos)?;
    let seq = g.add(&tokens, &add)?;
    let pad = cfg.padded_tokens() - cfg.tokens();
    let seq = if pad > 0 { g.pad_zeros(&seq, 1, 0, pad)? } else { seq };
    g.unsqueeze(&seq, 1)
}

/// Embeds both crops: `rgb [B, 3, S, S]`, `event [B, 1, S, S]` → `[B, 2, L, D]`.
pub fn dual_patch_embed<G: Graph>(g: &mut G, cfg: &ModelConfig, rgb: &G::T, event: &G::T) -> Result<G::T> {
    let a = embed_branch(g, cfg, "det.embed_img", rgb)?;
    let b = embed_branch(g, cfg, "det.embed_evt", event)?;
    g.concat(&[&a, &b], 1)
}
