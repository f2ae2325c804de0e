//! The stages after the detector, each a small ReLU MLP (the paper's L/R
//! notation), with feature standardisation baked in as buffers so callers
//! pass physical units:
//!
//! - f2 (stage 2): box centre `c` (full-image pixels) and the ORB-measured 2-D
//!   motion state X2_ORB → X2 = (u, v, u̇, v̇, ü, v̈) of the LiDAR projection
//!   (pixels, px/s, px/s²), as a learned correction of `(c, u̇_ORB, ü_ORB)`;
//! - f3 (stage 3): X2, box size (pixels), class probabilities → X3 =
//!   (position, velocity, acceleration) in the rig frame (m, m/s, m/s²);
//! - motion head: X3 (whose first three entries are the current position),
//!   X2, X2_ORB, the track time t and a horizon Δt → the position at t + Δt
//!   and an isotropic σ (m), parameterised as a displacement and log σ in
//!   units of `Δt · s` where `s` (m/s) is a displacement scale fitted to the
//!   training data.
//!
//! Buffers are `<stage>.norm_<feature>.mean` / `.std` (defaults 0 and 1) and
//! `motion.disp_scale`; the trainer fits them before training a stage.

use crate::arch::layers::{Act, mlp_multi};
use crate::config::ModelConfig;
use crate::error::Result;
use crate::graph::{Graph, Unary};

/// Width of X2.
pub const X2_DIM: usize = 6;
/// Width of X3.
pub const X3_DIM: usize = 9;

/// `(x − mean) / std` with buffers `name.mean`, `name.std` of width `d`.
pub fn standardise<G: Graph>(g: &mut G, name: &str, x: &G::T, d: usize) -> Result<G::T> {
    let mean = g.buffer(&format!("{name}.mean"), &[d], 0.0)?;
    let std = g.buffer(&format!("{name}.std"), &[d], 1.0)?;
    let c = g.sub(x, &mean)?;
    g.div(&c, &std)
}

/// `y · std + mean` with buffers `name.mean`, `name.std` of width `d`.
pub fn destandardise<G: Graph>(g: &mut G, name: &str, y: &G::T, d: usize) -> Result<G::T> {
    let mean = g.buffer(&format!("{name}.mean"), &[d], 0.0)?;
    let std = g.buffer(&format!("{name}.std"), &[d], 1.0)?;
    let s = g.mul(y, &std)?;
    g.add(&s, &mean)
}

/// The prediction f2 corrects: the box centre as the projection, ORB's
/// velocity and acceleration as the motion: `(c, u̇_ORB, ü_ORB)`.
pub fn f2_base<G: Graph>(g: &mut G, centre_px: &G::T, x2_orb: &G::T) -> Result<G::T> {
    let last = g.shape(x2_orb).len() - 1;
    let motion = g.slice(x2_orb, last, 2, X2_DIM)?;
    let motion = g.pad_zeros(&motion, last, 2, 0)?;
    let centre = g.pad_zeros(centre_px, g.shape(centre_px).len() - 1, 0, X2_DIM - 2)?;
    g.add(&centre, &motion)
}

/// Stage 2: `centre_px [.., 2]`, `x2_orb [.., 6]` → X2 `[.., 6]` (leading
/// shapes broadcast). The MLP predicts the standardised correction of
/// [`f2_base`] (buffers `f2.norm_residual.*`), so the near-identity part of
/// the mapping is exact and the network learns the alignment offsets.
pub fn f2<G: Graph>(g: &mut G, cfg: &ModelConfig, centre_px: &G::T, x2_orb: &G::T) -> Result<G::T> {
    let c = standardise(g, "f2.norm_centre", centre_px, 2)?;
    let o = standardise(g, "f2.norm_orb", x2_orb, X2_DIM)?;
    let y = mlp_multi(g, "f2.mlp", &[("centre", &c), ("orb", &o)], &cfg.f2_hidden, X2_DIM, Act::Relu)?;
    let correction = destandardise(g, "f2.norm_residual", &y, X2_DIM)?;
    let base = f2_base(g, centre_px, x2_orb)?;
    g.add(&base, &correction)
}

/// Stage 3: X2 `[.., 6]`, `box_size_px [.., 2]`, `class_prob [.., C + 1]` → X3 `[.., 9]`.
pub fn f3<G: Graph>(g: &mut G, cfg: &ModelConfig, x2: &G::T, box_size_px: &G::T, class_prob: &G::T) -> Result<G::T> {
    let a = standardise(g, "f3.norm_x2", x2, X2_DIM)?;
    let s = standardise(g, "f3.norm_size", box_size_px, 2)?;
    let y = mlp_multi(
        g,
        "f3.mlp",
        &[("x2", &a), ("size", &s), ("class", class_prob)],
        &cfg.f3_hidden,
        X3_DIM,
        Act::Relu,
    )?;
    destandardise(g, "f3.norm_x3", &y, X3_DIM)
}

/// Motion-head outputs (all broadcast to the common leading shape).
pub struct MotionOut<T> {
    /// `[.., 3]` forecast position, metres.
    pub position_m: T,
    /// `[.., 1]` isotropic per-axis standard deviation, metres.
    pub sigma_m: T,
    /// `[.., 3]` displacement in units of `Δt · s`.
    pub displacement_norm: T,
    /// `[.., 1]` log σ in units of `Δt · s`.
    pub log_sigma_norm: T,
    /// `[.., 1]` the unit `Δt · s`, metres.
    pub unit_m: T,
}

/// Motion head: `x3 [.., 9]`, `x2 [.., 6]`, `x2_orb [.., 6]`, `track_time_s [.., 1]`,
/// `horizon_s [.., 1]` (positive) → forecast at `t + horizon_s`.
pub fn motion_head<G: Graph>(
    g: &mut G,
    cfg: &ModelConfig,
    x3: &G::T,
    x2: &G::T,
    x2_orb: &G::T,
    track_time_s: &G::T,
    horizon_s: &G::T,
) -> Result<MotionOut<G::T>> {
    let a = standardise(g, "motion.norm_x3", x3, X3_DIM)?;
    let b = standardise(g, "motion.norm_x2", x2, X2_DIM)?;
    let c = standardise(g, "motion.norm_orb", x2_orb, X2_DIM)?;
    let t = standardise(g, "motion.norm_time", track_time_s, 1)?;
    let h = standardise(g, "motion.norm_horizon", horizon_s, 1)?;
    let y = mlp_multi(
        g,
        "motion.mlp",
        &[("x3", &a), ("x2", &b), ("orb", &c), ("time", &t), ("horizon", &h)],
        &cfg.motion_hidden,
        4,
        Act::Relu,
    )?;
    let last = g.shape(&y).len() - 1;
    let disp = g.slice(&y, last, 0, 3)?;
    let log_sigma = g.slice(&y, last, 3, 4)?;
    let scale = g.buffer("motion.disp_scale", &[1], 1.0)?;
    let unit = g.mul(horizon_s, &scale)?;
    let step = g.mul(&disp, &unit)?;
    let x3_last = g.shape(x3).len() - 1;
    let current = g.slice(x3, x3_last, 0, 3)?;
    let position = g.add(&current, &step)?;
    let sigma = g.unary(&log_sigma, Unary::Exp)?;
    let sigma = g.mul(&sigma, &unit)?;
    Ok(MotionOut { position_m: position, sigma_m: sigma, displacement_norm: disp, log_sigma_norm: log_sigma, unit_m: unit })
}
