use std::collections::HashMap;
use std::time::Instant;

use candle_core::{Device, Tensor};
use uavcast_model::arch::detector;
use uavcast_model::graph::{CandleGraph, OnnxGraph, Params, WeightMode};
use uavcast_model::{EncoderKind, ModelConfig};

#[test]
#[ignore]
fn speed() {
    for enc in [EncoderKind::Mamba, EncoderKind::TransformerEncoder] {
        let cfg = ModelConfig { encoder: enc, ..ModelConfig::default() };
        let b = 8;
        let s = cfg.crop_px;
        let rgb = Tensor::randn(0f32, 1.0, (b, 3, s, s), &Device::Cpu).unwrap();
        let evt = Tensor::randn(0f32, 1.0, (b, 1, s, s), &Device::Cpu).unwrap();
        let mut params = Params::new(0);
        for i in 0..3 {
            let t = Instant::now();
            let mut g = CandleGraph::new(&mut params);
            let out = detector(&mut g, &cfg, &rgb, &evt).unwrap();
            let loss = (out.boxes.sum_all().unwrap() + out.logits.sqr().unwrap().sum_all().unwrap()).unwrap();
            let t1 = t.elapsed();
            let grads = loss.backward().unwrap();
            println!("{enc:?} native b={b} iter {i}: fwd {:?} fwd+bwd {:?} ({} grads)", t1, t.elapsed(), params.vars_with_prefix("").iter().filter(|(_, v)| grads.get(v).is_some()).count());
        }
        println!("params {}", params.num_parameters(""));
        let (model, names) = {
            let mut g = OnnxGraph::new(&params, WeightMode::Inputs);
            let r = g.input("rgb", &[b, 3, s, s]);
            let e = g.input("event", &[b, 1, s, s]);
            let out = detector(&mut g, &cfg, &r, &e).unwrap();
            g.output("boxes", &out.boxes);
            g.output("logits", &out.logits);
            let names = g.weight_inputs().to_vec();
            println!("nodes {}", g.num_nodes());
            (g.finish("det", ""), names)
        };
        let vars: HashMap<String, candle_core::Var> = params.vars_with_prefix("").into_iter().collect();
        for i in 0..3 {
            let t = Instant::now();
            let mut inputs = HashMap::new();
            inputs.insert("rgb".to_string(), rgb.clone());
            inputs.insert("event".to_string(), evt.clone());
            for n in &names {
                inputs.insert(n.clone(), vars[n].as_tensor().clone());
            }
            let out = candle_onnx::simple_eval(&model, inputs).unwrap();
            let loss = (out["boxes"].sum_all().unwrap() + out["logits"].sqr().unwrap().sum_all().unwrap()).unwrap();
            let t1 = t.elapsed();
            let grads = loss.backward().unwrap();
            println!("{enc:?} simple_eval b={b} iter {i}: fwd {:?} fwd+bwd {:?} ({} grads)", t1, t.elapsed(), vars.values().filter(|v| grads.get(v).is_some()).count());
        }
    }
}
