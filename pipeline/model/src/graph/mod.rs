//! The op vocabulary the architecture is written in, and its two backends.
//!
//! The architecture ([`crate::arch`]) is written once, generic over [`Graph`].
//! [`CandleGraph`] evaluates it eagerly on candle tensors (training: the
//! parameters are candle `Var`s, so `backward()` reaches all of them);
//! [`OnnxGraph`] records the same calls as ONNX nodes (serving: the trained
//! parameters become initializers). A parity test runs both on the same
//! inputs. Every op here has a direct ONNX (opset 17) counterpart that ONNX
//! Runtime executes; composite ops (SiLU, softplus) are default methods built
//! from the primitives so both backends compute the same formula.
//!
//! Conventions: shapes are static except dimension 0, which carries the batch
//! wherever a tensor depends on a graph input; tensors that depend only on
//! parameters have no batch dimension and broadcast (numpy rules, aligned
//! right) against batched ones.

mod candle;
pub mod onnx;
mod onnx_proto;

pub use self::candle::{CandleGraph, Params};
pub use self::onnx::{OnnxGraph, WeightMode};

use crate::error::Result;

/// Element-wise unary ops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unary {
    /// eˣ.
    Exp,
    /// ln x.
    Log,
    /// |x|.
    Abs,
    /// −x.
    Neg,
    /// max(x, 0).
    Relu,
    /// 1 / (1 + e⁻ˣ).
    Sigmoid,
    /// √x.
    Sqrt,
}

/// How a parameter is initialised when a [`Params`] store first sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Init {
    /// All zeros.
    Zeros,
    /// All ones.
    Ones,
    /// A constant.
    Const(f32),
    /// Normal(0, std²).
    Normal {
        /// Standard deviation.
        std: f32,
    },
    /// Uniform(−1/√fan_in, 1/√fan_in) (PyTorch's `nn.Linear` default).
    FanIn {
        /// Input width.
        fan_in: usize,
    },
    /// Mamba's A: `A_log = ln U(lo, hi)` so that `A = −exp(A_log) ∈ [−hi, −lo]`.
    LogUniform {
        /// Smallest |A|.
        lo: f32,
        /// Largest |A|.
        hi: f32,
    },
    /// Mamba's Δ bias: `softplus⁻¹(Δ)` with Δ log-uniform in `[min, max]`.
    InverseSoftplusLogUniform {
        /// Smallest Δ.
        min: f32,
        /// Largest Δ.
        max: f32,
    },
}

/// The op vocabulary. `T` is a tensor handle: a candle tensor or an ONNX value name.
pub trait Graph {
    /// Tensor handle.
    type T: Clone;

    /// Static shape of `x` (dimension 0 as traced).
    fn shape(&self, x: &Self::T) -> Vec<usize>;
    /// A trainable parameter, created with `init` the first time it is seen.
    fn param(&mut self, name: &str, shape: &[usize], init: Init) -> Result<Self::T>;
    /// A non-trainable buffer (feature statistics) with a default fill.
    fn buffer(&mut self, name: &str, shape: &[usize], fill: f32) -> Result<Self::T>;
    /// A constant (masks, index tables); `key` identifies it for reuse.
    fn constant(&mut self, key: &str, data: &[f32], shape: &[usize]) -> Result<Self::T>;

    /// a + b (broadcast).
    fn add(&mut self, a: &Self::T, b: &Self::T) -> Result<Self::T>;
    /// a − b (broadcast).
    fn sub(&mut self, a: &Self::T, b: &Self::T) -> Result<Self::T>;
    /// a · b element-wise (broadcast).
    fn mul(&mut self, a: &Self::T, b: &Self::T) -> Result<Self::T>;
    /// a / b element-wise (broadcast).
    fn div(&mut self, a: &Self::T, b: &Self::T) -> Result<Self::T>;
    /// x · mul + add with scalar constants.
    fn affine(&mut self, x: &Self::T, mul: f32, add: f32) -> Result<Self::T>;
    /// Element-wise unary op.
    fn unary(&mut self, x: &Self::T, op: Unary) -> Result<Self::T>;
    /// Matrix product over the last two axes, batch axes broadcast.
    fn matmul(&mut self, a: &Self::T, b: &Self::T) -> Result<Self::T>;
    /// Reshape to `shape` (same element count).
    fn reshape(&mut self, x: &Self::T, shape: &[usize]) -> Result<Self::T>;
    /// Permute axes.
    fn transpose(&mut self, x: &Self::T, perm: &[usize]) -> Result<Self::T>;
    /// Concatenate along `axis`.
    fn concat(&mut self, xs: &[&Self::T], axis: usize) -> Result<Self::T>;
    /// `x[.., start..end, ..]` along `axis`.
    fn slice(&mut self, x: &Self::T, axis: usize, start: usize, end: usize) -> Result<Self::T>;
    /// Select `indices` along `axis` (a constant gather); `key` names the index table.
    fn index_select(&mut self, x: &Self::T, axis: usize, key: &str, indices: &[i64]) -> Result<Self::T>;
    /// Zero-pad `axis` with `before` and `after` entries.
    fn pad_zeros(&mut self, x: &Self::T, axis: usize, before: usize, after: usize) -> Result<Self::T>;
    /// Softmax along `axis`.
    fn softmax(&mut self, x: &Self::T, axis: usize) -> Result<Self::T>;
    /// Inclusive prefix sum along `axis`.
    fn cumsum(&mut self, x: &Self::T, axis: usize) -> Result<Self::T>;
    /// Mean along `axis`, kept as size 1.
    fn mean_keepdim(&mut self, x: &Self::T, axis: usize) -> Result<Self::T>;
    /// LayerNorm over the last axis with affine `gamma`, `beta`.
    fn layer_norm(&mut self, x: &Self::T, gamma: &Self::T, beta: &Self::T, eps: f32) -> Result<Self::T>;

    /// SiLU: x · σ(x).
    fn silu(&mut self, x: &Self::T) -> Result<Self::T> {
        let s = self.unary(x, Unary::Sigmoid)?;
        self.mul(x, &s)
    }

    /// Numerically stable softplus: max(x, 0) + ln(1 + e^−|x|).
    fn softplus(&mut self, x: &Self::T) -> Result<Self::T> {
        let relu = self.unary(x, Unary::Relu)?;
        let abs = self.unary(x, Unary::Abs)?;
        let e = self.affine(&abs, -1.0, 0.0)?;
        let e = self.unary(&e, Unary::Exp)?;
        let l = self.affine(&e, 1.0, 1.0)?;
        let l = self.unary(&l, Unary::Log)?;
        self.add(&relu, &l)
    }

    /// Insert a size-1 axis at `axis`.
    fn unsqueeze(&mut self, x: &Self::T, axis: usize) -> Result<Self::T> {
        let mut s = self.shape(x);
        s.insert(axis, 1);
        self.reshape(x, &s)
    }
}

/// FNV-1a 64-bit hash, used to derive per-parameter seeds that do not depend
/// on creation order.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
