//! Bidirectional Vision-Mamba encoder (Vim), both branches and both scan
//! directions batched into one set of ops.
//!
//! One block, per branch (RGB, event), as in Vim's "bimamba v2":
//! `h ← h + W_out( ½(y_fwd + flip(y_bwd)) ⊙ SiLU(z) )` with
//! `[x, z] = W_in LN(h)`; each direction has its *own* causal depthwise
//! convolution, selective projection `x ↦ (Δ, B, C)`, Δ bias, A and D, and
//! the backward direction scans the flipped sequence. The selective SSM is
//! Mamba-2's: per head a scalar `A_h < 0`, per token an input-dependent
//! `Δ_t = softplus(W_Δ x_t + b_Δ)`, `B_t`, `C_t` (shared by the heads), run in
//! the chunked SSD form ([`crate::arch::ssd`]).
//!
//! The four streams (RGB fwd, event fwd, RGB bwd, event bwd) share every op:
//! direction-specific weights are stacked `[4, ..]`, branch-specific ones
//! `[2, ..]`. Padding tokens (to a multiple of the chunk) get `x = 0` and
//! `Δ = 0`, which makes them exact no-ops for the state in both directions.

use crate::arch::layers::{layer_norm, linear};
use crate::arch::ssd::ssd;
use crate::config::ModelConfig;
use crate::error::Result;
use crate::graph::{Graph, Init, Unary};

/// Per-token masks of the padded sequence: `[L, 1]` token mask and
/// `[4, L, 1]` per-stream mask (flipped for the backward streams).
fn masks<G: Graph>(g: &mut G, cfg: &ModelConfig) -> Result<(G::T, G::T)> {
    let (l, real) = (cfg.padded_tokens(), cfg.tokens());
    let m: Vec<f32> = (0..l).map(|i| if i < real { 1.0 } else { 0.0 }).collect();
    let rev: Vec<f32> = m.iter().rev().copied().collect();
    let tok = g.constant(&format!("tokmask{l}"), &m, &[l, 1])?;
    let mut streams = Vec::with_capacity(4 * l);
    for s in 0..4 {
        streams.extend_from_slice(if s < 2 { &m } else { &rev });
    }
    let st = g.constant(&format!("streammask{l}"), &streams, &[4, l, 1])?;
    Ok((tok, st))
}

fn reversed(l: usize) -> Vec<i64> {
    (0..l as i64).rev().collect()
}

/// One bidirectional block on `h [B, 2, L, D]`.
fn block<G: Graph>(g: &mut G, cfg: &ModelConfig, name: &str, h: &G::T, tok: &G::T, smask: &G::T) -> Result<G::T> {
    let (d, e, heads, p, n, k) =
        (cfg.dim, cfg.mamba_inner(), cfg.mamba_heads(), cfg.mamba_head_dim, cfg.mamba_state, cfg.mamba_conv_kernel);
    let s = g.shape(h);
    let (b, l) = (s[0], s[2]);
    let rev_key = format!("rev{l}");

    let u = layer_norm(g, &format!("{name}.norm"), h, d, Some(2), cfg.norm_eps)?;
    let xz = linear(g, &format!("{name}.in_proj"), &u, d, 2 * e, Some(2))?;
    let x = g.slice(&xz, 3, 0, e)?;
    let z = g.slice(&xz, 3, e, 2 * e)?;
    let x = g.mul(&x, tok)?;
    let xr = g.index_select(&x, 2, &rev_key, &reversed(l))?;
    let xs = g.concat(&[&x, &xr], 1)?; // [B, 4, L, E]

    // Causal depthwise convolution, one kernel per stream and channel.
    let xp = g.pad_zeros(&xs, 2, k - 1, 0)?;
    let w = g.param(&format!("{name}.conv.w"), &[4, k, e], Init::FanIn { fan_in: k })?;
    let mut acc: Option<G::T> = None;
    for j in 0..k {
        let tap = g.slice(&xp, 2, j, j + l)?;
        let wj = g.slice(&w, 1, j, j + 1)?;
        let term = g.mul(&tap, &wj)?;
        acc = Some(match acc {
            None => term,
            Some(a) => g.add(&a, &term)?,
        });
    }
    let cb = g.param(&format!("{name}.conv.b"), &[4, 1, e], Init::Zeros)?;
    let conv = g.add(acc.as_ref().unwrap_or(&xs), &cb)?;
    let xc = g.silu(&conv)?;

    // Input-dependent Δ, B, C.
    let dbc = linear(g, &format!("{name}.x_proj"), &xc, e, heads + 2 * n, Some(4))?;
    let dt = g.slice(&dbc, 3, 0, heads)?;
    let bm = g.slice(&dbc, 3, heads, heads + n)?;
    let cm = g.slice(&dbc, 3, heads + n, heads + 2 * n)?;
    let dt_bias = g.param(
        &format!("{name}.dt_bias"),
        &[4, 1, heads],
        Init::InverseSoftplusLogUniform { min: 1e-3, max: 1e-1 },
    )?;
    let dt = g.add(&dt, &dt_bias)?;
    let dt = g.softplus(&dt)?;
    let dt = g.mul(&dt, smask)?; // Δ = 0 on padding
    let a_log = g.param(&format!("{name}.a_log"), &[4, 1, heads], Init::LogUniform { lo: 1.0, hi: 16.0 })?;
    let a = g.unary(&a_log, Unary::Exp)?;
    let a = g.affine(&a, -1.0, 0.0)?;
    let adt = g.mul(&dt, &a)?; // [B, 4, L, H]

    let xh = g.reshape(&xc, &[b, 4, l, heads, p])?;
    let dt5 = g.reshape(&dt, &[b, 4, l, heads, 1])?;
    let xdt = g.mul(&xh, &dt5)?;
    let xg = g.reshape(&xdt, &[b * 4, l, heads, p])?;
    let ag = g.reshape(&adt, &[b * 4, l, heads])?;
    let bg = g.reshape(&bm, &[b * 4, l, n])?;
    let cg = g.reshape(&cm, &[b * 4, l, n])?;
    let y = ssd(g, &xg, &ag, &bg, &cg, cfg.ssd_chunk)?;
    let y = g.reshape(&y, &[b, 4, l, e])?;
    let dskip = g.param(&format!("{name}.d"), &[4, 1, e], Init::Ones)?;
    let skip = g.mul(&xc, &dskip)?;
    let y = g.add(&y, &skip)?;

    let yf = g.slice(&y, 1, 0, 2)?;
    let yb = g.slice(&y, 1, 2, 4)?;
    let yb = g.index_select(&yb, 2, &rev_key, &reversed(l))?;
    let ym = g.add(&yf, &yb)?;
    let ym = g.affine(&ym, 0.5, 0.0)?;
    let gate = g.silu(&z)?;
    let ym = g.mul(&ym, &gate)?;
    let out = linear(g, &format!("{name}.out_proj"), &ym, e, d, Some(2))?;
    g.add(h, &out)
}

/// `depth` bidirectional blocks and a final LayerNorm on `h [B, 2, L, D]`.
pub fn mamba_encoder<G: Graph>(g: &mut G, cfg: &ModelConfig, h: &G::T) -> Result<G::T> {
    let (tok, smask) = masks(g, cfg)?;
    let mut h = h.clone();
    for i in 0..cfg.depth {
        h = block(g, cfg, &format!("det.mamba{i}"), &h, &tok, &smask)?;
    }
    layer_norm(g, "det.enc_norm", &h, cfg.dim, Some(2), cfg.norm_eps)
}
