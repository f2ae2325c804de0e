//! Cross-modal alignment (paper Algorithm 2), used to *estimate* what is
//! wrong over the whole log: the camera's extrinsic rotation error and the
//! offset of the camera clock against the reference range sensor's clock.
//!
//! For camera frame `k` (stamp `t_k`, camera clock) and a hypothesis
//! θ = (ω, δ) — a rotation correction `camera_from_rig ← exp(ω)·camera_from_rig`
//! and a clock offset `t_ref = t_k + δ` — the drone's 3-D track is evaluated
//! at `t_k + δ`, `t_{k+1} + δ`, `t_{k+2} + δ` and each *endpoint* is projected
//! (not the motion vector: the fisheye is far from linear). Finite
//! differences give the projected state
//! `X2 = [u_k, (u_{k+1} − u_k)/Δt₁, 2((u_{k+2} − u_{k+1})/Δt₂ − (u_{k+1} − u_k)/Δt₁)/(Δt₁ + Δt₂)]`,
//! the same stencil the ORB states use. It is paired with the image motion
//! of frame `k` (ORB or event cue) that minimises
//!
//! ```text
//! L = 1 − cos(ṽ, w) + λ (‖Δu‖²/s_u² + ‖Δu̇‖²/s_v² + ‖Δü‖²/s_a²)
//! ```
//!
//! (`ṽ`, `w` the projected and observed flow vectors; the scales `s` make
//! pixels, px/s and px/s² commensurate — the paper's `‖X2 − X2_ORB‖²` with a
//! diagonal metric; the position scale grows with the drone's projected
//! size, since a keypoint sits somewhere on its silhouette). Each frame costs `ρ(L) = c·L/(c + L)` (Geman–McClure
//! style, bounded by `c`), so a frame whose drone was not seen costs about
//! the same at every θ while near-misses count smoothly — a hard cap lets
//! a wrong θ win by scraping a few more frames under it.
//!
//! Estimation: a grid over δ; at each δ the rotation by annealed iterations
//! of association and a weighted Kabsch (Wahba) fit of predicted rays to the
//! lifted observed rays, with the position scale shrinking 8× → 1×; the best
//! δ then seeds a Levenberg–Marquardt refinement of all four parameters on
//! the full loss, re-associating at every step (iteratively reweighted by
//! `ρ'(L)`).

use nalgebra::{Isometry3, Matrix3, Matrix4, UnitQuaternion, Vector2, Vector3, Vector4};
use uavcast_geometry::MeiCamera;

use crate::cues::{CueSource, ImageMotion};
use crate::rotation::RotationUncertainty;

/// The drone's position (rig frame) at a reference-clock time, where the
/// track is certain enough. `Sync`: the grid stage solves its offsets on
/// several threads.
pub trait PositionSource: Sync {
    fn position_at(&self, reference_time_s: f64) -> Option<Vector3<f64>>;
}

impl<F: Fn(f64) -> Option<Vector3<f64>> + Sync> PositionSource for F {
    fn position_at(&self, t: f64) -> Option<Vector3<f64>> {
        self(t)
    }
}

/// Parameters of [`align`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlignParams {
    pub max_offset_s: f64,
    pub grid_step_s: f64,
    pub max_rotation_rad: f64,
    /// Mean and σ of the prior on the rotation correction (rad): it fixes
    /// what the drone cannot show (a drone seen in one direction does not
    /// show a rotation about that direction; a straight flight trades a
    /// clock offset for a rotation). Zero mean with a wide σ, or the rotation
    /// from static structure ([`crate::edges`]) with a narrow one.
    pub prior_rotation_rad: Vector3<f64>,
    pub prior_rotation_sigma_rad: f64,
    /// How many frames share one error (at least 1; see
    /// `LabelConfig::align_frame_correlation_s`): the loss summed over
    /// frames counts each error that many times, so the reported
    /// covariance is that count times the local Gauss–Newton one.
    pub correlated_frames: f64,
    /// Whether `prior_rotation_sigma_rad` has already been divided by
    /// √`correlated_frames` to weigh a measured prior against the
    /// over-counted frames (its own σ is that much larger); a prior that is
    /// a bound keeps its σ.
    pub prior_sigma_per_correlated_frame: bool,
    /// With a narrow prior the grid over δ keeps the rotation at the prior
    /// instead of solving it at each δ.
    pub grid_at_prior_rotation: bool,
    pub lambda: f64,
    /// Position (px), velocity (px/s) and acceleration (px/s²) scales.
    pub scale: [f64; 3],
    pub loss_cap: f64,
    /// Offsets whose loss is within this of the best are consistent with the
    /// images (the profile's confidence region).
    pub profile_delta_loss: f64,
    /// The profile must rise at least this far above its minimum somewhere
    /// in ±`max_offset_s` for the images to determine the clock; a flatter
    /// profile (the rotation absorbing any offset: a straight, steady
    /// flight seen in one direction) leaves the clock unknown.
    pub min_profile_depth: f64,
    pub min_frames: usize,
    /// Flow shorter than this has no direction for the cosine term, px.
    pub min_motion_px: f64,
    /// σ of a light's offset from the drone's centre along its flight, m
    /// (0: no such term). A bright cue (see [`ImageMotion::bright`]) may be
    /// a light on an arm: a drone flies nose first, and the lights a camera
    /// sees lead the centre while it closes and trail it while it recedes
    /// (by the cosine between the flight and the way to the camera), by a
    /// part of the airframe that lasts as long as that view does
    /// (measured, session 26: seed 13's cues 1.2–4.7 px ahead while it
    /// closes, seed 9's 0.9–1.0 px behind while it recedes). On the clock
    /// that is `offset / speed`, and one flight seldom shows enough
    /// speeds to tell the two apart (the regressors correlate 0.92–0.999),
    /// so the offset's σ takes it as an uncertainty.
    pub light_offset_sigma_m: f64,
    /// A cue sits somewhere on the drone's silhouette, not at its centre:
    /// its position scale is at least `1 + size_fraction · size` px (size:
    /// the cue's own extent, else the frame's expected projected size, see
    /// [`AlignProblem::with_drone_sizes`]) — the labels' snapping σ. 0: the
    /// fixed `scale[0]` alone.
    pub size_fraction: f64,
}

/// The estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Alignment {
    /// `camera_from_rig(true) = rotation_correction · camera_from_rig(rig.yaml)`.
    pub rotation_correction: UnitQuaternion<f64>,
    /// `t_reference = t_camera + camera_offset_s`.
    pub camera_offset_s: f64,
    /// Frames whose loss is below the cap at the estimate.
    pub frames_matched: usize,
    /// Frames with cues and a track.
    pub frames_considered: usize,
    /// Mean capped loss per considered frame before and after.
    pub loss_initial: f64,
    pub loss_final: f64,
    /// Uncertainty of the rotation and the offset (s): the spread over the
    /// offset profile's confidence region, at least the local Gauss–Newton
    /// σ (see [`Alignment::rotation_sigma_deg`] for the rotation's one
    /// number).
    pub rotation_uncertainty: RotationUncertainty,
    pub offset_sigma_s: f64,
    /// The part of `offset_sigma_s` that bright cues' possible offset from
    /// the centre brings (see [`AlignParams::light_offset_sigma_m`]), s.
    pub offset_light_sigma_s: f64,
    /// Angular diameter of the matched observations' directions, degrees: a
    /// drone seen only in one direction leaves the rotation about that
    /// direction to the prior.
    pub observed_spread_deg: f64,
    /// Highest loss of the offset profile above its minimum (total loss).
    pub profile_depth: f64,
    /// Whether the profile is deep enough (`min_profile_depth`) to tell
    /// the clock; when not, `offset_sigma_s` is that of an offset uniform
    /// in ±`max_offset_s` and `rotation_uncertainty` spans the rotations of
    /// the whole profile.
    pub clock_determined: bool,
}

impl Alignment {
    /// The rotation's σ about its least certain axis, degrees.
    pub fn rotation_sigma_deg(&self) -> f64 {
        self.rotation_uncertainty.max_sigma_rad().to_degrees()
    }
}

/// The projected states of one frame under one hypothesis, on both cue
/// stencils (see [`CueSource`]).
#[derive(Clone, Copy, Debug)]
struct Projected {
    /// Forward stencil at frame k: pixel, velocity, acceleration, flow over
    /// the next interval, and the ray before the correction.
    pixel: Vector2<f64>,
    velocity: Vector2<f64>,
    acceleration: Vector2<f64>,
    flow: Vector2<f64>,
    ray: Vector3<f64>,
    /// Mid-interval stencil: pixel at `(t_{k−1} + t_k)/2`, velocity over
    /// `t_{k−1} … t_{k+1}`, half the flow over that span, and the ray.
    mid_pixel: Option<Vector2<f64>>,
    mid_velocity: Option<Vector2<f64>>,
    mid_flow: Option<Vector2<f64>>,
    mid_ray: Option<Vector3<f64>>,
}

/// One frame's data.
struct FrameData<'a> {
    /// `t_{k−1}` (absent for the first frame), `t_k`, `t_{k+1}`, `t_{k+2}`.
    previous_s: Option<f64>,
    times_s: [f64; 3],
    cues: &'a [ImageMotion],
    /// The drone's expected projected size, px (NaN: unknown).
    size_px: f64,
    /// The camera frame's index.
    index: usize,
}

/// The problem: everything fixed while θ varies.
pub struct AlignProblem<'a> {
    camera: &'a MeiCamera,
    camera_from_rig: Isometry3<f64>,
    frames: Vec<FrameData<'a>>,
    track: &'a dyn PositionSource,
    params: AlignParams,
}

/// The state of one association.
#[derive(Clone, Copy, Debug)]
struct Pair {
    frame: usize,
    cue: usize,
    /// IRLS weight ρ'(L).
    weight: f64,
    /// Whether L is below the scale `c` (a match, for counting).
    matched: bool,
}

fn rotation(omega: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(*omega)
}

impl<'a> AlignProblem<'a> {
    /// Frames are camera frames `k` with stamps `times_s[k]` (camera clock,
    /// seconds since the epoch) and cues `cues[k]`.
    pub fn new(
        camera: &'a MeiCamera,
        camera_from_rig: Isometry3<f64>,
        times_s: &[f64],
        cues: &'a [Vec<ImageMotion>],
        track: &'a dyn PositionSource,
        params: AlignParams,
    ) -> Self {
        let frames = (0..times_s.len().saturating_sub(2))
            .filter(|&k| !cues[k].is_empty())
            .map(|k| FrameData {
                previous_s: k.checked_sub(1).map(|j| times_s[j]),
                times_s: [times_s[k], times_s[k + 1], times_s[k + 2]],
                cues: &cues[k],
                size_px: f64::NAN,
                index: k,
            })
            .collect();
        Self { camera, camera_from_rig, frames, track, params }
    }

    /// The drone's expected projected size per camera frame (px, NaN where
    /// unknown; indexed like `times_s`), which widens the position scale of
    /// cues on a large drone ([`AlignParams::size_fraction`]).
    pub fn with_drone_sizes(mut self, sizes_px: &[f64]) -> Self {
        for f in &mut self.frames {
            f.size_px = sizes_px.get(f.index).copied().unwrap_or(f64::NAN);
        }
        self
    }

    fn project(&self, frame: &FrameData<'_>, omega: &Vector3<f64>, delta: f64) -> Option<Projected> {
        let r = rotation(omega);
        let point = |t: f64| -> Option<(Vector2<f64>, Vector3<f64>)> {
            let p = self.track.position_at(t + delta)?;
            let in_reported = (self.camera_from_rig * nalgebra::Point3::from(p)).coords;
            Some((self.camera.project_unbounded(&(r * in_reported))?, in_reported.normalize()))
        };
        let [t0, t1, t2] = frame.times_s;
        let (d1, d2) = (t1 - t0, t2 - t1);
        if d1 <= 0.0 || d2 <= 0.0 {
            return None;
        }
        let (u0, ray) = point(t0)?;
        let (u1, _) = point(t1)?;
        let (u2, _) = point(t2)?;
        let v1 = (u1 - u0) / d1;
        let v2 = (u2 - u1) / d2;
        let previous = frame.previous_s.filter(|tp| *tp < t0).and_then(|tp| point(tp).map(|x| (tp, x)));
        let (mid_pixel, mid_velocity, mid_flow, mid_ray) = match previous {
            Some((tp, (up, rp))) => (
                Some((up + u0) * 0.5),
                Some((u1 - up) / (t1 - tp)),
                Some((u1 - up) * 0.5),
                Some((rp + ray).normalize()),
            ),
            None => (None, None, None, None),
        };
        Some(Projected {
            pixel: u0,
            velocity: v1,
            acceleration: (v2 - v1) * (2.0 / (d1 + d2)),
            flow: u1 - u0,
            ray,
            mid_pixel,
            mid_velocity,
            mid_flow,
            mid_ray,
        })
    }

    /// `L` of one cue against a projection, with the position and velocity
    /// scales multiplied by `anneal`.
    fn loss(&self, p: &Projected, cue: &ImageMotion, frame_size_px: f64, dt1: f64, anneal: f64) -> f64 {
        self.residuals(p, cue, frame_size_px, dt1, anneal).map_or(f64::INFINITY, |r| r.iter().map(|x| x * x).sum())
    }

    /// The residual vector whose squared norm is `L` (8 entries, unused
    /// ones 0); `None` when the cue's stencil has no projection.
    fn residuals(&self, p: &Projected, cue: &ImageMotion, frame_size_px: f64, dt1: f64, anneal: f64) -> Option<[f64; 8]> {
        let s = self.params.scale;
        let l = self.params.lambda.sqrt();
        let (pixel, velocity, flow, observed_flow, da) = match cue.source {
            CueSource::Orb | CueSource::Blob => {
                let da = cue.acceleration_px_per_s2.map_or(Vector2::zeros(), |b| (p.acceleration - b) * (l / (s[2] * anneal)));
                (p.pixel, p.velocity, p.flow, cue.velocity_px_per_s * dt1, da)
            }
            CueSource::Event => {
                let (pixel, velocity, flow) = (p.mid_pixel?, p.mid_velocity?, p.mid_flow?);
                // Observed flow over the same span as the predicted one.
                let span = if velocity.norm() > 0.0 { flow.norm() / velocity.norm() } else { dt1 };
                (pixel, velocity, flow, cue.velocity_px_per_s * span, Vector2::zeros())
            }
        };
        let size = if cue.size_px > 0.0 { cue.size_px } else { frame_size_px };
        let s_u = if size.is_finite() { s[0].max(1.0 + self.params.size_fraction * size) } else { s[0] };
        let du = (pixel - cue.position_px) * (l / (s_u * anneal));
        let dv = (velocity - cue.velocity_px_per_s) * (l / (s[1] * anneal));
        let min = self.params.min_motion_px;
        let dn = if flow.norm() >= min && observed_flow.norm() >= min {
            (flow.normalize() - observed_flow.normalize()) / std::f64::consts::SQRT_2
        } else {
            Vector2::zeros()
        };
        Some([du.x, du.y, dv.x, dv.y, da.x, da.y, dn.x, dn.y])
    }

    /// The best cue of every frame under θ (frames without a projection get
    /// none) and the total robust loss.
    fn associate(&self, omega: &Vector3<f64>, delta: f64, anneal: f64) -> (Vec<Pair>, f64, Vec<Option<Projected>>) {
        let cap = self.params.loss_cap;
        let rho = |l: f64| cap * l / (cap + l);
        let mut pairs = Vec::new();
        let mut total = 0.0;
        let mut projections = Vec::with_capacity(self.frames.len());
        for (f, frame) in self.frames.iter().enumerate() {
            let proj = self.project(frame, omega, delta);
            projections.push(proj);
            let Some(p) = proj else {
                total += cap;
                continue;
            };
            let dt1 = frame.times_s[1] - frame.times_s[0];
            let best = frame
                .cues
                .iter()
                .enumerate()
                .map(|(j, c)| (j, self.loss(&p, c, frame.size_px, dt1, anneal)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match best {
                Some((j, l)) if l.is_finite() => {
                    total += rho(l);
                    let weight = (cap / (cap + l)).powi(2);
                    pairs.push(Pair { frame: f, cue: j, weight, matched: l <= cap });
                }
                _ => total += cap,
            }
        }
        (pairs, total, projections)
    }

    /// Weighted Kabsch: the rotation taking predicted rays onto the lifted
    /// rays of the paired cues.
    fn kabsch(&self, pairs: &[Pair], projections: &[Option<Projected>]) -> Option<UnitQuaternion<f64>> {
        let mut h = Matrix3::zeros();
        let mut n = 0;
        for pair in pairs {
            let Some(p) = projections[pair.frame] else { continue };
            let cue = &self.frames[pair.frame].cues[pair.cue];
            let Some(b) = self.camera.lift(&cue.position_px) else { continue };
            let ray = match cue.source {
                CueSource::Orb | CueSource::Blob => p.ray,
                CueSource::Event => {
                    let Some(r) = p.mid_ray else { continue };
                    r
                }
            };
            h += pair.weight * b.into_inner() * ray.transpose();
            n += 1;
        }
        if n < 3 {
            return None;
        }
        let svd = h.svd(true, true);
        let (u, v_t) = (svd.u?, svd.v_t?);
        let mut d = Matrix3::identity();
        if (u * v_t).determinant() < 0.0 {
            d[(2, 2)] = -1.0;
        }
        let r = nalgebra::Rotation3::from_matrix_unchecked(u * d * v_t);
        Some(UnitQuaternion::from_rotation_matrix(&r))
    }

    /// Rotation at a fixed offset by annealed association + Kabsch.
    fn rotation_at(&self, delta: f64) -> (Vector3<f64>, f64) {
        if self.params.grid_at_prior_rotation {
            let omega = self.params.prior_rotation_rad;
            let (_, loss, _) = self.associate(&omega, delta, 1.0);
            return (omega, loss);
        }
        let mut omega = self.params.prior_rotation_rad;
        for anneal in [8.0, 4.0, 2.0, 1.0] {
            for _ in 0..2 {
                let (pairs, _, proj) = self.associate(&omega, delta, anneal);
                let Some(r) = self.kabsch(&pairs, &proj) else { break };
                let w = r.scaled_axis();
                if w.norm() <= self.params.max_rotation_rad {
                    omega = w;
                }
            }
        }
        let (_, loss, _) = self.associate(&omega, delta, 1.0);
        (omega, loss)
    }

    fn prior_cost(&self, omega: &Vector3<f64>) -> f64 {
        (omega - self.params.prior_rotation_rad).norm_squared() / self.params.prior_rotation_sigma_rad.powi(2)
    }

    fn stacked_residuals(&self, x: &Vector4<f64>, pairs: &[Pair]) -> Option<Vec<f64>> {
        let omega = Vector3::new(x[0], x[1], x[2]);
        let mut out = Vec::with_capacity(pairs.len() * 8 + 3);
        out.extend(((omega - self.params.prior_rotation_rad) / self.params.prior_rotation_sigma_rad).iter());
        for pair in pairs {
            let frame = &self.frames[pair.frame];
            let p = self.project(frame, &omega, x[3])?;
            let dt1 = frame.times_s[1] - frame.times_s[0];
            let w = pair.weight.sqrt();
            out.extend(self.residuals(&p, &frame.cues[pair.cue], frame.size_px, dt1, 1.0)?.iter().map(|r| r * w));
        }
        Some(out)
    }

    /// Levenberg–Marquardt on θ with re-association; returns θ and the
    /// Gauss–Newton covariance scale.
    fn refine(&self, mut x: Vector4<f64>) -> (Vector4<f64>, Option<Matrix4<f64>>) {
        let mut mu = 1e-3;
        let mut cov = None;
        for _ in 0..15 {
            let (pairs, loss, _) = self.associate(&Vector3::new(x[0], x[1], x[2]), x[3], 1.0);
            if pairs.len() < 4 {
                break;
            }
            let Some(r0) = self.stacked_residuals(&x, &pairs) else { break };
            let loss = loss + self.prior_cost(&Vector3::new(x[0], x[1], x[2]));
            let steps = [1e-5, 1e-5, 1e-5, 1e-4];
            let mut jac = vec![[0.0; 4]; r0.len()];
            let mut ok = true;
            for (c, h) in steps.iter().enumerate() {
                let mut xp = x;
                let mut xm = x;
                xp[c] += h;
                xm[c] -= h;
                match (self.stacked_residuals(&xp, &pairs), self.stacked_residuals(&xm, &pairs)) {
                    (Some(a), Some(b)) => {
                        for i in 0..r0.len() {
                            jac[i][c] = (a[i] - b[i]) / (2.0 * h);
                        }
                    }
                    _ => ok = false,
                }
            }
            if !ok {
                break;
            }
            let mut jtj = Matrix4::zeros();
            let mut jtr = Vector4::zeros();
            // The prior's rows (the first three) and the frames' apart:
            // the frames' scale comes from their own residuals.
            let mut prior_info = Matrix4::zeros();
            for (i, (row, r)) in jac.iter().zip(&r0).enumerate() {
                let j = Vector4::from_row_slice(row);
                jtj += j * j.transpose();
                jtr += j * *r;
                if i < 3 {
                    prior_info += j * j.transpose();
                }
            }
            let dof = (r0.len() as f64 - 3.0 - 4.0).max(1.0);
            let sigma2 = r0.iter().skip(3).map(|r| r * r).sum::<f64>() / dof;
            cov = self.honest_covariance(&(jtj - prior_info), &prior_info, sigma2);
            let mut improved = false;
            for _ in 0..6 {
                let damped = jtj + Matrix4::from_diagonal(&jtj.diagonal()) * mu;
                let Some(step) = damped.lu().solve(&(-jtr)) else { break };
                let candidate = x + step;
                let omega = Vector3::new(candidate[0], candidate[1], candidate[2]);
                let in_range = omega.norm() <= self.params.max_rotation_rad && candidate[3].abs() <= self.params.max_offset_s;
                let (_, new_loss, _) = self.associate(&omega, candidate[3], 1.0);
                let new_loss = new_loss + self.prior_cost(&omega);
                if in_range && new_loss < loss {
                    x = candidate;
                    mu = (mu * 0.3).max(1e-7);
                    improved = true;
                    break;
                }
                mu *= 10.0;
            }
            if !improved {
                break;
            }
        }
        (x, cov)
    }

    /// The covariance of θ from the frames' information (unit residual
    /// weights, scaled by their variance `sigma2` and divided by the frames
    /// that share one error) and the prior's at its own σ.
    fn honest_covariance(&self, frames_info: &Matrix4<f64>, prior_info: &Matrix4<f64>, sigma2: f64) -> Option<Matrix4<f64>> {
        let n = self.params.correlated_frames.max(1.0);
        let prior = if self.params.prior_sigma_per_correlated_frame { prior_info / n } else { *prior_info };
        (frames_info / (sigma2.max(1e-12) * n) + prior).try_inverse()
    }

    /// The clock error that bright cues `light_offset_sigma_m` ahead of
    /// the centre along the flight would cause, s: in the least squares
    /// that fixes the offset, each matched frame counts by its IRLS weight
    /// times its image speed squared, and a bright one is off by
    /// `offset · closing / speed` (3-D speed, at least 0.5 m/s; `closing`
    /// the cosine between the flight and the way to the camera: the front
    /// lights lead while the drone closes, the rear one trails while it
    /// recedes, and from the side both show), so a flight that closes and
    /// then recedes cancels part of it.
    fn light_offset_sigma_s(&self, pairs: &[Pair], projections: &[Option<Projected>], delta: f64) -> f64 {
        let sigma_m = self.params.light_offset_sigma_m;
        if !(sigma_m > 0.0) {
            return 0.0;
        }
        let camera_in_rig = self.camera_from_rig.inverse().translation.vector;
        let (mut lead, mut total) = (0.0, 0.0);
        for pair in pairs.iter().filter(|p| p.matched) {
            let (frame, Some(pr)) = (&self.frames[pair.frame], projections[pair.frame]) else { continue };
            let cue = &frame.cues[pair.cue];
            let image_speed = match cue.source {
                CueSource::Event => pr.mid_velocity.unwrap_or(pr.velocity),
                CueSource::Orb | CueSource::Blob => pr.velocity,
            }
            .norm();
            let w = pair.weight * image_speed * image_speed;
            total += w;
            if cue.bright {
                let [t0, t1, _] = frame.times_s;
                let (Some(a), Some(b)) = (self.track.position_at(t0 + delta), self.track.position_at(t1 + delta)) else { continue };
                if !(t1 > t0) {
                    continue;
                }
                let velocity = (b - a) / (t1 - t0);
                let speed = velocity.norm().max(0.5);
                // How squarely the drone closes on the camera (+1) or
                // recedes (−1): the front lights face it, then the rear.
                let closing = velocity.dot(&(camera_in_rig - a).normalize()) / speed;
                lead += w * closing / speed;
            }
        }
        if total > 0.0 { sigma_m * lead.abs() / total } else { 0.0 }
    }

    /// Frames with cues.
    pub fn frames_considered(&self) -> usize {
        self.frames.len()
    }

    /// Per matched frame at θ: (frame time, cue source, loss, predicted
    /// minus observed position in px) (for diagnostics).
    pub fn matches(&self, omega: &Vector3<f64>, delta_s: f64) -> Vec<(f64, CueSource, f64, Vector2<f64>)> {
        let (pairs, _, proj) = self.associate(omega, delta_s, 1.0);
        pairs
            .iter()
            .filter(|p| p.matched)
            .filter_map(|p| {
                let frame = &self.frames[p.frame];
                let cue = &frame.cues[p.cue];
                let pr = proj[p.frame]?;
                let dt1 = frame.times_s[1] - frame.times_s[0];
                let predicted = match cue.source {
                    CueSource::Event => pr.mid_pixel?,
                    CueSource::Orb | CueSource::Blob => pr.pixel,
                };
                Some((frame.times_s[0], cue.source, self.loss(&pr, cue, frame.size_px, dt1, 1.0), predicted - cue.position_px))
            })
            .collect()
    }

    /// The capped loss at θ = (ω, δ) and the number of matched frames
    /// (for diagnostics).
    pub fn total_loss(&self, omega: &Vector3<f64>, delta_s: f64) -> (f64, usize) {
        let (pairs, loss, _) = self.associate(omega, delta_s, 1.0);
        (loss + self.prior_cost(omega), pairs.iter().filter(|p| p.matched).count())
    }
}

/// The grid stage: for each offset δ of the grid, in order, δ, the rotation
/// solved at δ and its loss (prior included when `with_prior`). The offsets
/// are independent, so they are shared out over the machine's threads.
fn grid_profile(problem: &AlignProblem<'_>, with_prior: bool) -> Vec<(f64, Vector3<f64>, f64)> {
    let p = &problem.params;
    let steps = (p.max_offset_s / p.grid_step_s).round() as i64;
    let deltas: Vec<f64> = (-steps..=steps).map(|i| i as f64 * p.grid_step_s).collect();
    crate::par::map_ordered(&deltas, |&d| {
        let (w, l) = problem.rotation_at(d);
        (d, w, if with_prior { l + problem.prior_cost(&w) } else { l })
    })
}

/// The grid stage's profile: for each offset δ, the capped total loss
/// after solving the rotation at that δ, and that rotation (axis-angle, rad).
pub fn offset_profile(problem: &AlignProblem<'_>) -> Vec<(f64, f64, [f64; 3])> {
    grid_profile(problem, false).into_iter().map(|(d, w, l)| (d, l, [w.x, w.y, w.z])).collect()
}

/// Estimates the rotation correction and camera clock offset (see the module
/// docs). `None` when fewer than `min_frames` frames match at the estimate.
pub fn align(problem: &AlignProblem<'_>) -> Option<Alignment> {
    let p = &problem.params;
    let considered = problem.frames_considered();
    if considered < p.min_frames {
        return None;
    }
    let (_, loss0, _) = problem.associate(&Vector3::zeros(), 0.0, 1.0);
    let profile = grid_profile(problem, true);
    let &(best_delta, best_omega, best_loss) = profile.iter().min_by(|a, b| a.2.total_cmp(&b.2))?;
    let x0 = Vector4::new(best_omega.x, best_omega.y, best_omega.z, best_delta);
    let (x, cov) = problem.refine(x0);
    let omega = Vector3::new(x[0], x[1], x[2]);
    let (pairs, loss, projections) = problem.associate(&omega, x[3], 1.0);
    let matched = pairs.iter().filter(|p| p.matched).count();
    if matched < p.min_frames {
        return None;
    }
    let light_sigma = problem.light_offset_sigma_s(&pairs, &projections, x[3]);
    let rays: Vec<Vector3<f64>> = pairs
        .iter()
        .filter(|p| p.matched)
        .filter_map(|pair| problem.camera.lift(&problem.frames[pair.frame].cues[pair.cue].position_px))
        .map(|r| r.into_inner())
        .collect();
    let mean = rays.iter().fold(Vector3::zeros(), |a, r| a + r).normalize();
    let mut angles: Vec<f64> = rays.iter().map(|r| r.angle(&mean)).collect();
    angles.sort_by(f64::total_cmp);
    // Twice the 90th-percentile angle from the mean direction: a diameter
    // that a few stray matches do not inflate.
    let spread = angles.get(((angles.len() as f64 - 1.0) * 0.9).round() as usize).map_or(0.0, |a| 2.0 * a.to_degrees());
    let (gn_rot, gn_off_sigma) = cov.map_or((Matrix3::zeros(), 0.0), |c| {
        let rc: Matrix3<f64> = c.fixed_view::<3, 3>(0, 0).into_owned();
        ((rc + rc.transpose()) / 2.0, c[(3, 3)].max(0.0).sqrt())
    });
    // The profile's uncertainty: the offsets whose loss is within
    // `profile_delta_loss` of the best are all consistent with the images;
    // their spread is the offset's uncertainty, and the spread of their
    // rotations the rotation's (a straight flight trades a clock offset for
    // a rotation along the motion). Never below the local Gauss–Newton σ.
    let within: Vec<&(f64, Vector3<f64>, f64)> =
        profile.iter().filter(|(_, _, l)| *l <= best_loss + p.profile_delta_loss).collect();
    let from_best = |w: &Vector3<f64>| (rotation(w) * rotation(&best_omega).inverse()).scaled_axis();
    let off_spread = within.iter().map(|(d, _, _)| (d - best_delta).abs()).fold(0.0, f64::max);
    // The widest rotation of the confidence region, as a direction: a
    // straight flight trades the clock for a rotation about one axis.
    let rot_spread = within.iter().map(|(_, w, _)| from_best(w)).fold(Vector3::zeros(), |a, b| if b.norm() > a.norm() { b } else { a });
    let mut off_sigma = off_spread.max(p.grid_step_s / 2.0).max(gn_off_sigma).hypot(light_sigma);
    let mut uncertainty = RotationUncertainty { covariance_rad2: gn_rot + rot_spread * rot_spread.transpose() };
    // A profile that hardly rises anywhere in the search range does not
    // tell the clock: any offset is as consistent as the minimum, which
    // then sits where the cues' noise puts it (measured: an Avia-only rig,
    // profile 385 → 406 over ±300 ms, minimum 201 ms from the truth, the
    // rotation 1.5° off with it).
    let profile_depth = profile.iter().map(|x| x.2).fold(best_loss, f64::max) - best_loss;
    let clock_determined = profile_depth >= p.min_profile_depth;
    if !clock_determined {
        off_sigma = off_sigma.max(p.max_offset_s / 3f64.sqrt());
        let all = profile.iter().map(|(_, w, _)| from_best(w).norm()).fold(0.0, f64::max);
        uncertainty = uncertainty.floored(all);
    }
    Some(Alignment {
        rotation_correction: rotation(&omega),
        camera_offset_s: x[3],
        frames_matched: matched,
        frames_considered: considered,
        loss_initial: loss0 / considered as f64,
        loss_final: loss / considered as f64,
        rotation_uncertainty: uncertainty,
        offset_sigma_s: off_sigma,
        offset_light_sigma_s: light_sigma,
        observed_spread_deg: spread,
        profile_depth,
        clock_determined,
    })
}

#[cfg(test)]
mod tests;
