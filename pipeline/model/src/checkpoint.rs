//! Checkpoints: every parameter and buffer as a safetensors byte buffer
//! (`f32`, little-endian), with the [`ModelConfig`] and the buffer names in
//! its metadata. Bytes in, bytes out: the caller stores them.

use std::collections::HashMap;

use safetensors::{Dtype, SafeTensors, tensor::TensorView};

use crate::config::ModelConfig;
use crate::error::{ModelError, Result};
use crate::graph::Params;

const KEY_CONFIG: &str = "uavcast.model_config";
const KEY_BUFFERS: &str = "uavcast.buffers";
const KEY_SEED: &str = "uavcast.seed";

fn ck<E: std::fmt::Display>(e: E) -> ModelError {
    ModelError::Checkpoint(e.to_string())
}

/// Serialises `params` (and `cfg`) to safetensors bytes.
pub fn save(cfg: &ModelConfig, params: &Params) -> Result<Vec<u8>> {
    let tensors = params.export_tensors()?;
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .into_iter()
        .map(|(n, s, d)| (n, s, d.iter().flat_map(|v| v.to_le_bytes()).collect()))
        .collect();
    let views: Vec<(String, TensorView<'_>)> = bytes
        .iter()
        .map(|(n, s, b)| TensorView::new(Dtype::F32, s.clone(), b).map(|v| (n.clone(), v)).map_err(ck))
        .collect::<Result<_>>()?;
    let buffers: Vec<&String> = bytes.iter().map(|(n, _, _)| n).filter(|n| params.is_buffer(n)).collect();
    let mut meta = HashMap::new();
    meta.insert(KEY_CONFIG.to_string(), serde_json::to_string(cfg).map_err(ck)?);
    meta.insert(KEY_BUFFERS.to_string(), serde_json::to_string(&buffers).map_err(ck)?);
    meta.insert(KEY_SEED.to_string(), params.seed().to_string());
    safetensors::tensor::serialize(views, Some(meta)).map_err(ck)
}

/// Reads bytes written by [`save`].
pub fn load(bytes: &[u8]) -> Result<(ModelConfig, Params)> {
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(ck)?;
    let meta = header.metadata().clone().unwrap_or_default();
    let get = |k: &str| meta.get(k).ok_or_else(|| ModelError::Checkpoint(format!("metadata key `{k}` missing")));
    let cfg: ModelConfig = serde_json::from_str(get(KEY_CONFIG)?).map_err(ck)?;
    cfg.validate()?;
    let buffers: Vec<String> = serde_json::from_str(get(KEY_BUFFERS)?).map_err(ck)?;
    let seed: u64 = get(KEY_SEED)?.parse().map_err(ck)?;
    let st = SafeTensors::deserialize(bytes).map_err(ck)?;
    let mut params = Params::new(seed);
    for (name, view) in st.tensors() {
        if view.dtype() != Dtype::F32 {
            return Err(ModelError::Checkpoint(format!("tensor `{name}` is {:?}, expected F32", view.dtype())));
        }
        let data: Vec<f32> =
            view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        params.insert_tensor(&name, view.shape(), &data, buffers.contains(&name))?;
    }
    Ok((cfg, params))
}
