//! Image tracklets: one source's cues linked frame to frame where the link
//! is unambiguous, and their association with a track as a whole.
//!
//! A single frame's cue can be taken for the drone only where the track
//! predicts its pixel to within a couple of pixels, since anything else in a
//! wider gate could be the drone as well. A tracklet carries more evidence:
//! over a window of frames it must stay inside the track's gate on every
//! frame and move as the track predicts, its velocity fitted over the
//! window rather than differenced over one frame (a 5-px blob's centroid
//! moves in whole-pixel steps, so one-frame velocities of 4 and 28 px/s
//! alternate for a drone at 20 px/s). A static feature in the gate fails
//! the velocity test; another tracklet that passes both tests over the same
//! time makes both ambiguous, and neither is taken. So a radar-only stretch
//! whose prediction is several pixels wide still takes the drone's cue.
//!
//! Off by default (`LabelConfig::bearing_tracklet_min_points` = 0): on the
//! simulator's logs it gained labels on one log and cost precision on
//! another (pipeline/label/RESULTS.md, session 15).

use nalgebra::Vector2;

use super::{Bearing, BearingCamera, BearingParams, Stencil, predict, stencil_of};
use crate::cues::{CueSource, ImageMotion};
use crate::kinematics::Trajectory;

/// One cue of a tracklet.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Point {
    frame: usize,
    /// Index of the cue in its frame's list.
    cue: usize,
    /// Reference time of the cue's stencil, s.
    time_s: f64,
    position_px: Vector2<f64>,
    size_px: f64,
}

/// Cues of one source, one per frame (a frame may be skipped).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Tracklet {
    points: Vec<Point>,
}

/// The reference time of a cue of frame `k` by its stencil (`None`: the
/// mid-interval of frame 0).
pub(super) fn cue_time_s(times_s: &[f64], k: usize, stencil: Stencil, offset_s: f64) -> Option<f64> {
    match stencil {
        Stencil::Frame => Some(times_s[k] + offset_s),
        Stencil::MidInterval => k.checked_sub(1).map(|j| 0.5 * (times_s[j] + times_s[k]) + offset_s),
    }
}

/// Links each source's cues into tracklets: a cue joins an open tracklet
/// when it is the only cue within `gate_px` (plus half the cue's size) of
/// the tracklet's extrapolated position and that tracklet is the only one
/// claiming it. A tracklet with two candidates, or sharing its one with
/// another, ends there; one frame may be missed. Tracklets shorter than
/// `min_points` are dropped.
pub(super) fn link(
    times_s: &[f64],
    cues: &[Vec<ImageMotion>],
    offset_s: f64,
    gate_px: f64,
    min_points: usize,
) -> Vec<Tracklet> {
    struct Open {
        points: Vec<Point>,
        velocity_px_per_s: Vector2<f64>,
    }
    let mut done = Vec::new();
    for source in [CueSource::Orb, CueSource::Blob, CueSource::Event] {
        let stencil = stencil_of(source);
        let mut open: Vec<Open> = Vec::new();
        for (k, frame) in cues.iter().enumerate() {
            let Some(t) = cue_time_s(times_s, k, stencil, offset_s) else { continue };
            let (index, here): (Vec<usize>, Vec<&ImageMotion>) =
                frame.iter().enumerate().filter(|(_, c)| c.source == source).unzip();
            let candidates: Vec<Vec<usize>> = open
                .iter()
                .map(|o| {
                    let last = o.points[o.points.len() - 1];
                    let predicted = last.position_px + o.velocity_px_per_s * (t - last.time_s);
                    (0..here.len())
                        .filter(|&j| (here[j].position_px - predicted).norm() <= gate_px + 0.5 * here[j].size_px.max(last.size_px))
                        .collect()
                })
                .collect();
            let mut claimants = vec![0usize; here.len()];
            for c in &candidates {
                for &j in c {
                    claimants[j] += 1;
                }
            }
            let mut taken = vec![false; here.len()];
            let mut keep = Vec::new();
            for (mut o, c) in open.drain(..).zip(&candidates) {
                let last_frame = o.points[o.points.len() - 1].frame;
                let closed = match c.as_slice() {
                    [j] if claimants[*j] == 1 => {
                        let cue = here[*j];
                        let point =
                            Point { frame: k, cue: index[*j], time_s: t, position_px: cue.position_px, size_px: cue.size_px };
                        // Velocity over the last few points (whole-pixel
                        // steps average out), the cue's own at first.
                        let back = o.points.len().saturating_sub(4);
                        let first = o.points[back];
                        o.velocity_px_per_s = (point.position_px - first.position_px) / (point.time_s - first.time_s).max(1e-3);
                        o.points.push(point);
                        taken[*j] = true;
                        false
                    }
                    [] => k > last_frame + 1,
                    _ => true,
                };
                if closed {
                    done.push(Tracklet { points: o.points });
                } else {
                    keep.push(o);
                }
            }
            open = keep;
            for (j, cue) in here.iter().enumerate() {
                if !taken[j] {
                    let point = Point { frame: k, cue: index[j], time_s: t, position_px: cue.position_px, size_px: cue.size_px };
                    open.push(Open { points: vec![point], velocity_px_per_s: cue.velocity_px_per_s });
                }
            }
        }
        done.extend(open.into_iter().map(|o| Tracklet { points: o.points }));
    }
    done.retain(|t| t.points.len() >= min_points);
    done
}

/// Each cue's image velocity fitted over its tracklet's points within
/// `half` places of it (`None`: not in a tracklet), indexed like `cues`: a
/// truer velocity than one frame's difference, which whole-pixel steps
/// make jump (a still feature of the scene reads 1 and 28 px/s in turn).
pub(super) fn smoothed_velocities(
    tracklets: &[Tracklet],
    cues: &[Vec<ImageMotion>],
    half: usize,
) -> Vec<Vec<Option<Vector2<f64>>>> {
    let mut out: Vec<Vec<Option<Vector2<f64>>>> = cues.iter().map(|c| vec![None; c.len()]).collect();
    for tracklet in tracklets {
        let points: Vec<(f64, Vector2<f64>)> = tracklet.points.iter().map(|p| (p.time_s, p.position_px)).collect();
        for (i, p) in tracklet.points.iter().enumerate() {
            let window = &points[i.saturating_sub(half)..(i + half + 1).min(points.len())];
            out[p.frame][p.cue] = least_squares_velocity(window);
        }
    }
    out
}

/// A window of a tracklet that fits the track.
struct Candidate {
    tracklet: usize,
    /// Inside the gate on every point and moving as the track does; else
    /// only a rival (moving, inside the ambiguity gate on some point).
    fits: bool,
    t0: f64,
    t1: f64,
    /// How far apart two cues may be and still be one observation, px.
    span_px: f64,
    points: Vec<Point>,
}

impl Candidate {
    /// Whether `self` and `other` are one observation: on every frame both
    /// have a cue, the cues are within the larger span.
    fn is_one_with(&self, other: &Candidate) -> bool {
        let span = self.span_px.max(other.span_px);
        self.points.iter().all(|p| {
            other.points.iter().filter(|q| q.frame == p.frame).all(|q| (p.position_px - q.position_px).norm() <= span)
        })
    }
}

/// The bearings of the tracklets' windows that fit `trajectory` (see the
/// module docs) on the frames marked in `frames`. Rivals are tracklets too:
/// a moving distractor whose links keep breaking (shorter than a window)
/// is not seen as one — one reason this stays off by default.
pub(super) fn associate(
    trajectory: &Trajectory,
    frames: &[bool],
    tracklets: &[Tracklet],
    camera: &BearingCamera<'_>,
    params: &BearingParams,
) -> Vec<Bearing> {
    let w = params.tracklet_min_points.max(2);
    let mut candidates = Vec::new();
    for (id, tracklet) in tracklets.iter().enumerate() {
        // Runs of points on bearing frames with a prediction precise enough.
        let mut runs: Vec<Vec<(Point, super::Prediction)>> = vec![Vec::new()];
        for p in &tracklet.points {
            let prediction = frames[p.frame]
                .then(|| predict(camera, &trajectory.state_at(p.time_s)))
                .flatten()
                .filter(|q| q.cov_px.symmetric_eigenvalues().max().sqrt() <= params.tracklet_max_pixel_sigma_px);
            match (prediction, runs.last_mut()) {
                (Some(q), Some(run)) => run.push((*p, q)),
                _ => runs.push(Vec::new()),
            }
        }
        for run in runs.iter().filter(|r| r.len() >= w) {
            let n_windows = run.len() / w;
            for i in 0..n_windows {
                let end = if i + 1 == n_windows { run.len() } else { (i + 1) * w };
                let window = &run[i * w..end];
                if let Some(c) = fit_window(id, window, camera, params) {
                    candidates.push(c);
                }
            }
        }
    }
    // A fitting window with a rival from another tracklet over the same
    // time is ambiguous, unless the two are one observation (a large
    // drone's two lights): then the longer one stands for both.
    let mut out = Vec::new();
    for (i, a) in candidates.iter().enumerate().filter(|(_, a)| a.fits) {
        let mut keep = true;
        for (j, b) in candidates.iter().enumerate() {
            if i == j || a.tracklet == b.tracklet || a.t1 < b.t0 || b.t1 < a.t0 {
                continue;
            }
            if !a.is_one_with(b) || b.points.len() > a.points.len() || (b.points.len() == a.points.len() && j < i) {
                keep = false;
                break;
            }
        }
        if keep {
            out.extend(a.points.iter().map(|p| Bearing { time_s: p.time_s, pixel: p.position_px, size_px: p.size_px }));
        }
    }
    out
}

/// The window as a candidate: it fits when every point is inside the gate
/// and its fitted image velocity moves as the track does; it is a rival
/// when it moves faster than a static feature and any of its points is
/// inside the ambiguity gate.
fn fit_window(
    tracklet: usize,
    window: &[(Point, super::Prediction)],
    camera: &BearingCamera<'_>,
    params: &BearingParams,
) -> Option<Candidate> {
    let d2: Vec<f64> = window.iter().map(|(p, q)| q.chi2(&p.position_px, p.size_px, camera)).collect();
    if !d2.iter().any(|&d| d <= params.ambiguity_chi2) {
        return None;
    }
    let velocity = fitted_velocity(window)?;
    if !(velocity.norm() > params.static_px_per_s) {
        return None;
    }
    // Each half must move too: a drone's blob that merges into a feature
    // of the scene as it passes, the link then going on along the feature,
    // gives a window half moving, half still.
    let (first, second) = window.split_at(window.len() / 2);
    let halves_move = [first, second]
        .iter()
        .all(|h| fitted_velocity(h).is_some_and(|v| v.norm() > params.static_px_per_s));
    // Against the window's mean prediction, with the largest velocity σ.
    let n = window.len() as f64;
    let mean = super::Prediction {
        velocity_px_per_s: window.iter().map(|(_, q)| q.velocity_px_per_s).sum::<Vector2<f64>>() / n,
        velocity_sigma_px_per_s: window.iter().map(|(_, q)| q.velocity_sigma_px_per_s).fold(0.0, f64::max),
        ..window[0].1
    };
    let inside = d2.iter().all(|&d| d <= params.gate_chi2);
    Some(Candidate {
        tracklet,
        fits: inside && halves_move && mean.moves_along(velocity, params),
        t0: window[0].0.time_s,
        t1: window[window.len() - 1].0.time_s,
        span_px: window.iter().map(|(p, q)| q.span_px(p.size_px, camera)).fold(0.0, f64::max),
        points: window.iter().map(|(p, _)| *p).collect(),
    })
}

/// The least-squares image velocity of the points over their times, px/s.
fn fitted_velocity(points: &[(Point, super::Prediction)]) -> Option<Vector2<f64>> {
    let samples: Vec<(f64, Vector2<f64>)> = points.iter().map(|(p, _)| (p.time_s, p.position_px)).collect();
    least_squares_velocity(&samples)
}

/// The slope of positions over times, px/s (`None`: one time only).
fn least_squares_velocity(samples: &[(f64, Vector2<f64>)]) -> Option<Vector2<f64>> {
    let n = samples.len() as f64;
    let t_mean = samples.iter().map(|(t, _)| t).sum::<f64>() / n;
    let p_mean = samples.iter().map(|(_, p)| p).sum::<Vector2<f64>>() / n;
    let stt: f64 = samples.iter().map(|(t, _)| (t - t_mean).powi(2)).sum();
    (stt > 0.0).then(|| samples.iter().map(|(t, p)| (p - p_mean) * (t - t_mean)).sum::<Vector2<f64>>() / stt)
}
