mod common;
use std::time::Instant;
use uavcast_model::export::{TrainingDescription, export};
use uavcast_model::ort_runtime::{OrtModel, OrtOptions};
use uavcast_model::serving::ServingInput;
use uavcast_model::train::Trainer;
use uavcast_model::{ModelConfig, TrainConfig, EncoderKind};

#[test]
#[ignore]
fn sweep() {
    let lib = common::ort_library();
    let d = ModelConfig::default();
    let cfgs = vec![
        ("hd32 c32", ModelConfig { mamba_head_dim: 32, ..d.clone() }),
        ("hd64 c32", ModelConfig { mamba_head_dim: 64, ..d.clone() }),
        ("hd64 c64", ModelConfig { mamba_head_dim: 64, ssd_chunk: 64, ..d.clone() }),
        ("hd64 c32 expand1.5?", ModelConfig { mamba_head_dim: 48, mamba_expand: 1, dim: 96, depth: 3, ..d.clone() }),
        ("tf", ModelConfig { encoder: EncoderKind::TransformerEncoder, ..d.clone() }),
    ];
    let mut models = Vec::new();
    for (name, cfg) in &cfgs {
        let t = Trainer::new(cfg.clone(), TrainConfig::default()).unwrap();
        let e = export(cfg, t.params(), TrainingDescription::default()).unwrap();
        let m = OrtModel::load(&lib, &e.onnx, &e.manifest, OrtOptions { intra_threads: 1, spinning: false }).unwrap();
        models.push((name, m, t.params().num_parameters("")));
    }
    let n = 64 * 64;
    let inp = ServingInput { rgb: vec![0.1; 3 * n], event: vec![0.0; n], crop_origin_px: vec![[0.0; 2]], x2_orb: vec![[0.0; 6]], track_time_s: vec![0.0] };
    let mut times = vec![Vec::new(); models.len()];
    for _round in 0..40 {
        for (i, (_, m, _)) in models.iter_mut().enumerate() {
            for _ in 0..3 {
                let s = Instant::now();
                m.run(&inp).unwrap();
                times[i].push(s.elapsed().as_secs_f64() * 1e3);
            }
        }
    }
    for (i, (name, _, p)) in models.iter().enumerate() {
        let mut t = times[i].clone();
        t.sort_by(f64::total_cmp);
        println!("SWEEP {name:24} p50 {:6.2} ms p10 {:6.2} ms params {p}", t[t.len() / 2], t[t.len() / 10]);
    }
}
