//! Rewrites used only in [`super::WeightMode::Inputs`] graphs, so that
//! `candle_onnx::simple_eval` can interpret them: candle's CPU MatMul takes at
//! most two batch axes and no broadcast strides, and candle-onnx has no
//! constant-mode `Pad`. Such graphs are traced at a fixed batch size.

use super::{Graph, OnnxGraph, OnnxValue};
use crate::error::Result;

impl OnnxGraph<'_> {
    /// `a · b` with both operands expanded to the full batch `batch` and the
    /// batch axes folded into one; `shape` is the result's shape.
    pub(super) fn folded_matmul(
        &mut self,
        a: &OnnxValue,
        b: &OnnxValue,
        batch: &[usize],
        shape: &[usize],
    ) -> Result<OnnxValue> {
        let nb: usize = batch.iter().product();
        let (ra, rb) = (a.shape.len(), b.shape.len());
        let a3 = self.fold(a, batch, nb, a.shape[ra - 2], a.shape[ra - 1])?;
        let b3 = self.fold(b, batch, nb, b.shape[rb - 2], b.shape[rb - 1])?;
        let name = self.node("MatMul", vec![a3.name.clone(), b3.name.clone()], vec![], None);
        let (m, n) = (shape[shape.len() - 2], shape[shape.len() - 1]);
        let y = OnnxValue { name, shape: vec![nb, m, n], batched: a.batched || b.batched };
        self.reshape(&y, shape)
    }

    fn fold(&mut self, x: &OnnxValue, batch: &[usize], nb: usize, rows: usize, cols: usize) -> Result<OnnxValue> {
        let mut full = batch.to_vec();
        full.extend_from_slice(&[rows, cols]);
        let x = if x.shape != full {
            let dims: Vec<i64> = full.iter().map(|&d| d as i64).collect();
            let s = self.ints(&dims);
            let name = self.node("Expand", vec![x.name.clone(), s], vec![], None);
            OnnxValue { name, shape: full, batched: x.batched }
        } else {
            x.clone()
        };
        self.reshape(&x, &[nb, rows, cols])
    }

    /// Zero padding as a concatenation with zero constants of the traced shape.
    pub(super) fn pad_by_concat(&mut self, x: &OnnxValue, axis: usize, before: usize, after: usize) -> Result<OnnxValue> {
        let zeros = |g: &mut Self, side: &str, n: usize| -> Result<Option<OnnxValue>> {
            if n == 0 {
                return Ok(None);
            }
            let mut zs = x.shape.clone();
            zs[axis] = n;
            let count: usize = zs.iter().product();
            g.constant(&format!("zeros{side}{zs:?}"), &vec![0.0; count], &zs).map(Some)
        };
        let head = zeros(self, "b", before)?;
        let tail = zeros(self, "a", after)?;
        let list: Vec<&OnnxValue> = head.iter().chain(std::iter::once(x)).chain(tail.iter()).collect();
        self.concat(&list, axis)
    }
}
