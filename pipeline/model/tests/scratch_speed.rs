use std::time::Instant;
use candle_core::{Device, Tensor};
use uavcast_model::arch::{embed, mamba, ssd};
use uavcast_model::graph::{CandleGraph, Params};
use uavcast_model::ModelConfig;

fn t<F: FnMut() -> Tensor>(label: &str, mut f: F) {
    let _ = f().sum_all().unwrap().backward().unwrap();
    let s = Instant::now();
    let y = f();
    let fwd = s.elapsed();
    let _ = y.sum_all().unwrap().backward().unwrap();
    println!("SPEED {label:30} fwd {:?} fwd+bwd {:?}", fwd, s.elapsed());
}

#[test]
#[ignore]
fn parts() {
    let cfg = ModelConfig::default();
    let b = 8;
    let s = cfg.crop_px;
    let rgb = Tensor::randn(0f32, 1.0, (b, 3, s, s), &Device::Cpu).unwrap();
    let evt = Tensor::randn(0f32, 1.0, (b, 1, s, s), &Device::Cpu).unwrap();
    let mut p = Params::new(0);
    let tokens = { let mut g = CandleGraph::new(&mut p); embed::dual_patch_embed(&mut g, &cfg, &rgb, &evt).unwrap() };
    t("mamba encoder (4 blocks)", || { let mut g = CandleGraph::new(&mut p); mamba::mamba_encoder(&mut g, &cfg, &tokens).unwrap() });
    let (gn, l, h, hp, n) = (b * 4, cfg.padded_tokens(), cfg.mamba_heads(), cfg.mamba_head_dim, cfg.mamba_state);
    let x = candle_core::Var::randn(0f32, 1.0, (gn, l, h, hp), &Device::Cpu).unwrap();
    let a = candle_core::Var::rand(-0.1f32, 0.0, (gn, l, h), &Device::Cpu).unwrap();
    let bb = candle_core::Var::randn(0f32, 1.0, (gn, l, n), &Device::Cpu).unwrap();
    let cc = candle_core::Var::randn(0f32, 1.0, (gn, l, n), &Device::Cpu).unwrap();
    t("ssd x1", || { let mut g = CandleGraph::new(&mut p); ssd::ssd(&mut g, &x, &a, &bb, &cc, 32).unwrap() });
    let xs = candle_core::Var::randn(0f32, 1.0, (b, 4, l, 128), &Device::Cpu).unwrap();
    let w = candle_core::Var::randn(0f32, 1.0, (4, 128, 36), &Device::Cpu).unwrap();
    t("stacked linear x_proj", || { let mut g = CandleGraph::new(&mut p); uavcast_model::graph::Graph::matmul(&mut g, &xs, &w).unwrap() });
    let m = candle_core::Var::randn(0f32, 1.0, (4, 1, 128), &Device::Cpu).unwrap();
    t("broadcast mul [B,4,L,E]*[4,1,E]", || xs.broadcast_mul(&m).unwrap());
    t("silu [B,4,L,E]", || xs.silu().unwrap());
    t("pad+4 taps", || { let xp = xs.pad_with_zeros(2, 3, 0).unwrap(); let mut acc = xp.narrow(2,0,l).unwrap(); for j in 1..4 { acc = (acc + xp.narrow(2,j,l).unwrap()).unwrap(); } acc });
    let idx = Tensor::from_vec((0..l as u32).rev().collect::<Vec<_>>(), l, &Device::Cpu).unwrap();
    t("index_select flip", || xs.index_select(&idx, 2).unwrap());
    t("cumsum [G,H,nc,T]", || a.reshape((gn, l / 32, 32, h)).unwrap().permute((0,3,1,2)).unwrap().contiguous().unwrap().cumsum(3).unwrap());
}
