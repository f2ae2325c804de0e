//! Small builders for ONNX protobuf messages (value infos, attributes) and
//! numpy-style shape broadcasting, used by [`super::OnnxGraph`].

use candle_onnx::onnx::{
    AttributeProto, TensorShapeProto, TypeProto, ValueInfoProto, attribute_proto::AttributeType,
    tensor_proto::DataType, tensor_shape_proto, type_proto,
};

use crate::error::{ModelError, Result};

/// A float tensor value info; dimension 0 is the symbolic `batch` when `batched`.
pub(super) fn value_info(name: &str, shape: &[usize], batched: bool) -> ValueInfoProto {
    let dim = shape
        .iter()
        .enumerate()
        .map(|(i, &d)| tensor_shape_proto::Dimension {
            value: Some(if i == 0 && batched {
                tensor_shape_proto::dimension::Value::DimParam("batch".to_string())
            } else {
                tensor_shape_proto::dimension::Value::DimValue(d as i64)
            }),
            denotation: String::new(),
        })
        .collect();
    ValueInfoProto {
        name: name.to_string(),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: DataType::Float as i32,
                shape: Some(TensorShapeProto { dim }),
            })),
            denotation: String::new(),
        }),
        doc_string: String::new(),
    }
}

/// An INT attribute.
pub(super) fn attr_int(name: &str, i: i64) -> AttributeProto {
    AttributeProto { name: name.into(), r#type: AttributeType::Int as i32, i, ..Default::default() }
}

/// An INTS attribute.
pub(super) fn attr_ints(name: &str, ints: Vec<i64>) -> AttributeProto {
    AttributeProto { name: name.into(), r#type: AttributeType::Ints as i32, ints, ..Default::default() }
}

/// A FLOAT attribute.
pub(super) fn attr_float(name: &str, f: f32) -> AttributeProto {
    AttributeProto { name: name.into(), r#type: AttributeType::Float as i32, f, ..Default::default() }
}

/// Numpy broadcast of two shapes.
pub(super) fn broadcast(a: &[usize], b: &[usize]) -> Result<Vec<usize>> {
    let r = a.len().max(b.len());
    let mut out = vec![0; r];
    for (i, o) in out.iter_mut().enumerate() {
        let da = (i + a.len()).checked_sub(r).map_or(1, |j| a[j]);
        let db = (i + b.len()).checked_sub(r).map_or(1, |j| b[j]);
        *o = match (da, db) {
            (x, y) if x == y => x,
            (1, y) => y,
            (x, 1) => x,
            _ => {
                return Err(ModelError::Tensor(candle_core::Error::Msg(format!(
                    "shapes {a:?} and {b:?} do not broadcast"
                ))));
            }
        };
    }
    Ok(out)
}
