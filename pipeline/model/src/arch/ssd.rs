//! The selective state-space scan in Mamba-2's chunked "SSD" form.
//!
//! Recurrence (per sequence g, head h; state `S ∈ ℝ^{P×N}`):
//! `S_t = exp(a_t) · S_{t−1} + x_t ⊗ B_t`, `y_t = S_t · C_t`, where the caller
//! passes `a_t = A_h · Δ_t ≤ 0` and `x_t` already multiplied by `Δ_t` — both
//! input-dependent. Within a chunk of T tokens the output is the quadratic
//! form `(C Bᵀ ∘ exp(segsum(a))) · X`; chunks are linked by a recurrence over
//! chunk-end states written as a masked (nc × nc) matrix product. Only MatMul,
//! CumSum, Exp and constant masks are used, so the graph exports to ONNX
//! exactly. Masks are applied multiplicatively *before* `exp` (exponents above
//! the diagonal become 0, never +∞), so values and gradients stay finite.

use crate::error::{ModelError, Result};
use crate::graph::{Graph, Unary};

fn tril(n: usize, strict: bool) -> Vec<f32> {
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            if j < i || (!strict && j == i) {
                m[i * n + j] = 1.0;
            }
        }
    }
    m
}

/// Chunked SSD. Shapes: `x [G, L, H, P]` (Δ·x), `a [G, L, H]` (A·Δ),
/// `b, c [G, L, N]` (shared by the H heads); `L` a multiple of `chunk`.
/// Returns `y [G, L, H, P]`.
pub fn ssd<G: Graph>(g: &mut G, x: &G::T, a: &G::T, b: &G::T, c: &G::T, chunk: usize) -> Result<G::T> {
    let s = g.shape(x);
    let (gn, l, h, p) = (s[0], s[1], s[2], s[3]);
    let n = g.shape(b)[2];
    if l % chunk != 0 {
        return Err(ModelError::InvalidConfig(format!("SSD length {l} is not a multiple of chunk {chunk}")));
    }
    let (nc, t) = (l / chunk, chunk);

    let xc = g.reshape(x, &[gn, nc, t, h, p])?;
    let xc = g.transpose(&xc, &[0, 3, 1, 2, 4])?; // [G, H, nc, T, P]
    let ac = g.reshape(a, &[gn, nc, t, h])?;
    let ac = g.transpose(&ac, &[0, 3, 1, 2])?; // [G, H, nc, T]
    let bc = g.reshape(b, &[gn, nc, t, n])?;
    let cc = g.reshape(c, &[gn, nc, t, n])?;
    let acs = g.cumsum(&ac, 3)?; // inclusive prefix sums within each chunk

    // 1. Intra-chunk (diagonal blocks): L[i, j] = exp(acs_i − acs_j) for i ≥ j.
    let ai = g.reshape(&acs, &[gn, h, nc, t, 1])?;
    let aj = g.reshape(&acs, &[gn, h, nc, 1, t])?;
    let diff = g.sub(&ai, &aj)?;
    let mask = g.constant(&format!("tril{t}"), &tril(t, false), &[t, t])?;
    let lm = g.mul(&diff, &mask)?;
    let lm = g.unary(&lm, Unary::Exp)?;
    let lm = g.mul(&lm, &mask)?; // [G, H, nc, T, T]
    let bt = g.transpose(&bc, &[0, 1, 3, 2])?;
    let cb = g.matmul(&cc, &bt)?; // [G, nc, T, T]
    let cb = g.reshape(&cb, &[gn, 1, nc, t, t])?;
    let m = g.mul(&cb, &lm)?;
    let y_diag = g.matmul(&m, &xc)?; // [G, H, nc, T, P]

    let y = if nc > 1 {
        // 2. State each chunk leaves behind from its own inputs.
        let last = g.slice(&acs, 3, t - 1, t)?; // [G, H, nc, 1]: chunk totals
        let decay = g.sub(&last, &acs)?;
        let decay = g.unary(&decay, Unary::Exp)?;
        let decay = g.reshape(&decay, &[gn, h, nc, t, 1])?;
        let xd = g.mul(&xc, &decay)?;
        let xdt = g.transpose(&xd, &[0, 1, 2, 4, 3])?; // [G, H, nc, P, T]
        let b5 = g.reshape(&bc, &[gn, 1, nc, t, n])?;
        let states = g.matmul(&xdt, &b5)?; // [G, H, nc, P, N]

        // 3. Chunk recurrence: state entering chunk z = Σ_{c<z} exp(Σ_{k=c+1}^{z−1} tot_k) · states_c.
        let tot = g.reshape(&last, &[gn, h, nc])?;
        let cs = g.cumsum(&tot, 2)?;
        let cs_excl = g.sub(&cs, &tot)?;
        let ez = g.reshape(&cs_excl, &[gn, h, nc, 1])?;
        let ec = g.reshape(&cs, &[gn, h, 1, nc])?;
        let dch = g.sub(&ez, &ec)?;
        let smask = g.constant(&format!("stril{nc}"), &tril(nc, true), &[nc, nc])?;
        let dm = g.mul(&dch, &smask)?;
        let dm = g.unary(&dm, Unary::Exp)?;
        let dm = g.mul(&dm, &smask)?; // [G, H, nc, nc]
        let sflat = g.reshape(&states, &[gn, h, nc, p * n])?;
        let s_in = g.matmul(&dm, &sflat)?;
        let s_in = g.reshape(&s_in, &[gn, h, nc, p, n])?;

        // 4. Entering state → outputs, decayed to each position.
        let s_in_t = g.transpose(&s_in, &[0, 1, 2, 4, 3])?; // [G, H, nc, N, P]
        let c5 = g.reshape(&cc, &[gn, 1, nc, t, n])?;
        let y_off = g.matmul(&c5, &s_in_t)?; // [G, H, nc, T, P]
        let out_decay = g.unary(&acs, Unary::Exp)?;
        let out_decay = g.reshape(&out_decay, &[gn, h, nc, t, 1])?;
        let y_off = g.mul(&y_off, &out_decay)?;
        g.add(&y_diag, &y_off)?
    } else {
        y_diag
    };
    let y = g.transpose(&y, &[0, 2, 3, 1, 4])?; // [G, nc, T, H, P]
    g.reshape(&y, &[gn, l, h, p])
}

/// Reference: the same recurrence, step by step, on plain slices (for tests).
/// Layouts as in [`ssd`], row-major.
#[allow(clippy::too_many_arguments)]
pub fn ssd_reference(
    x: &[f32],
    a: &[f32],
    b: &[f32],
    c: &[f32],
    (gn, l, h, p, n): (usize, usize, usize, usize, usize),
) -> Vec<f32> {
    let mut y = vec![0.0; gn * l * h * p];
    for gi in 0..gn {
        for hi in 0..h {
            let mut state = vec![0.0f32; p * n];
            for t in 0..l {
                let decay = a[(gi * l + t) * h + hi].exp();
                for pi in 0..p {
                    let xv = x[((gi * l + t) * h + hi) * p + pi];
                    let mut acc = 0.0;
                    for ni in 0..n {
                        let s = &mut state[pi * n + ni];
                        *s = decay * *s + xv * b[(gi * l + t) * n + ni];
                        acc += *s * c[(gi * l + t) * n + ni];
                    }
                    y[((gi * l + t) * h + hi) * p + pi] = acc;
                }
            }
        }
    }
    y
}
