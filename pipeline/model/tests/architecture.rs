//! The architecture itself: the chunked SSD equals the sequential selective
//! scan, padding is exact, every parameter gets a gradient, and gradients
//! match finite differences.

mod common;

use candle_core::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavcast_model::arch::{self, ssd};
use uavcast_model::graph::{CandleGraph, Params};
use uavcast_model::{EncoderKind, ModelConfig};

const CPU: &Device = &Device::Cpu;

fn uniform(rng: &mut ChaCha8Rng, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|_| rng.gen_range(lo..hi)).collect()
}

#[test]
fn chunked_ssd_equals_sequential_scan() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (gn, l, h, p, n) = (3, 24, 2, 4, 5);
    let x = uniform(&mut rng, gn * l * h * p, -1.0, 1.0);
    // a = A·Δ ≤ 0, some strongly decaying, some almost not.
    let a = uniform(&mut rng, gn * l * h, -2.0, 0.0);
    let b = uniform(&mut rng, gn * l * n, -1.0, 1.0);
    let c = uniform(&mut rng, gn * l * n, -1.0, 1.0);
    let want = ssd::ssd_reference(&x, &a, &b, &c, (gn, l, h, p, n));
    for chunk in [4, 8, 24] {
        let mut params = Params::new(0);
        let mut g = CandleGraph::new(&mut params);
        let t = |v: &[f32], s: &[usize]| Tensor::from_slice(v, s, CPU).unwrap();
        let y = ssd::ssd(&mut g, &t(&x, &[gn, l, h, p]), &t(&a, &[gn, l, h]), &t(&b, &[gn, l, n]), &t(&c, &[gn, l, n]), chunk)
            .unwrap();
        let got = y.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let err = got.iter().zip(&want).map(|(g, w)| (g - w).abs()).fold(0.0f32, f32::max);
        assert!(err < 1e-4, "chunk {chunk}: max |chunked − sequential| = {err}");
    }
}

fn random_inputs(cfg: &ModelConfig, b: usize, seed: u64) -> [Tensor; 6] {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let s = cfg.crop_px;
    let t = |v: Vec<f32>, shape: &[usize]| Tensor::from_vec(v, shape, CPU).unwrap();
    [
        t(uniform(&mut rng, b * 3 * s * s, -1.0, 1.0), &[b, 3, s, s]),
        t(uniform(&mut rng, b * s * s, -1.0, 1.0), &[b, 1, s, s]),
        t(uniform(&mut rng, b * 2, 0.0, 600.0), &[b, 2]),
        t(uniform(&mut rng, b * 6, -50.0, 50.0), &[b, 6]),
        t(uniform(&mut rng, b, 0.0, 10.0), &[b, 1]),
        t((0..b).flat_map(|i| common::pinhole_ray(100.0 + 300.0 * i as f32, 200.0 + 50.0 * i as f32)).collect(), &[b, 14]),
    ]
}

#[test]
fn mamba_padding_and_chunk_size_do_not_change_outputs() {
    // Same parameters; 17 real tokens padded to 24 (chunk 8), 20 (chunk 4)
    // or 32 (chunk 16 → 2 chunks): the padded tokens must be exact no-ops in both scan directions.
    let base = ModelConfig { depth: 2, ..ModelConfig::tiny(EncoderKind::Mamba) };
    let [rgb, evt, ..] = random_inputs(&base, 2, 3);
    let mut params = Params::new(7);
    let mut outputs = Vec::new();
    for chunk in [8, 4, 16] {
        let cfg = ModelConfig { ssd_chunk: chunk, ..base.clone() };
        let mut g = CandleGraph::new(&mut params);
        let o = arch::detector(&mut g, &cfg, &rgb, &evt).unwrap();
        outputs.push(o.boxes.flatten_all().unwrap().to_vec1::<f32>().unwrap());
    }
    for o in &outputs[1..] {
        let err = o.iter().zip(&outputs[0]).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(err < 1e-5, "outputs differ by {err} across chunk sizes");
    }
}

#[test]
fn scan_is_selective_and_bidirectional() {
    // Changing only the last patch must change the class-token output of the
    // forward-direction-blind position (token 0) through the backward scan,
    // and changing the first patch must change outputs far away: both directions are live.
    let cfg = ModelConfig::tiny(EncoderKind::Mamba);
    let [rgb, evt, ..] = random_inputs(&cfg, 1, 5);
    let mut params = Params::new(3);
    let enc = |params: &mut Params, rgb: &Tensor| {
        let mut g = CandleGraph::new(params);
        let t = arch::embed::dual_patch_embed(&mut g, &cfg, rgb, &evt).unwrap();
        arch::mamba::mamba_encoder(&mut g, &cfg, &t).unwrap()
    };
    let h0 = enc(&mut params, &rgb);
    let mut v = rgb.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let s = cfg.crop_px;
    for c in 0..3 {
        v[c * s * s + s * s - 1] += 1.0; // bottom-right pixel: last patch
    }
    let rgb2 = Tensor::from_vec(v, rgb.dims(), CPU).unwrap();
    let h1 = enc(&mut params, &rgb2);
    let diff = (h1 - &h0).unwrap().abs().unwrap();
    // Token 0 of the RGB branch (the class token) precedes the changed patch.
    let cls = diff.narrow(1, 0, 1).unwrap().narrow(2, 0, 1).unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
    assert!(cls > 1e-6, "class token blind to the last patch: backward scan not wired");
    // The event branch is untouched by an RGB change before fusion.
    let ev = diff.narrow(1, 1, 1).unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
    assert_eq!(ev, 0.0);
}

fn all_outputs_loss(cfg: &ModelConfig, params: &mut Params, seed: u64) -> Tensor {
    outputs_loss(cfg, params, seed, false)
}

/// Σ mean((w ⊙ output)²) over the outputs (only the O(1) detector outputs when `detector_only`).
fn outputs_loss(cfg: &ModelConfig, params: &mut Params, seed: u64, detector_only: bool) -> Tensor {
    let [rgb, evt, origin, orb, time, ray] = random_inputs(cfg, 2, seed);
    let mut g = CandleGraph::new(params);
    let o = arch::serving(&mut g, cfg, &rgb, &evt, &origin, &orb, &time, &ray, None).unwrap();
    let mut loss = Tensor::new(0f32, CPU).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 1000);
    let all = [&o.class_logits, &o.boxes, &o.x2, &o.x3, &o.future_position_m, &o.future_sigma_m];
    for t in all.into_iter().take(if detector_only { 2 } else { 6 }) {
        let w = Tensor::from_vec(uniform(&mut rng, t.elem_count(), 0.5, 1.5), t.dims(), CPU).unwrap();
        loss = (loss + (t * w).unwrap().sqr().unwrap().mean_all().unwrap()).unwrap();
    }
    loss
}

#[test]
fn every_parameter_receives_a_gradient() {
    let variants = [(EncoderKind::Mamba, Some(vec![8])), (EncoderKind::TransformerEncoder, Some(vec![8])), (EncoderKind::Mamba, None)];
    for (enc, f3_size_law_hidden) in variants {
        let cfg = ModelConfig { depth: 2, decoder_layers: 2, f3_size_law_hidden, ..ModelConfig::tiny(enc) };
        let mut params = Params::new(11);
        let loss = all_outputs_loss(&cfg, &mut params, 2);
        let grads = loss.backward().unwrap();
        let vars = params.vars_with_prefix("");
        assert!(vars.len() > 40, "{enc:?}: only {} parameters", vars.len());
        for (name, v) in vars {
            let g = grads.get(v.as_tensor()).unwrap_or_else(|| panic!("{enc:?}: `{name}` has no gradient"));
            let norm = g.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap();
            assert!(norm > 0.0 && norm.is_finite(), "{enc:?}: `{name}` gradient norm² = {norm}");
        }
    }
}

/// The inference graph gives the training graph's outputs to the bit, on
/// parameters it creates itself too, and keeps nothing for a backward pass.
#[test]
fn inference_graph_gives_the_same_outputs_without_a_backward_pass() {
    let cfg = ModelConfig { depth: 2, decoder_layers: 2, ..ModelConfig::tiny(EncoderKind::Mamba) };
    let [rgb, evt, origin, orb, time, ray] = random_inputs(&cfg, 3, 21);
    let run = |params: &mut Params, inference: bool| {
        let mut g = if inference { CandleGraph::inference(params) } else { CandleGraph::new(params) };
        let o = arch::serving(&mut g, &cfg, &rgb, &evt, &origin, &orb, &time, &ray, None).unwrap();
        let outs = [&o.class_logits, &o.boxes, &o.object_prob, &o.x2, &o.x3, &o.future_position_m, &o.future_sigma_m];
        let loss = outs.iter().fold(Tensor::new(0f32, CPU).unwrap(), |l, t| (l + t.sqr().unwrap().sum_all().unwrap()).unwrap());
        let values: Vec<Vec<f32>> = outs.iter().map(|t| t.flatten_all().unwrap().to_vec1::<f32>().unwrap()).collect();
        (values, loss)
    };
    // Parameters created by the inference graph are trainable ones, the same as the training graph's.
    let (mut trained, mut fresh) = (Params::new(5), Params::new(5));
    let (want, loss) = run(&mut trained, false);
    let (got, detached_loss) = run(&mut fresh, true);
    assert_eq!(fresh.parameter_shapes(), trained.parameter_shapes());
    let bits = |v: &[Vec<f32>]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&got), bits(&want));
    let (again, _) = run(&mut trained, true);
    assert_eq!(bits(&again), bits(&want));
    let (name, var) = trained.vars_with_prefix("").swap_remove(0);
    assert!(loss.backward().unwrap().get(var.as_tensor()).is_some(), "training graph: no gradient for `{name}`");
    let (name, var) = fresh.vars_with_prefix("").swap_remove(0);
    assert!(detached_loss.backward().unwrap().get(var.as_tensor()).is_none(), "inference graph: `{name}` got a gradient");
}

#[test]
fn gradients_match_finite_differences() {
    let cfg = ModelConfig::tiny(EncoderKind::Mamba);
    let mut params = Params::new(5);
    let loss = outputs_loss(&cfg, &mut params, 9, true);
    let grads = loss.backward().unwrap();
    // Convolution, input projection, embedding, cross-attention, decoder queries (the
    // selective projection's gradient is ~1e-5 at init, below f32 finite-difference
    // resolution here; ssd_gradients_match_finite_differences covers Δ, B, C).
    for name in ["det.xattn.q.w", "det.mamba0.conv.w", "det.mamba0.in_proj.w", "det.embed_evt.proj.w", "det.dec.queries"] {
        let (_, var) = params.vars_with_prefix(name).into_iter().find(|(n, _)| n == name).unwrap();
        let g = grads.get(var.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let base = var.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        // Largest-gradient entry, central difference.
        let (i, gi) = g.iter().enumerate().max_by(|a, b| a.1.abs().total_cmp(&b.1.abs())).map(|(i, v)| (i, *v)).unwrap();
        let eps = 1e-2f32;
        let mut eval = |delta: f32| {
            let mut v = base.clone();
            v[i] += delta;
            var.set(&Tensor::from_vec(v, var.dims(), CPU).unwrap()).unwrap();
            outputs_loss(&cfg, &mut params, 9, true).to_scalar::<f32>().unwrap()
        };
        let fd = (eval(eps) - eval(-eps)) / (2.0 * eps);
        var.set(&Tensor::from_vec(base.clone(), var.dims(), CPU).unwrap()).unwrap();
        assert!(gi.abs() > 1e-4, "{name}: gradient {gi} too small to check");
        assert!((fd - gi).abs() <= 0.03 * gi.abs() + 5e-5, "{name}[{i}]: analytic {gi}, finite difference {fd}");
    }
}

#[test]
fn ssd_gradients_match_finite_differences() {
    // Backward through the chunked form w.r.t. every input, including a = A·Δ.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (gn, l, h, p, n, chunk) = (2, 16, 2, 3, 4, 4);
    let shapes: [&[usize]; 4] = [&[gn, l, h, p], &[gn, l, h], &[gn, l, n], &[gn, l, n]];
    let ranges = [(-1.0, 1.0), (-1.0, -0.05), (-1.0, 1.0), (-1.0, 1.0)];
    let data: Vec<Vec<f32>> = shapes
        .iter()
        .zip(ranges)
        .map(|(s, (lo, hi))| uniform(&mut rng, s.iter().product(), lo, hi))
        .collect();
    let weights = uniform(&mut rng, gn * l * h * p, -1.0, 1.0);
    let loss_of = |vals: &[Vec<f32>]| -> (Tensor, Vec<candle_core::Var>) {
        let vars: Vec<candle_core::Var> = vals
            .iter()
            .zip(shapes)
            .map(|(v, s)| candle_core::Var::from_tensor(&Tensor::from_slice(v, s, CPU).unwrap()).unwrap())
            .collect();
        let mut params = Params::new(0);
        let mut g = CandleGraph::new(&mut params);
        let y = ssd::ssd(&mut g, vars[0].as_tensor(), vars[1].as_tensor(), vars[2].as_tensor(), vars[3].as_tensor(), chunk)
            .unwrap();
        let w = Tensor::from_slice(&weights, shapes[0], CPU).unwrap();
        ((y * w).unwrap().sum_all().unwrap(), vars)
    };
    let (loss, vars) = loss_of(&data);
    let grads = loss.backward().unwrap();
    for (k, var) in vars.iter().enumerate() {
        let g = grads.get(var.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        for i in [0, g.len() / 2, g.len() - 1] {
            let eps = 1e-2;
            let mut plus = data.clone();
            plus[k][i] += eps;
            let mut minus = data.clone();
            minus[k][i] -= eps;
            let f = |d: &[Vec<f32>]| loss_of(d).0.to_scalar::<f32>().unwrap();
            let fd = (f(&plus) - f(&minus)) / (2.0 * eps);
            assert!((fd - g[i]).abs() <= 0.02 * g[i].abs() + 2e-3, "input {k}[{i}]: analytic {}, fd {fd}", g[i]);
        }
    }
}

/// f3 with the size law: the range of a box depends on its angular size
/// and class alone — the same box elsewhere in the image, moving otherwise,
/// has the same range; without it (older models) it need not.
#[test]
fn the_size_law_range_ignores_where_and_how_the_box_moves() {
    let t = |v: &[f32], s: &[usize]| Tensor::from_slice(v, s, CPU).unwrap();
    let ray = t(&uavcast_model::serving::NEUTRAL_RAY, &[1, arch::RAY_DIM]);
    let size = t(&[6.0, 6.0], &[1, 2]);
    let class = t(&[0.8, 0.1, 0.1], &[1, 3]);
    let log_range = |cfg: &ModelConfig, params: &mut Params, x2: [f32; 6]| {
        let mut g = CandleGraph::new(params);
        let out = arch::heads::f3(&mut g, cfg, &t(&x2, &[1, 6]), &size, &class, &ray).unwrap();
        out.log_range.flatten_all().unwrap().to_vec1::<f32>().unwrap()[0]
    };
    let (here, there) = ([0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [300.0, -200.0, 40.0, 25.0, -9.0, 3.0]);
    for (size_law, same) in [(Some(vec![8]), true), (None, false)] {
        let cfg = ModelConfig { num_classes: 2, f3_size_law_hidden: size_law, ..ModelConfig::tiny(EncoderKind::Mamba) };
        let mut params = Params::new(4);
        let (a, b) = (log_range(&cfg, &mut params, here), log_range(&cfg, &mut params, there));
        assert_eq!(a == b, same, "size law {:?}: ln r {a} here, {b} there", cfg.f3_size_law_hidden);
    }
}

/// Outside the angular sizes its training boxes spanned (the fitted
/// `f3.size_law.log_angle_lo/hi`), the size law holds r·α fixed: a box twice
/// as large is exactly half as far.
#[test]
fn beyond_its_span_the_size_law_is_r_proportional_to_one_over_alpha() {
    let t = |v: &[f32], s: &[usize]| Tensor::from_slice(v, s, CPU).unwrap();
    let ray = t(&uavcast_model::serving::NEUTRAL_RAY, &[1, arch::RAY_DIM]);
    let class = t(&[0.8, 0.1, 0.1], &[1, 3]);
    let x2 = t(&[0.0; 6], &[1, 6]);
    let cfg = ModelConfig { num_classes: 2, ..ModelConfig::tiny(EncoderKind::Mamba) };
    let mut params = Params::new(4);
    let log_range = |params: &mut Params, side_px: f32| {
        let mut g = CandleGraph::new(params);
        let out = arch::heads::f3(&mut g, &cfg, &x2, &t(&[side_px, side_px], &[1, 2]), &class, &ray).unwrap();
        out.log_range.flatten_all().unwrap().to_vec1::<f32>().unwrap()[0]
    };
    // NEUTRAL_RAY: 1 mrad per pixel, so ln α = ln(side · 1e-3) ≈ −5.1 and
    // −4.4 here, inside the default span (±10) and below a fitted one.
    let inside = log_range(&mut params, 6.0) - log_range(&mut params, 12.0);
    params.set_buffer("f3.size_law.log_angle_lo", &[-0.5], &[1]).unwrap();
    params.set_buffer("f3.size_law.log_angle_hi", &[0.5], &[1]).unwrap();
    let held = log_range(&mut params, 6.0) - log_range(&mut params, 12.0);
    assert!((held - std::f32::consts::LN_2).abs() < 1e-5, "held: ln r(6 px) − ln r(12 px) = {held}");
    assert!((inside - std::f32::consts::LN_2).abs() > 1e-3, "inside the span the MLP's correction applies: {inside}");
}
