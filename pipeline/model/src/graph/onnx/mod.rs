//! [`OnnxGraph`]: records the architecture's op calls as an ONNX (opset 17)
//! graph, with the parameters either baked in as initializers (serving) or
//! declared as graph inputs (to feed candle `Var`s through
//! `candle_onnx::simple_eval`).
//!
//! Dimension 0 of every tensor that depends on a graph input is the batch:
//! inputs and outputs declare it symbolic (`batch`), and reshapes of such
//! tensors write −1 there, so one exported model serves any batch size.

use std::collections::HashSet;

use candle_onnx::onnx::{
    AttributeProto, GraphProto, ModelProto, NodeProto, OperatorSetIdProto, TensorProto, ValueInfoProto,
    tensor_proto::DataType,
};

use super::onnx_proto::{attr_float, attr_int, attr_ints, broadcast, value_info};
use super::{Graph, Init, Params, Unary};
use crate::error::{ModelError, Result};

/// ONNX opset the exporter targets.
pub const OPSET: i64 = 17;

mod lowering;

/// Where parameters go in the recorded graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightMode {
    /// Baked in as initializers (the serving model); LayerNorm is emitted as
    /// the fused `LayerNormalization` op.
    Initializers,
    /// Declared as graph inputs named like the parameters (training through
    /// `candle_onnx::simple_eval`); LayerNorm is decomposed because candle-onnx
    /// lacks `LayerNormalization`.
    Inputs,
}

/// A value in the recorded graph.
#[derive(Debug, Clone)]
pub struct OnnxValue {
    name: String,
    shape: Vec<usize>,
    batched: bool,
}

impl OnnxValue {
    /// The ONNX value name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// Records op calls into an ONNX graph.
pub struct OnnxGraph<'a> {
    params: &'a Params,
    mode: WeightMode,
    nodes: Vec<NodeProto>,
    initializers: Vec<TensorProto>,
    inputs: Vec<ValueInfoProto>,
    outputs: Vec<ValueInfoProto>,
    known: HashSet<String>,
    weight_inputs: Vec<String>,
    counter: usize,
}

impl<'a> OnnxGraph<'a> {
    /// A recorder reading parameter values (and shapes) from `params`.
    pub fn new(params: &'a Params, mode: WeightMode) -> Self {
        Self {
            params,
            mode,
            nodes: Vec::new(),
            initializers: Vec::new(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            known: HashSet::new(),
            weight_inputs: Vec::new(),
            counter: 0,
        }
    }

    /// Declares a batched graph input (dimension 0 symbolic).
    pub fn input(&mut self, name: &str, shape: &[usize]) -> OnnxValue {
        self.inputs.push(value_info(name, shape, true));
        self.known.insert(name.to_string());
        OnnxValue { name: name.to_string(), shape: shape.to_vec(), batched: true }
    }

    /// Marks `x` as a graph output called `name`.
    pub fn output(&mut self, name: &str, x: &OnnxValue) {
        self.node("Identity", vec![x.name.clone()], vec![], Some(name.to_string()));
        self.outputs.push(value_info(name, &x.shape, x.batched));
    }

    /// Names of the parameters declared as graph inputs ([`WeightMode::Inputs`]).
    pub fn weight_inputs(&self) -> &[String] {
        &self.weight_inputs
    }

    /// Number of recorded nodes.
    pub fn num_nodes(&self) -> usize {
        self.nodes.len()
    }

    /// The finished model.
    pub fn finish(self, graph_name: &str, doc: &str) -> ModelProto {
        ModelProto {
            ir_version: 8,
            opset_import: vec![OperatorSetIdProto { domain: String::new(), version: OPSET }],
            producer_name: "uavcast-model".into(),
            producer_version: env!("CARGO_PKG_VERSION").into(),
            doc_string: doc.into(),
            graph: Some(GraphProto {
                node: self.nodes,
                name: graph_name.into(),
                initializer: self.initializers,
                input: self.inputs,
                output: self.outputs,
                ..Default::default()
            }),
            ..Default::default()
        }
    }

    fn node(&mut self, op: &str, inputs: Vec<String>, attribute: Vec<AttributeProto>, out: Option<String>) -> String {
        let out = out.unwrap_or_else(|| {
            self.counter += 1;
            format!("{}_{}", op.to_lowercase(), self.counter)
        });
        self.nodes.push(NodeProto {
            input: inputs,
            output: vec![out.clone()],
            name: out.clone(),
            op_type: op.into(),
            attribute,
            ..Default::default()
        });
        out
    }

    fn init_f32(&mut self, name: &str, shape: &[usize], data: Vec<f32>) {
        if self.known.insert(name.to_string()) {
            self.initializers.push(TensorProto {
                dims: shape.iter().map(|&d| d as i64).collect(),
                data_type: DataType::Float as i32,
                float_data: data,
                name: name.into(),
                ..Default::default()
            });
        }
    }

    fn init_i64(&mut self, name: &str, shape: &[usize], data: Vec<i64>) -> String {
        if self.known.insert(name.to_string()) {
            self.initializers.push(TensorProto {
                dims: shape.iter().map(|&d| d as i64).collect(),
                data_type: DataType::Int64 as i32,
                int64_data: data,
                name: name.into(),
                ..Default::default()
            });
        }
        name.to_string()
    }

    fn ints(&mut self, v: &[i64]) -> String {
        let key = format!("i64[{}]", v.iter().map(i64::to_string).collect::<Vec<_>>().join(","));
        self.init_i64(&key, &[v.len()], v.to_vec())
    }

    fn scalar(&mut self, v: f32) -> String {
        let name = format!("f32:{:08x}", v.to_bits());
        self.init_f32(&name, &[], vec![v]);
        name
    }

    fn stored(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
        let t = self.params.get(name).ok_or_else(|| ModelError::Parameter {
            name: name.to_string(),
            problem: "not in the parameter store (train or load a checkpoint before exporting)".into(),
        })?;
        if t.dims() != shape {
            return Err(ModelError::Parameter {
                name: name.to_string(),
                problem: format!("expected shape {shape:?}, stored {:?}", t.dims()),
            });
        }
        Ok(t.flatten_all()?.to_vec1::<f32>()?)
    }

    fn binary(&mut self, op: &str, a: &OnnxValue, b: &OnnxValue) -> Result<OnnxValue> {
        let shape = broadcast(&a.shape, &b.shape)?;
        let name = self.node(op, vec![a.name.clone(), b.name.clone()], vec![], None);
        Ok(OnnxValue { name, shape, batched: a.batched || b.batched })
    }

    fn same(&mut self, op: &str, x: &OnnxValue, extra: Vec<String>, attrs: Vec<AttributeProto>) -> OnnxValue {
        let mut inputs = vec![x.name.clone()];
        inputs.extend(extra);
        let name = self.node(op, inputs, attrs, None);
        OnnxValue { name, shape: x.shape.clone(), batched: x.batched }
    }
}

impl Graph for OnnxGraph<'_> {
    type T = OnnxValue;

    fn shape(&self, x: &OnnxValue) -> Vec<usize> {
        x.shape.clone()
    }

    fn param(&mut self, name: &str, shape: &[usize], _init: Init) -> Result<OnnxValue> {
        let data = self.stored(name, shape)?;
        match self.mode {
            WeightMode::Initializers => self.init_f32(name, shape, data),
            WeightMode::Inputs => {
                if self.known.insert(name.to_string()) {
                    self.inputs.push(value_info(name, shape, false));
                    self.weight_inputs.push(name.to_string());
                }
            }
        }
        Ok(OnnxValue { name: name.into(), shape: shape.to_vec(), batched: false })
    }

    fn buffer(&mut self, name: &str, shape: &[usize], _fill: f32) -> Result<OnnxValue> {
        let data = self.stored(name, shape)?;
        self.init_f32(name, shape, data);
        Ok(OnnxValue { name: name.into(), shape: shape.to_vec(), batched: false })
    }

    fn constant(&mut self, key: &str, data: &[f32], shape: &[usize]) -> Result<OnnxValue> {
        let name = format!("const:{key}");
        self.init_f32(&name, shape, data.to_vec());
        Ok(OnnxValue { name, shape: shape.to_vec(), batched: false })
    }

    fn add(&mut self, a: &OnnxValue, b: &OnnxValue) -> Result<OnnxValue> {
        self.binary("Add", a, b)
    }
    fn sub(&mut self, a: &OnnxValue, b: &OnnxValue) -> Result<OnnxValue> {
        self.binary("Sub", a, b)
    }
    fn mul(&mut self, a: &OnnxValue, b: &OnnxValue) -> Result<OnnxValue> {
        self.binary("Mul", a, b)
    }
    fn div(&mut self, a: &OnnxValue, b: &OnnxValue) -> Result<OnnxValue> {
        self.binary("Div", a, b)
    }

    fn affine(&mut self, x: &OnnxValue, mul: f32, add: f32) -> Result<OnnxValue> {
        let mut y = x.clone();
        if mul != 1.0 {
            let s = self.scalar(mul);
            y = self.same("Mul", &y, vec![s], vec![]);
        }
        if add != 0.0 {
            let s = self.scalar(add);
            y = self.same("Add", &y, vec![s], vec![]);
        }
        Ok(y)
    }

    fn unary(&mut self, x: &OnnxValue, op: Unary) -> Result<OnnxValue> {
        let op = match op {
            Unary::Exp => "Exp",
            Unary::Log => "Log",
            Unary::Abs => "Abs",
            Unary::Neg => "Neg",
            Unary::Relu => "Relu",
            Unary::Sigmoid => "Sigmoid",
            Unary::Sqrt => "Sqrt",
        };
        Ok(self.same(op, x, vec![], vec![]))
    }

    fn matmul(&mut self, a: &OnnxValue, b: &OnnxValue) -> Result<OnnxValue> {
        let (ra, rb) = (a.shape.len(), b.shape.len());
        if ra < 2 || rb < 2 || a.shape[ra - 1] != b.shape[rb - 2] {
            return Err(ModelError::Tensor(candle_core::Error::Msg(format!(
                "matmul shapes {:?} × {:?}",
                a.shape, b.shape
            ))));
        }
        let batch = broadcast(&a.shape[..ra - 2], &b.shape[..rb - 2])?;
        let mut shape = batch.clone();
        shape.push(a.shape[ra - 2]);
        shape.push(b.shape[rb - 1]);
        let needs_lowering = batch.len() > 1 || a.shape[..ra - 2] != b.shape[..rb - 2];
        if self.mode == WeightMode::Inputs && needs_lowering {
            return self.folded_matmul(a, b, &batch, &shape);
        }
        let name = self.node("MatMul", vec![a.name.clone(), b.name.clone()], vec![], None);
        Ok(OnnxValue { name, shape, batched: a.batched || b.batched })
    }

    fn reshape(&mut self, x: &OnnxValue, shape: &[usize]) -> Result<OnnxValue> {
        let (n_in, n_out): (usize, usize) = (x.shape.iter().product(), shape.iter().product());
        if n_in != n_out {
            return Err(ModelError::Tensor(candle_core::Error::Msg(format!(
                "reshape {:?} → {shape:?} changes the element count",
                x.shape
            ))));
        }
        let mut target: Vec<i64> = shape.iter().map(|&d| d as i64).collect();
        if x.batched && !target.is_empty() {
            target[0] = -1;
        }
        let s = self.ints(&target);
        let name = self.node("Reshape", vec![x.name.clone(), s], vec![], None);
        Ok(OnnxValue { name, shape: shape.to_vec(), batched: x.batched })
    }

    fn transpose(&mut self, x: &OnnxValue, perm: &[usize]) -> Result<OnnxValue> {
        let shape = perm.iter().map(|&p| x.shape[p]).collect();
        let attrs = vec![attr_ints("perm", perm.iter().map(|&p| p as i64).collect())];
        let name = self.node("Transpose", vec![x.name.clone()], attrs, None);
        Ok(OnnxValue { name, shape, batched: x.batched })
    }

    fn concat(&mut self, xs: &[&OnnxValue], axis: usize) -> Result<OnnxValue> {
        let mut shape = xs[0].shape.clone();
        shape[axis] = xs.iter().map(|x| x.shape[axis]).sum();
        let batched = xs.iter().any(|x| x.batched);
        let names = xs.iter().map(|x| x.name.clone()).collect();
        let name = self.node("Concat", names, vec![attr_int("axis", axis as i64)], None);
        Ok(OnnxValue { name, shape, batched })
    }

    fn slice(&mut self, x: &OnnxValue, axis: usize, start: usize, end: usize) -> Result<OnnxValue> {
        let (s, e, a) = (self.ints(&[start as i64]), self.ints(&[end as i64]), self.ints(&[axis as i64]));
        let mut shape = x.shape.clone();
        shape[axis] = end - start;
        let name = self.node("Slice", vec![x.name.clone(), s, e, a], vec![], None);
        Ok(OnnxValue { name, shape, batched: x.batched })
    }

    fn index_select(&mut self, x: &OnnxValue, axis: usize, key: &str, indices: &[i64]) -> Result<OnnxValue> {
        let idx = self.init_i64(&format!("idx:{key}"), &[indices.len()], indices.to_vec());
        let mut shape = x.shape.clone();
        shape[axis] = indices.len();
        let name = self.node("Gather", vec![x.name.clone(), idx], vec![attr_int("axis", axis as i64)], None);
        Ok(OnnxValue { name, shape, batched: x.batched })
    }

    fn pad_zeros(&mut self, x: &OnnxValue, axis: usize, before: usize, after: usize) -> Result<OnnxValue> {
        let r = x.shape.len();
        if self.mode == WeightMode::Inputs {
            return self.pad_by_concat(x, axis, before, after);
        }
        let mut pads = vec![0i64; 2 * r];
        pads[axis] = before as i64;
        pads[r + axis] = after as i64;
        let p = self.ints(&pads);
        let mut shape = x.shape.clone();
        shape[axis] += before + after;
        let name = self.node("Pad", vec![x.name.clone(), p], vec![], None);
        Ok(OnnxValue { name, shape, batched: x.batched })
    }

    fn softmax(&mut self, x: &OnnxValue, axis: usize) -> Result<OnnxValue> {
        Ok(self.same("Softmax", x, vec![], vec![attr_int("axis", axis as i64)]))
    }

    fn cumsum(&mut self, x: &OnnxValue, axis: usize) -> Result<OnnxValue> {
        let a = self.init_i64(&format!("axis:{axis}"), &[], vec![axis as i64]);
        Ok(self.same("CumSum", x, vec![a], vec![]))
    }

    fn mean_keepdim(&mut self, x: &OnnxValue, axis: usize) -> Result<OnnxValue> {
        let attrs = vec![attr_ints("axes", vec![axis as i64]), attr_int("keepdims", 1)];
        let mut shape = x.shape.clone();
        shape[axis] = 1;
        let name = self.node("ReduceMean", vec![x.name.clone()], attrs, None);
        Ok(OnnxValue { name, shape, batched: x.batched })
    }

    fn layer_norm(&mut self, x: &OnnxValue, gamma: &OnnxValue, beta: &OnnxValue, eps: f32) -> Result<OnnxValue> {
        let last = x.shape.len() - 1;
        let d = x.shape[last];
        if self.mode == WeightMode::Inputs {
            let mean = self.mean_keepdim(x, last)?;
            let c = self.sub(x, &mean)?;
            let sq = self.mul(&c, &c)?;
            let var = self.mean_keepdim(&sq, last)?;
            let var = self.affine(&var, 1.0, eps)?;
            let sd = self.unary(&var, Unary::Sqrt)?;
            let n = self.div(&c, &sd)?;
            let n = self.mul(&n, gamma)?;
            return self.add(&n, beta);
        }
        // LayerNormalization wants scale/bias of the normalised shape [D];
        // stacked (per-branch) affine parameters are applied afterwards.
        let plain = gamma.shape != [d] || beta.shape != [d];
        let (g, b) = if plain {
            let ones = self.constant(&format!("ones{d}"), &vec![1.0; d], &[d])?;
            let zeros = self.constant(&format!("zeros{d}"), &vec![0.0; d], &[d])?;
            (ones, zeros)
        } else {
            (gamma.clone(), beta.clone())
        };
        let attrs = vec![attr_int("axis", -1), attr_float("epsilon", eps)];
        let y = self.same("LayerNormalization", x, vec![g.name, b.name], attrs);
        if plain {
            let y = self.mul(&y, gamma)?;
            self.add(&y, beta)
        } else {
            Ok(y)
        }
    }
}
