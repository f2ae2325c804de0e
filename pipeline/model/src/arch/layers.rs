//! Building blocks shared by every part of the architecture: linear layers
//! (optionally stacked, one weight set per branch/stream, applied in one
//! batched MatMul), LayerNorm, MLPs and multi-head attention.

use crate::error::Result;
use crate::graph::{Graph, Init};

/// Weight-set stacking: `None` for one set, `Some(s)` for `s` sets applied to
/// the `s` entries of the axis just before the token axis (`[.., s, L, d]`).
pub type Stack = Option<usize>;

fn stacked(stack: Stack, shape: &[usize], bias: bool) -> Vec<usize> {
    match stack {
        None => shape.to_vec(),
        Some(s) if bias => {
            let mut v = vec![s, 1];
            v.extend_from_slice(shape);
            v
        }
        Some(s) => {
            let mut v = vec![s];
            v.extend_from_slice(shape);
            v
        }
    }
}

/// `x · W + b` over the last axis, `W: [d_in, d_out]`.
pub fn linear<G: Graph>(g: &mut G, name: &str, x: &G::T, d_in: usize, d_out: usize, stack: Stack) -> Result<G::T> {
    let w = g.param(&format!("{name}.w"), &stacked(stack, &[d_in, d_out], false), Init::FanIn { fan_in: d_in })?;
    let b = g.param(&format!("{name}.b"), &stacked(stack, &[d_out], true), Init::Zeros)?;
    let y = g.matmul(x, &w)?;
    g.add(&y, &b)
}

/// A linear layer over the concatenation of several inputs, computed as a sum
/// of per-input products so inputs of different (broadcastable) leading
/// shapes need no explicit concatenation: `Σᵢ xᵢ · Wᵢ + b`.
pub fn linear_multi<G: Graph>(g: &mut G, name: &str, inputs: &[(&str, &G::T)], d_out: usize) -> Result<G::T> {
    let fan_in: usize = inputs.iter().map(|(_, x)| *g.shape(x).last().unwrap_or(&1)).sum();
    let mut acc: Option<G::T> = None;
    for (part, x) in inputs {
        let d_in = *g.shape(x).last().unwrap_or(&1);
        let w = g.param(&format!("{name}.w_{part}"), &[d_in, d_out], Init::FanIn { fan_in })?;
        let y = g.matmul(x, &w)?;
        acc = Some(match acc {
            None => y,
            Some(a) => g.add(&a, &y)?,
        });
    }
    let b = g.param(&format!("{name}.b"), &[d_out], Init::Zeros)?;
    let acc = acc.ok_or_else(|| crate::error::ModelError::InvalidConfig(format!("{name}: no inputs")))?;
    g.add(&acc, &b)
}

/// LayerNorm over the last axis with learned affine parameters.
pub fn layer_norm<G: Graph>(g: &mut G, name: &str, x: &G::T, d: usize, stack: Stack, eps: f32) -> Result<G::T> {
    let gamma = g.param(&format!("{name}.g"), &stacked(stack, &[d], true), Init::Ones)?;
    let beta = g.param(&format!("{name}.b"), &stacked(stack, &[d], true), Init::Zeros)?;
    g.layer_norm(x, &gamma, &beta, eps)
}

/// Activation of an MLP's hidden layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Act {
    /// max(x, 0) (the paper's R, used by f2, f3 and the motion head).
    Relu,
    /// x·σ(x) (token MLPs).
    Silu,
}

fn act<G: Graph>(g: &mut G, x: &G::T, a: Act) -> Result<G::T> {
    match a {
        Act::Relu => g.unary(x, crate::graph::Unary::Relu),
        Act::Silu => g.silu(x),
    }
}

/// Two-layer token MLP `d → hidden → d`.
pub fn token_mlp<G: Graph>(g: &mut G, name: &str, x: &G::T, d: usize, hidden: usize, stack: Stack) -> Result<G::T> {
    let h = linear(g, &format!("{name}.fc1"), x, d, hidden, stack)?;
    let h = g.silu(&h)?;
    linear(g, &format!("{name}.fc2"), &h, hidden, d, stack)
}

/// An MLP whose first layer reads several named inputs ([`linear_multi`]),
/// then `hidden[1..]`, then a linear output layer of width `d_out`.
pub fn mlp_multi<G: Graph>(
    g: &mut G,
    name: &str,
    inputs: &[(&str, &G::T)],
    hidden: &[usize],
    d_out: usize,
    a: Act,
) -> Result<G::T> {
    let mut h = linear_multi(g, &format!("{name}.l0"), inputs, hidden[0])?;
    h = act(g, &h, a)?;
    for (i, w) in hidden.windows(2).enumerate() {
        h = linear(g, &format!("{name}.l{}", i + 1), &h, w[0], w[1], None)?;
        h = act(g, &h, a)?;
    }
    linear(g, &format!("{name}.out"), &h, *hidden.last().unwrap_or(&d_out), d_out, None)
}

fn swap_last_two(rank: usize) -> Vec<usize> {
    let mut p: Vec<usize> = (0..rank).collect();
    p.swap(rank - 1, rank - 2);
    p
}

fn split_heads<G: Graph>(g: &mut G, x: &G::T, heads: usize) -> Result<G::T> {
    let s = g.shape(x);
    let r = s.len();
    let mut t = s[..r - 1].to_vec();
    t.push(heads);
    t.push(s[r - 1] / heads);
    let y = g.reshape(x, &t)?;
    // [.., L, h, dh] → [.., h, L, dh]
    let mut p: Vec<usize> = (0..r + 1).collect();
    p.swap(r - 2, r - 1);
    g.transpose(&y, &p)
}

fn merge_heads<G: Graph>(g: &mut G, x: &G::T) -> Result<G::T> {
    let s = g.shape(x);
    let r = s.len();
    let mut p: Vec<usize> = (0..r).collect();
    p.swap(r - 3, r - 2);
    let y = g.transpose(x, &p)?;
    let mut t = s[..r - 3].to_vec();
    t.push(s[r - 2]);
    t.push(s[r - 3] * s[r - 1]);
    g.reshape(&y, &t)
}

/// Multi-head scaled dot-product attention: queries from `q_in [.., Lq, d]`,
/// keys and values from `kv_in [.., Lk, d]`; `key_pos` (if any) is added to
/// the keys' input only (DETR style). Leading shapes broadcast.
#[allow(clippy::too_many_arguments)]
pub fn attention<G: Graph>(
    g: &mut G,
    name: &str,
    q_in: &G::T,
    kv_in: &G::T,
    key_pos: Option<&G::T>,
    d: usize,
    heads: usize,
    stack: Stack,
) -> Result<G::T> {
    let k_in = match key_pos {
        Some(p) => g.add(kv_in, p)?,
        None => kv_in.clone(),
    };
    let q = linear(g, &format!("{name}.q"), q_in, d, d, stack)?;
    let k = linear(g, &format!("{name}.k"), &k_in, d, d, stack)?;
    let v = linear(g, &format!("{name}.v"), kv_in, d, d, stack)?;
    let q = split_heads(g, &q, heads)?;
    let k = split_heads(g, &k, heads)?;
    let v = split_heads(g, &v, heads)?;
    let q = g.affine(&q, 1.0 / ((d / heads) as f32).sqrt(), 0.0)?;
    let kt = g.transpose(&k, &swap_last_two(g.shape(&k).len()))?;
    let scores = g.matmul(&q, &kt)?;
    let axis = g.shape(&scores).len() - 1;
    let att = g.softmax(&scores, axis)?;
    let o = g.matmul(&att, &v)?;
    let o = merge_heads(g, &o)?;
    linear(g, &format!("{name}.o"), &o, d, d, stack)
}
