//! The stages after the detector, each a small ReLU MLP (the paper's L/R
//! notation), with feature standardisation baked in as buffers so callers
//! pass physical units:
//!
//! - f2 (stage 2): box centre `c` (full-image pixels) and the ORB-measured 2-D
//!   motion state X2_ORB → X2 = (u, v, u̇, v̇, ü, v̈) of the LiDAR projection
//!   (pixels, px/s, px/s²), as a learned correction of `(c, u̇_ORB, ü_ORB)`;
//! - f3 (stage 3): X2, box size (pixels), class probabilities and the
//!   pixel's viewing ray → X3 = (position, velocity, acceleration) in the
//!   rig frame (m, m/s, m/s²), as range and range rates along the ray
//!   ([`f3`]);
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

/// Width of a `pixel_ray` row: the pixel `(u, v)` it was lifted at, the
/// camera centre (3, m), the unit viewing ray (3) and its derivatives per
/// pixel ∂d/∂u, ∂d/∂v (3 each), all in the rig frame.
pub const RAY_DIM: usize = 14;

/// Stage-3 outputs.
pub struct F3Out<T> {
    /// `[.., 9]` X3 = (position, velocity, acceleration), rig frame.
    pub x3: T,
    /// `[.., 1]` ln(range / m) from the camera centre.
    pub log_range: T,
    /// `[.., 3]` the MLP's prediction in physical units: `(ln r + ln α, ṙ, r̈)`.
    pub range_state: T,
}

/// Plain-number twin of the graph's angular-size feature (for fitting the
/// stage-3 buffers): ln(apparent size in radians) of a `size_px` box seen
/// through `ray` — the mean box side, at least ½ px, times the geometric
/// mean of |∂d/∂u| and |∂d/∂v|.
pub fn log_angular_size(size_px: [f32; 2], ray: &[f32; RAY_DIM]) -> f32 {
    let norm = |a: &[f32]| a.iter().map(|v| v * v).sum::<f32>().sqrt();
    let rad_per_px = (norm(&ray[8..11]) * norm(&ray[11..14])).sqrt();
    let side = (0.5 * (size_px[0] + size_px[1])).max(0.5);
    (side * rad_per_px).ln()
}

/// Stage 3: X2 `[.., 6]`, `box_size_px [.., 2]`, `class_prob [.., C + 1]`,
/// `ray [.., RAY_DIM]` (the viewing ray at a reference pixel near the box;
/// leading shapes broadcast) → X3 `[.., 9]`, structured by the camera:
///
/// - the detection's ray `d` is the reference ray moved to X2's pixel by
///   the ray derivatives (first order; the estimator re-lifts the exact ray
///   afterwards), normalised;
/// - the MLP sees X2, the box size, its apparent size as an angle α
///   ([`log_angular_size`]), the class probabilities and `d`, and predicts
///   the standardised `(ln r + ln α, ṙ, r̈)` (buffers `f3.norm_out.*`): a
///   target of a given physical size has `r·α` constant, so the range
///   follows from α wherever in the fisheye image the target is, and the
///   network learns the residual;
/// - with `cfg.f3_size_law_hidden` (the default) `ln r + ln α` — the
///   target's physical extent as the detector boxes it — comes from a
///   second MLP `f3.size_law` that sees only α and the class probabilities,
///   so the range cannot lean on where in the image (or how fast) the
///   training flights happened to be near, and outside the training boxes'
///   range of α the correction is held constant (r ∝ 1/α); the main MLP
///   predicts ṙ and r̈;
/// - position `o + r·d`; velocity `ṙ·d + r·ḋ` and acceleration
///   `r̈·d + 2ṙ·ḋ + r·d̈`, with `ḋ = ∂d/∂u·u̇ + ∂d/∂v·v̇` and `d̈` likewise from
///   (ü, v̈) (the ray's second derivatives neglected).
pub fn f3<G: Graph>(
    g: &mut G,
    cfg: &ModelConfig,
    x2: &G::T,
    box_size_px: &G::T,
    class_prob: &G::T,
    ray: &G::T,
) -> Result<F3Out<G::T>> {
    let last = g.shape(x2).len() - 1;
    let part = |g: &mut G, t: &G::T, a: usize, b: usize| g.slice(t, last, a, b);
    let reference = part(g, ray, 0, 2)?;
    let origin = part(g, ray, 2, 5)?;
    let d0 = part(g, ray, 5, 8)?;
    let du = part(g, ray, 8, 11)?;
    let dv = part(g, ray, 11, 14)?;
    let pixel = part(g, x2, 0, 2)?;
    let delta = g.sub(&pixel, &reference)?;
    let shift = along(g, &du, &dv, &delta, 0, last)?;
    let dir = g.add(&d0, &shift)?;
    let dir = unit(g, &dir, last)?;

    let du_norm = norm(g, &du, last)?;
    let dv_norm = norm(g, &dv, last)?;
    let rad_per_px = g.mul(&du_norm, &dv_norm)?;
    let rad_per_px = g.unary(&rad_per_px, Unary::Sqrt)?;
    let side = g.mean_keepdim(box_size_px, last)?;
    let side = g.affine(&side, 1.0, -0.5)?;
    let side = g.unary(&side, Unary::Relu)?;
    let side = g.affine(&side, 1.0, 0.5)?;
    let angle = g.mul(&side, &rad_per_px)?;
    let log_angle = g.unary(&angle, Unary::Log)?;

    let a = standardise(g, "f3.norm_x2", x2, X2_DIM)?;
    let s = standardise(g, "f3.norm_size", box_size_px, 2)?;
    let la = standardise(g, "f3.norm_log_angle", &log_angle, 1)?;
    let inputs = [("x2", &a), ("size", &s), ("log_angle", &la), ("class", class_prob), ("ray", &dir)];
    let y = match &cfg.f3_size_law_hidden {
        None => mlp_multi(g, "f3.mlp", &inputs, &cfg.f3_hidden, 3, Act::Relu)?,
        Some(hidden) => {
            // The law's correction is learned over its training boxes'
            // angular sizes only (buffers `f3.size_law.log_angle_lo/hi`, in
            // standardised units, fitted by stage 3); outside them it is
            // held at the edge, so r ∝ 1/α there instead of an MLP's
            // extrapolation (training flights may never come as near as
            // served ones: measured, 15 m against 9 m).
            let lo = g.buffer("f3.size_law.log_angle_lo", &[1], -10.0)?;
            let hi = g.buffer("f3.size_law.log_angle_hi", &[1], 10.0)?;
            let la_held = clamp(g, &la, &lo, &hi)?;
            let size_law = mlp_multi(g, "f3.size_law", &[("log_angle", &la_held), ("class", class_prob)], hidden, 1, Act::Relu)?;
            let rates = mlp_multi(g, "f3.mlp", &inputs, &cfg.f3_hidden, 2, Act::Relu)?;
            g.concat(&[&size_law, &rates], last)?
        }
    };
    let y = destandardise(g, "f3.norm_out", &y, 3)?;
    let log_range_angle = g.slice(&y, last, 0, 1)?;
    let log_range = g.sub(&log_range_angle, &log_angle)?;
    let range = g.unary(&log_range, Unary::Exp)?;
    let range_rate = g.slice(&y, last, 1, 2)?;
    let range_accel = g.slice(&y, last, 2, 3)?;

    let d_dot = along(g, &du, &dv, x2, 2, last)?;
    let d_ddot = along(g, &du, &dv, x2, 4, last)?;
    let r_d = g.mul(&range, &dir)?;
    let position = g.add(&origin, &r_d)?;
    let v_radial = g.mul(&range_rate, &dir)?;
    let v_across = g.mul(&range, &d_dot)?;
    let velocity = g.add(&v_radial, &v_across)?;
    let a_radial = g.mul(&range_accel, &dir)?;
    let a_coriolis = g.mul(&range_rate, &d_dot)?;
    let a_coriolis = g.affine(&a_coriolis, 2.0, 0.0)?;
    let a_across = g.mul(&range, &d_ddot)?;
    let acceleration = g.add(&a_radial, &a_coriolis)?;
    let acceleration = g.add(&acceleration, &a_across)?;
    let x3 = g.concat(&[&position, &velocity, &acceleration], last)?;
    Ok(F3Out { x3, log_range, range_state: y })
}

/// `min(max(x, lo), hi)` from ReLUs (the op vocabulary has no min/max).
fn clamp<G: Graph>(g: &mut G, x: &G::T, lo: &G::T, hi: &G::T) -> Result<G::T> {
    let above_lo = g.sub(x, lo)?;
    let above_lo = g.unary(&above_lo, Unary::Relu)?;
    let at_least_lo = g.add(&above_lo, lo)?;
    let below_hi = g.sub(hi, &at_least_lo)?;
    let below_hi = g.unary(&below_hi, Unary::Relu)?;
    g.sub(hi, &below_hi)
}

/// `du · x[i] + dv · x[i + 1]` (x's entries along its last axis): the ray's
/// change for a pixel step (i = 0 of a pixel offset) or its rates (X2's
/// velocity i = 2, acceleration i = 4).
fn along<G: Graph>(g: &mut G, du: &G::T, dv: &G::T, x: &G::T, i: usize, last: usize) -> Result<G::T> {
    let xa = g.slice(x, last, i, i + 1)?;
    let xb = g.slice(x, last, i + 1, i + 2)?;
    let ta = g.mul(du, &xa)?;
    let tb = g.mul(dv, &xb)?;
    g.add(&ta, &tb)
}

/// √(Σ x²) over the last axis (width 3), keeping it.
fn norm<G: Graph>(g: &mut G, x: &G::T, last: usize) -> Result<G::T> {
    let sq = g.mul(x, x)?;
    let mean = g.mean_keepdim(&sq, last)?;
    let sum = g.affine(&mean, 3.0, 0.0)?;
    g.unary(&sum, Unary::Sqrt)
}

/// `x / |x|` over the last axis (width 3).
fn unit<G: Graph>(g: &mut G, x: &G::T, last: usize) -> Result<G::T> {
    let n = norm(g, x, last)?;
    g.div(x, &n)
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
