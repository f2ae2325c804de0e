//! [`CandleGraph`]: eager evaluation of the architecture on candle tensors,
//! and [`Params`], the store of trainable `Var`s and non-trainable buffers.
//!
//! Only ops with a candle backward are used (no `candle_nn` fused norms or
//! `softmax_last_dim`, whose gradients are silently missing): LayerNorm is
//! built from primitives and softmax is `candle_nn::ops::softmax(x, axis)`.

use std::collections::{BTreeMap, HashMap};

use candle_core::{Device, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Graph, Init, Unary, fnv1a};
use crate::error::{ModelError, Result};

/// A tensor's name, shape and row-major values.
pub type NamedTensor = (String, Vec<usize>, Vec<f32>);

/// Trainable parameters (candle `Var`s) and buffers, by name, on the CPU.
#[derive(Debug, Clone)]
pub struct Params {
    seed: u64,
    vars: BTreeMap<String, Var>,
    buffers: BTreeMap<String, Tensor>,
}

impl Params {
    /// An empty store; parameters are created (seeded by `seed` and their
    /// name, independent of creation order) the first time the architecture
    /// asks for them.
    pub fn new(seed: u64) -> Self {
        Self { seed, vars: BTreeMap::new(), buffers: BTreeMap::new() }
    }

    /// The initialisation seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Trainable parameters whose name starts with `prefix`, in name order.
    pub fn vars_with_prefix(&self, prefix: &str) -> Vec<(String, Var)> {
        self.vars
            .iter()
            .filter(|(n, _)| n.starts_with(prefix))
            .map(|(n, v)| (n.clone(), v.clone()))
            .collect()
    }

    /// Names and shapes of every trainable parameter.
    pub fn parameter_shapes(&self) -> Vec<(String, Vec<usize>)> {
        self.vars.iter().map(|(n, v)| (n.clone(), v.dims().to_vec())).collect()
    }

    /// Number of trainable scalars, optionally only under `prefix`.
    pub fn num_parameters(&self, prefix: &str) -> usize {
        self.vars.iter().filter(|(n, _)| n.starts_with(prefix)).map(|(_, v)| v.elem_count()).sum()
    }

    /// A parameter's or buffer's current value.
    pub fn get(&self, name: &str) -> Option<Tensor> {
        self.vars
            .get(name)
            .map(|v| v.as_tensor().detach())
            .or_else(|| self.buffers.get(name).cloned())
    }

    /// Sets (or creates) a non-trainable buffer.
    pub fn set_buffer(&mut self, name: &str, data: &[f32], shape: &[usize]) -> Result<()> {
        let t = Tensor::from_slice(data, shape, &Device::Cpu)?;
        self.buffers.insert(name.to_string(), t);
        Ok(())
    }

    /// All tensors (parameters and buffers) as row-major `f32` with shapes, in name order.
    pub fn export_tensors(&self) -> Result<Vec<NamedTensor>> {
        let mut out = Vec::with_capacity(self.vars.len() + self.buffers.len());
        for (n, v) in &self.vars {
            out.push((n.clone(), v.dims().to_vec(), v.as_tensor().flatten_all()?.to_vec1::<f32>()?));
        }
        for (n, b) in &self.buffers {
            out.push((n.clone(), b.dims().to_vec(), b.flatten_all()?.to_vec1::<f32>()?));
        }
        out.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(out)
    }

    /// Inserts a tensor, as a buffer or as a trainable parameter.
    pub(crate) fn insert_tensor(&mut self, name: &str, shape: &[usize], data: &[f32], buffer: bool) -> Result<()> {
        let t = Tensor::from_slice(data, shape, &Device::Cpu)?;
        if buffer {
            self.buffers.insert(name.to_string(), t);
        } else {
            self.vars.insert(name.to_string(), Var::from_tensor(&t)?);
        }
        Ok(())
    }

    /// Whether `name` is a buffer.
    pub fn is_buffer(&self, name: &str) -> bool {
        self.buffers.contains_key(name)
    }

    fn init_tensor(&self, name: &str, shape: &[usize], init: Init) -> Result<Tensor> {
        let n: usize = shape.iter().product();
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ fnv1a(name.as_bytes()));
        let data: Vec<f32> = match init {
            Init::Zeros => vec![0.0; n],
            Init::Ones => vec![1.0; n],
            Init::Const(c) => vec![c; n],
            Init::Normal { std } => (0..n).map(|_| std * standard_normal(&mut rng)).collect(),
            Init::FanIn { fan_in } => {
                let bound = 1.0 / (fan_in.max(1) as f32).sqrt();
                (0..n).map(|_| rng.gen_range(-bound..bound)).collect()
            }
            Init::LogUniform { lo, hi } => (0..n).map(|_| rng.gen_range(lo..hi).ln()).collect(),
            Init::InverseSoftplusLogUniform { min, max } => (0..n)
                .map(|_| {
                    let dt = (rng.gen_range(min.ln()..max.ln())).exp();
                    // softplus⁻¹(dt) = dt + ln(1 − e^−dt)
                    dt + (-(-dt).exp_m1()).ln()
                })
                .collect(),
        };
        Ok(Tensor::from_vec(data, shape, &Device::Cpu)?)
    }
}

fn standard_normal(rng: &mut ChaCha8Rng) -> f32 {
    // Box–Muller; u1 in (0, 1].
    let u1: f32 = 1.0 - rng.r#gen::<f32>();
    let u2: f32 = rng.r#gen::<f32>();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

/// Eager candle backend over a [`Params`] store.
pub struct CandleGraph<'a> {
    params: &'a mut Params,
    consts: HashMap<String, Tensor>,
    /// Parameters enter the graph detached from their `Var`s, so no op
    /// records its inputs for a backward pass.
    detached: bool,
}

impl<'a> CandleGraph<'a> {
    /// A backend that reads (and on first use creates) parameters in
    /// `params`, for training: every result keeps its inputs for the
    /// backward pass.
    pub fn new(params: &'a mut Params) -> Self {
        Self { params, consts: HashMap::new(), detached: false }
    }

    /// The same graph for inference: parameters are used detached (the
    /// same storage), so every intermediate is freed as soon as the
    /// architecture is done with it instead of living as long as the
    /// outputs. The values are the same; nothing can be differentiated.
    pub fn inference(params: &'a mut Params) -> Self {
        Self { params, consts: HashMap::new(), detached: true }
    }

    fn use_var(&self, v: &Var) -> Tensor {
        if self.detached { v.as_tensor().detach() } else { v.as_tensor().clone() }
    }
}

fn contiguous_broadcast(t: &Tensor, dims: &[usize]) -> Result<Tensor> {
    let t = if t.dims() == dims { t.clone() } else { t.broadcast_as(dims)? };
    Ok(if t.is_contiguous() { t } else { t.contiguous()? })
}

impl Graph for CandleGraph<'_> {
    type T = Tensor;

    fn shape(&self, x: &Tensor) -> Vec<usize> {
        x.dims().to_vec()
    }

    fn param(&mut self, name: &str, shape: &[usize], init: Init) -> Result<Tensor> {
        if let Some(v) = self.params.vars.get(name) {
            if v.dims() != shape {
                return Err(ModelError::Parameter {
                    name: name.to_string(),
                    problem: format!("expected shape {shape:?}, stored {:?}", v.dims()),
                });
            }
            return Ok(self.use_var(v));
        }
        let t = self.params.init_tensor(name, shape, init)?;
        let v = Var::from_tensor(&t)?;
        let out = self.use_var(&v);
        self.params.vars.insert(name.to_string(), v);
        Ok(out)
    }

    fn buffer(&mut self, name: &str, shape: &[usize], fill: f32) -> Result<Tensor> {
        if let Some(b) = self.params.buffers.get(name) {
            if b.dims() != shape {
                return Err(ModelError::Parameter {
                    name: name.to_string(),
                    problem: format!("expected buffer shape {shape:?}, stored {:?}", b.dims()),
                });
            }
            return Ok(b.clone());
        }
        let t = Tensor::full(fill, shape, &Device::Cpu)?;
        self.params.buffers.insert(name.to_string(), t.clone());
        Ok(t)
    }

    fn constant(&mut self, key: &str, data: &[f32], shape: &[usize]) -> Result<Tensor> {
        if let Some(t) = self.consts.get(key) {
            return Ok(t.clone());
        }
        let t = Tensor::from_slice(data, shape, &Device::Cpu)?;
        self.consts.insert(key.to_string(), t.clone());
        Ok(t)
    }

    fn add(&mut self, a: &Tensor, b: &Tensor) -> Result<Tensor> {
        Ok(a.broadcast_add(b)?)
    }
    fn sub(&mut self, a: &Tensor, b: &Tensor) -> Result<Tensor> {
        Ok(a.broadcast_sub(b)?)
    }
    fn mul(&mut self, a: &Tensor, b: &Tensor) -> Result<Tensor> {
        Ok(a.broadcast_mul(b)?)
    }
    fn div(&mut self, a: &Tensor, b: &Tensor) -> Result<Tensor> {
        Ok(a.broadcast_div(b)?)
    }
    fn affine(&mut self, x: &Tensor, mul: f32, add: f32) -> Result<Tensor> {
        Ok(x.affine(f64::from(mul), f64::from(add))?)
    }

    fn unary(&mut self, x: &Tensor, op: Unary) -> Result<Tensor> {
        Ok(match op {
            Unary::Exp => x.exp()?,
            Unary::Log => x.log()?,
            Unary::Abs => x.abs()?,
            Unary::Neg => x.neg()?,
            Unary::Relu => x.relu()?,
            Unary::Sigmoid => candle_nn::ops::sigmoid(x)?,
            Unary::Sqrt => x.sqrt()?,
        })
    }

    fn silu(&mut self, x: &Tensor) -> Result<Tensor> {
        Ok(x.silu()?)
    }

    fn matmul(&mut self, a: &Tensor, b: &Tensor) -> Result<Tensor> {
        let (ad, bd) = (a.dims(), b.dims());
        let (ra, rb) = (ad.len(), bd.len());
        if ra < 2 || rb < 2 {
            return Err(ModelError::Tensor(candle_core::Error::Msg(format!(
                "matmul needs rank ≥ 2, got {ad:?} and {bd:?}"
            ))));
        }
        let rank = ra.max(rb);
        let mut batch = vec![1usize; rank - 2];
        for (i, slot) in batch.iter_mut().enumerate() {
            let pa = (i + ra).checked_sub(rank).filter(|&j| j < ra - 2).map_or(1, |j| ad[j]);
            let pb = (i + rb).checked_sub(rank).filter(|&j| j < rb - 2).map_or(1, |j| bd[j]);
            *slot = pa.max(pb);
        }
        let mut sa = batch.clone();
        sa.extend_from_slice(&ad[ra - 2..]);
        let mut sb = batch.clone();
        sb.extend_from_slice(&bd[rb - 2..]);
        let a = contiguous_broadcast(a, &sa)?;
        let b = contiguous_broadcast(b, &sb)?;
        if batch.len() <= 1 {
            return Ok(a.matmul(&b)?);
        }
        // candle's CPU matmul takes at most two batch axes: flatten them.
        let nb: usize = batch.iter().product();
        let (m, k, n) = (ad[ra - 2], ad[ra - 1], bd[rb - 1]);
        let y = a.reshape((nb, m, k))?.matmul(&b.reshape((nb, k, n))?)?;
        let mut so = batch;
        so.extend_from_slice(&[m, n]);
        Ok(y.reshape(so)?)
    }

    fn reshape(&mut self, x: &Tensor, shape: &[usize]) -> Result<Tensor> {
        let x = if x.is_contiguous() { x.clone() } else { x.contiguous()? };
        Ok(x.reshape(shape)?)
    }

    fn transpose(&mut self, x: &Tensor, perm: &[usize]) -> Result<Tensor> {
        Ok(x.permute(perm)?.contiguous()?)
    }

    fn concat(&mut self, xs: &[&Tensor], axis: usize) -> Result<Tensor> {
        Ok(Tensor::cat(xs, axis)?)
    }

    fn slice(&mut self, x: &Tensor, axis: usize, start: usize, end: usize) -> Result<Tensor> {
        Ok(x.narrow(axis, start, end - start)?)
    }

    fn index_select(&mut self, x: &Tensor, axis: usize, key: &str, indices: &[i64]) -> Result<Tensor> {
        let k = format!("idx:{key}");
        let idx = match self.consts.get(&k) {
            Some(t) => t.clone(),
            None => {
                let u: Vec<u32> = indices.iter().map(|&i| i as u32).collect();
                let t = Tensor::from_vec(u, indices.len(), &Device::Cpu)?;
                self.consts.insert(k, t.clone());
                t
            }
        };
        let x = if x.is_contiguous() { x.clone() } else { x.contiguous()? };
        Ok(x.index_select(&idx, axis)?)
    }

    fn pad_zeros(&mut self, x: &Tensor, axis: usize, before: usize, after: usize) -> Result<Tensor> {
        Ok(x.pad_with_zeros(axis, before, after)?)
    }

    fn softmax(&mut self, x: &Tensor, axis: usize) -> Result<Tensor> {
        Ok(candle_nn::ops::softmax(x, axis)?)
    }

    fn cumsum(&mut self, x: &Tensor, axis: usize) -> Result<Tensor> {
        Ok(x.cumsum(axis)?)
    }

    fn mean_keepdim(&mut self, x: &Tensor, axis: usize) -> Result<Tensor> {
        Ok(x.mean_keepdim(axis)?)
    }

    fn layer_norm(&mut self, x: &Tensor, gamma: &Tensor, beta: &Tensor, eps: f32) -> Result<Tensor> {
        let last = x.rank() - 1;
        let mean = x.mean_keepdim(last)?;
        let centred = x.broadcast_sub(&mean)?;
        let var = centred.sqr()?.mean_keepdim(last)?;
        let inv = (var + f64::from(eps))?.sqrt()?.recip()?;
        Ok(centred.broadcast_mul(&inv)?.broadcast_mul(gamma)?.broadcast_add(beta)?)
    }
}
