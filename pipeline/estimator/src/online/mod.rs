//! The online estimator: one per camera stream, fed frames one at a time in
//! stamp order, used by `evaluate` and by the service alike.
//!
//! Per frame:
//! 1. events from the previous frame (or the real event frame given);
//! 2. windows — full-resolution `crop_px` crops, because a drone is 1–10 px
//!    and a downscaled frame loses it (on a camera of another angular
//!    resolution than the model's training camera, `crop_px / scale`
//!    native pixels resampled to `crop_px`, the model's canonical camera:
//!    [`crate::optics`]):
//!    * **track window** at the pixel track's prediction (the last estimate
//!      moved by its image velocity), with X2_ORB measured around it;
//!    * **cue windows** on candidate blobs over the whole frame (acquisition
//!      and re-acquisition: the coarse pass that costs one blob labelling,
//!      not a model call per tile): by default **foreground** blobs — pixels
//!      that stand out of their own running background, most significant
//!      first — or, as an ablation, two-polarity **event** blobs, most events
//!      first. Up to `max_cue_windows` while lost or coasting, up to
//!      `cue_windows_while_tracking` while the track was detected on the
//!      previous frame, skipping blobs the track window covers. Measured
//!      with `examples/acquisition` on four held-out sim logs (drone visible
//!      within 50 m): the largest foreground blob lies on the drone on
//!      79 / 86 / 100 / 82 % of frames, the two largest event blobs on
//!      40 / 0 / 97 / 3 % (slow drones fire few events; night gain noise
//!      fires ~60 event blobs per frame);
//!    * **still windows** during the stream's first `still_acquisition_s`
//!      while no track is held: salient blobs of the frame — compact
//!      patches that stand out of their neighbourhood —, `still_windows` a
//!      frame in turn, where the frame has at most `still_candidates` of
//!      them; a query there starts a track from `still_threshold`. The
//!      running background learns a drone that hovers from the first frame
//!      as background, so the foreground cue never proposes it until it
//!      moves (measured in session 32: s822 0–2 s and s823 0–1.2 s lost,
//!      though a window on the drone scores 0.95–0.97);
//!    * optionally **sweep windows**: tiles visited round-robin while no
//!      track exists (the event-free acquisition, for the ablation);
//! 3. one batched model call over all windows;
//! 4. the best query: queries inside the track's gate need `object_prob ≥
//!    object_threshold`, others `≥ acquisition_threshold`; the highest
//!    `object_prob` wins, in-gate queries counting `gate_preference` more
//!    when a cue blob lies within `support_radius_px` of them (a track that
//!    slid onto something static, with no foreground there, holds no
//!    preference against the moving drone); an out-of-gate winner
//!    (re)starts the track;
//! 5. 3-D position/velocity: f3's X3 of that query — its range along the
//!    viewing ray of X2's pixel (the stream's camera calibration gives the
//!    ray; f3 gives the range) — through a constant-velocity Kalman filter
//!    ([`PositionFilter`]); forecasts are the motion head's displacements,
//!    weighed against the filter's constant-velocity ones by the model's
//!    `forecast_head_weight` (fitted by the σ calibration), applied to the
//!    filtered position, each at most `max_speed_mps · Δt`
//!    long (no airframe flies faster; a track that slid off the drone onto
//!    clutter had the head forecasting 230 m away at 5 s, measured on s207).
//!
//! σ reported with a forecast is the radius that holds the forecast error
//! with 68.3 % probability under an isotropic Gaussian (per-axis σ × 1.878),
//! so "error ≤ σ" is the 1-σ coverage a 1-D reader expects — what
//! `uavcast-eval`'s `within_1_sigma` counts. Its per-axis σ combines the
//! motion head's σ with the filter's current-position σ (the forecast is
//! the head's displacement applied to the filtered position).
//! Frames without an accepted query are "not detected": nothing is made up.

use serde::{Deserialize, Serialize};
use uavcast_model::ModelConfig;
use uavcast_model::samples::shape_crop;
use nalgebra::{Vector2, Vector3};
use uavcast_geometry::RigCamera;
use uavcast_model::arch::RAY_DIM;
use uavcast_model::serving::{NEUTRAL_RAY, QueryOutput};
use uavcast_vision::Rect;
use uavcast_vision::events::EventBlob;

use crate::backend::CropModel;
use crate::cues::CueTracker;
use crate::error::{EstimatorError, Result};
use crate::frame::{FrameRef, window};
use crate::optics::Optics;
use crate::shape_evidence::ShapeEvidence;
use crate::track::{PixelTrack, PositionFilter};
use input::{TrackShape, serving_input};

pub use config::{AcquisitionCue, EstimatorConfig};

/// `sqrt(χ²₃⁻¹(0.6827))`: the 68.3 % radius of a 3-D isotropic Gaussian in units of its per-axis σ.
pub const RADIUS_68_PER_SIGMA: f64 = 1.877_961_8;

/// A detection box in full-image pixels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectedBox {
    pub cx: f64,
    pub cy: f64,
    pub w: f64,
    pub h: f64,
    /// `object_prob` of the query.
    pub score: f64,
}

/// One forecast horizon.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ForecastOut {
    pub horizon_s: f64,
    pub position_m: [f64; 3],
    /// 68.3 % error radius, m (see the module docs).
    pub sigma_m: f64,
    /// The motion head's own per-axis σ (calibrated), before the filter's
    /// position σ is combined in, m (what σ calibration rescales).
    #[serde(skip)]
    pub head_sigma_m: f64,
    /// The motion head's displacement and the filter's constant-velocity
    /// one (v · h), m, before they are weighed and capped (what the
    /// calibration fits the weight on).
    #[serde(skip)]
    pub head_displacement_m: [f64; 3],
    #[serde(skip)]
    pub cv_displacement_m: [f64; 3],
    /// The longest displacement allowed (`max_speed_mps · h`), m.
    #[serde(skip)]
    pub cap_m: f64,
}

/// Where a window came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WindowSource {
    Track,
    Foreground,
    Event,
    Still,
    Sweep,
}

/// What the estimator says about one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub timestamp_ns: i64,
    pub detected: bool,
    pub pixel_box: Option<DetectedBox>,
    /// Rig frame, m and m/s.
    pub position_m: Option<[f64; 3]>,
    pub velocity_mps: Option<[f64; 3]>,
    /// At the model's horizons (empty when not detected).
    pub forecasts: Vec<ForecastOut>,
    /// The window the detection came from.
    pub source: Option<WindowSource>,
    /// Windows the model ran on.
    pub windows: usize,
}

impl Estimate {
    fn not_detected(timestamp_ns: i64, windows: usize) -> Self {
        Self {
            timestamp_ns,
            detected: false,
            pixel_box: None,
            position_m: None,
            velocity_mps: None,
            forecasts: Vec::new(),
            source: None,
            windows,
        }
    }
}

struct Window {
    rect: Rect,
    source: WindowSource,
    x2_orb: [f32; 6],
    track_time_s: f32,
    /// The viewing ray at the window's centre (set once windows are placed).
    pixel_ray: [f32; RAY_DIM],
}

/// The per-stream state (tracks, cues, filters), stepped with any model:
/// [`OnlineEstimator`] pairs it with one; evaluation steps several states
/// (e.g. ablations) with the same model.
pub struct StreamState {
    cfg: EstimatorConfig,
    camera: RigCamera,
    /// The camera's angular resolution at its principal point (`crate::optics`).
    camera_rad_per_px: Option<f64>,
    cues: CueTracker,
    track: Option<PixelTrack>,
    filter: Option<PositionFilter>,
    sweep_next: usize,
    still_next: usize,
    /// The stream's first frame stamp, ns.
    first_ns: Option<i64>,
    last: Option<(i64, usize, usize)>,
    unsupported: UnsupportedRun,
    shape: ShapeEvidence,
}

/// Accepted detections in a row without cue support, and whether the
/// current one may be reported ([`EstimatorConfig::max_unsupported_frames`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct UnsupportedRun {
    run: usize,
}

impl UnsupportedRun {
    /// An accepted detection, cue-supported or not: whether to report it.
    fn detection(&mut self, supported: bool, max_unsupported_frames: usize) -> bool {
        self.run = if supported { 0 } else { self.run + 1 };
        max_unsupported_frames == 0 || self.run <= max_unsupported_frames
    }

    /// A frame without an accepted detection.
    fn miss(&mut self) {
        self.run = 0;
    }
}

/// The per-stream estimator over a model `M`.
pub struct OnlineEstimator<M: CropModel> {
    model: M,
    state: StreamState,
}

impl<M: CropModel> OnlineEstimator<M> {
    /// A fresh stream of `camera`'s frames.
    pub fn new(model: M, cfg: EstimatorConfig, camera: RigCamera) -> Result<Self> {
        Ok(Self { model, state: StreamState::new(cfg, camera)? })
    }

    /// The model's configuration.
    pub fn model_config(&self) -> &ModelConfig {
        self.model.config()
    }

    /// The estimator's configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.state.cfg
    }

    /// Estimates the drone in `frame` (see [`StreamState::step`]).
    pub fn step(&mut self, frame: FrameRef<'_>, real_events: Option<&[i8]>) -> Result<Estimate> {
        self.state.step(&mut self.model, frame, real_events)
    }
}

impl StreamState {
    /// A fresh stream of `camera`'s frames (its calibration puts detections
    /// on their viewing rays).
    pub fn new(cfg: EstimatorConfig, camera: RigCamera) -> Result<Self> {
        if ![cfg.object_threshold, cfg.acquisition_threshold, cfg.still_threshold].iter().all(|t| (0.0..=1.0).contains(t)) {
            return Err(EstimatorError::config("object_threshold", "thresholds must lie in [0, 1]"));
        }
        if !(cfg.still_acquisition_s.is_finite() && cfg.still_acquisition_s >= 0.0) {
            return Err(EstimatorError::config("still_acquisition_s", "must be a non-negative number of seconds"));
        }
        let cues = CueTracker::new(cfg.cues.clone())?;
        Ok(Self {
            cfg,
            camera_rad_per_px: crate::optics::centre_rad_per_px(&camera),
            camera,
            cues,
            track: None,
            filter: None,
            sweep_next: 0,
            still_next: 0,
            first_ns: None,
            last: None,
            unsupported: UnsupportedRun::default(),
            shape: ShapeEvidence::default(),
        })
    }

    /// Estimates the drone in `frame`; `real_events` (one count per pixel)
    /// replaces the simulated event frame when given.
    pub fn step<M: CropModel + ?Sized>(&mut self, model: &mut M, frame: FrameRef<'_>, real_events: Option<&[i8]>) -> Result<Estimate> {
        let t = frame.timestamp_ns;
        if let Some((last_ns, w, h)) = self.last {
            if t <= last_ns {
                return Err(EstimatorError::Frame(format!("stamp {t} ns does not follow {last_ns} ns")));
            }
            if (w, h) != (frame.width, frame.height) {
                return Err(EstimatorError::Frame(format!(
                    "{}×{} frame in a {w}×{h} stream",
                    frame.width, frame.height
                )));
            }
        }
        let (cw, ch) = (self.camera.camera.width_px as usize, self.camera.camera.height_px as usize);
        if (frame.width, frame.height) != (cw, ch) {
            return Err(EstimatorError::Frame(format!(
                "{}×{} frame from a camera calibrated at {cw}×{ch}",
                frame.width, frame.height
            )));
        }
        self.last = Some((t, frame.width, frame.height));
        self.first_ns.get_or_insert(t);
        self.cues.events(&frame, real_events)?;
        let predicted = self.track.as_ref().map(|tr| tr.predict(t));
        let orb = self.cues.orb_state(&frame, predicted)?;
        // Windows in native pixels, as the model's canonical camera sees `crop_px`.
        let optics = if self.cfg.canonical_camera { Optics::new(model.config(), self.camera_rad_per_px) } else { Optics::native(model.config().crop_px) };
        let window_px = optics.window_px;
        let (blobs, blob_source) = self.cue_blobs()?;
        let windows = self.windows(window_px, &frame, predicted, orb, &blobs, blob_source)?;
        if windows.is_empty() {
            return Ok(self.miss(t, 0));
        }
        let prior = self.shape.prior(self.cfg.shape_evidence_crops).filter(|_| self.cfg.use_shape_evidence);
        let track_shape = TrackShape { crop: self.shape.pending.as_deref(), prior: prior.as_deref() };
        let input = serving_input(model.config(), optics, self.cues.event_frame().counts(), &frame, &windows, track_shape)?;
        let out = model.run(&input)?;
        // The track's window classified the last detection's crop.
        if self.shape.pending.is_some()
            && let Some(b) = windows.iter().position(|w| w.source == WindowSource::Track)
            && let Some(logits) = out.shape_logits_of(b)
        {
            self.shape.add(logits);
        }
        self.shape.pending = None;
        let s = window_px as f64;
        let gate = self.track.as_ref().map(|tr| tr.gate_px(&self.cfg.pixel_track));
        // (in gate, prob, rank, window, query, cue-supported)
        let mut best: Option<(bool, f32, f32, usize, QueryOutput, bool)> = None;
        for (b, w) in windows.iter().enumerate() {
            for m in 0..out.queries {
                let Some(q) = out.query(b, m) else { continue };
                let [cx, cy, _, _] = q.box_cxcywh;
                if !(0.0..=1.0).contains(&cx) || !(0.0..=1.0).contains(&cy) {
                    continue;
                }
                let c = [w.rect.x as f64 + f64::from(cx) * s, w.rect.y as f64 + f64::from(cy) * s];
                let in_gate = match (predicted, gate) {
                    (Some(p), Some(g)) => (c[0] - p[0]).hypot(c[1] - p[1]) <= g,
                    _ => false,
                };
                let threshold = match (in_gate, w.source) {
                    (true, _) => self.cfg.object_threshold,
                    (false, WindowSource::Still) => self.cfg.acquisition_threshold.max(self.cfg.still_threshold),
                    (false, _) => self.cfg.acquisition_threshold,
                };
                if q.object_prob < threshold {
                    continue;
                }
                let supported = self.cfg.acquisition_cue.is_none() || cue_supported(&blobs, c, self.cfg.support_radius_px);
                let r = query_rank(&self.cfg, q.object_prob, in_gate, supported);
                if best.as_ref().is_none_or(|(_, _, best_rank, _, _, _)| r > *best_rank) {
                    best = Some((in_gate, q.object_prob, r, b, q, supported));
                }
            }
        }
        let Some((in_gate, prob, _, b, q, supported)) = best else {
            return Ok(self.miss(t, windows.len()));
        };
        let report = self.unsupported.detection(supported, self.cfg.max_unsupported_frames) || prob >= self.cfg.unsupported_report_prob;
        let w = &windows[b];
        let [cx, cy, bw, bh] = q.box_cxcywh.map(f64::from);
        let centre = [w.rect.x as f64 + cx * s, w.rect.y as f64 + cy * s];
        match (&mut self.track, in_gate) {
            (Some(tr), true) => tr.update(&self.cfg.pixel_track, t, centre),
            _ => {
                self.track = Some(PixelTrack::start(t, centre));
                self.filter = None;
                self.shape = ShapeEvidence::default();
            }
        }
        if let Some(head) = &model.config().shape_head {
            self.shape.pending = shape_crop(head, frame.rgb, frame.width, frame.height, centre, 0.5 * (bw + bh) * s);
        }
        // f3 placed the drone on the ray of X2's pixel linearised about the
        // window centre; the exact ray of that pixel, at f3's range:
        let graph_position = [q.x3[0], q.x3[1], q.x3[2]].map(f64::from);
        let raw = self.on_exact_ray(optics, &q, graph_position);
        let origin: [f64; 3] = self.camera.rig_from_camera.translation.vector.into();
        let (position, velocity) = if self.cfg.smoothing {
            match &mut self.filter {
                Some(f) => {
                    f.update(&self.cfg.filter, t, raw, origin);
                }
                None => self.filter = Some(PositionFilter::start(&self.cfg.filter, t, raw, origin)),
            }
            let f = self.filter.as_ref().ok_or_else(|| EstimatorError::Frame("filter missing".into()))?;
            (f.position(), f.velocity())
        } else {
            (raw, [q.x3[3], q.x3[4], q.x3[5]].map(f64::from))
        };
        // The track goes on, but a detection nothing in the image has
        // moved at for this long is not reported as the drone.
        if !report {
            return Ok(Estimate::not_detected(t, windows.len()));
        }
        // The forecast starts from the filtered position, so its error holds
        // that position's error too: per-axis σ² = σ²(motion head) + σ²(filter).
        let position_sigma = if self.cfg.smoothing { self.filter.as_ref().map_or(0.0, PositionFilter::position_sigma_m) } else { 0.0 };
        let head_weight = model.config().forecast_head_weight.as_deref();
        let forecasts = q
            .forecasts
            .iter()
            .enumerate()
            .map(|(k, f)| {
                let h = f64::from(f.horizon_s);
                let head = [0, 1, 2].map(|a| f64::from(f.position_m[a]) - graph_position[a]);
                let cv = velocity.map(|v| v * h);
                let w = head_weight.and_then(|w| w.get(k)).map_or(1.0, |&w| f64::from(w));
                let cap_m = self.cfg.max_speed_mps * h;
                let d = blended_displacement(head, cv, w, cap_m);
                ForecastOut {
                    horizon_s: h,
                    position_m: [0, 1, 2].map(|a| position[a] + d[a]),
                    sigma_m: f64::from(f.sigma_m).hypot(position_sigma) * RADIUS_68_PER_SIGMA,
                    head_sigma_m: f64::from(f.sigma_m),
                    head_displacement_m: head,
                    cv_displacement_m: cv,
                    cap_m,
                }
            })
            .collect();
        Ok(Estimate {
            timestamp_ns: t,
            detected: true,
            pixel_box: Some(DetectedBox { cx: centre[0], cy: centre[1], w: bw * s, h: bh * s, score: f64::from(prob) }),
            position_m: Some(position),
            velocity_mps: Some(velocity),
            forecasts,
            source: Some(w.source),
            windows: windows.len(),
        })
    }

    /// `graph_position` moved onto the exact viewing ray of the query's X2
    /// pixel, keeping its range from the camera centre (unchanged when the
    /// pixel has no ray).
    fn on_exact_ray(&self, optics: Optics, q: &QueryOutput, graph_position: [f64; 3]) -> [f64; 3] {
        let pixel = [q.x2[0], q.x2[1]].map(|c| f64::from(optics.to_native(c)));
        let Some(ray) = self.camera.pixel_ray(Vector2::from(pixel)) else {
            return graph_position;
        };
        let range = (Vector3::from(graph_position) - ray.origin_m).norm();
        (ray.origin_m + range * ray.direction).into()
    }

    fn miss(&mut self, t: i64, windows: usize) -> Estimate {
        self.unsupported.miss();
        if let Some(tr) = &mut self.track
            && !tr.miss(&self.cfg.pixel_track)
        {
            self.track = None;
            self.filter = None;
            self.shape = ShapeEvidence::default();
        }
        Estimate::not_detected(t, windows)
    }

    /// This frame's blobs of the acquisition cue, largest first (none without a cue).
    fn cue_blobs(&self) -> Result<(Vec<EventBlob>, WindowSource)> {
        Ok(match self.cfg.acquisition_cue {
            None => (Vec::new(), WindowSource::Event),
            Some(AcquisitionCue::Foreground) => (self.cues.foreground_blobs()?, WindowSource::Foreground),
            Some(AcquisitionCue::Events) => (self.cues.candidate_blobs()?, WindowSource::Event),
        })
    }

    fn windows(
        &mut self,
        s: usize,
        frame: &FrameRef<'_>,
        predicted: Option<[f64; 2]>,
        orb: Option<[f32; 6]>,
        blobs: &[EventBlob],
        source: WindowSource,
    ) -> Result<Vec<Window>> {
        let (fw, fh) = (frame.width, frame.height);
        let t = frame.timestamp_ns;
        let mut out = Vec::new();
        if let (Some(tr), Some(p)) = (&self.track, predicted)
            && let Some(rect) = window(p[0], p[1], s, fw, fh)
        {
            let x2_orb = orb.unwrap_or_else(|| tr.motion_state(t));
            out.push(Window { rect, source: WindowSource::Track, x2_orb, track_time_s: tr.age_s(t) as f32, pixel_ray: NEUTRAL_RAY });
        }
        // A blob closer than this to a window's edge is left to its own window.
        let margin = s / 8;
        let covered = |ws: &[Window], c: [f32; 2]| {
            ws.iter().any(|w| {
                let (x, y) = (c[0] as usize, c[1] as usize);
                x >= w.rect.x + margin && x + margin < w.rect.right() && y >= w.rect.y + margin && y + margin < w.rect.bottom()
            })
        };
        if self.cfg.acquisition_cue.is_some() {
            let locked = self.track.as_ref().is_some_and(|tr| tr.misses == 0) && !out.is_empty();
            let limit = if locked { self.cfg.cue_windows_while_tracking } else { self.cfg.max_cue_windows };
            let mut added = 0;
            for blob in blobs {
                if added >= limit {
                    break;
                }
                let c = blob.centroid;
                if covered(&out, c) {
                    continue;
                }
                if let Some(rect) = window(f64::from(c[0]), f64::from(c[1]), s, fw, fh) {
                    out.push(Window { rect, source, x2_orb: [c[0], c[1], 0.0, 0.0, 0.0, 0.0], track_time_s: 0.0, pixel_ray: NEUTRAL_RAY });
                    added += 1;
                }
            }
        }
        let age_s = self.first_ns.map_or(0.0, |t0| (t - t0) as f64 * 1e-9);
        if self.track.is_none() && self.cfg.still_windows > 0 && age_s < self.cfg.still_acquisition_s {
            let salient = self.cues.salient_blobs(frame)?;
            let n = if salient.len() <= self.cfg.still_candidates { salient.len() } else { 0 };
            for _ in 0..self.cfg.still_windows.min(n) {
                let c = salient[self.still_next % n].centroid;
                self.still_next = self.still_next.wrapping_add(1);
                if covered(&out, c) {
                    continue;
                }
                if let Some(rect) = window(f64::from(c[0]), f64::from(c[1]), s, fw, fh) {
                    out.push(Window { rect, source: WindowSource::Still, x2_orb: [c[0], c[1], 0.0, 0.0, 0.0, 0.0], track_time_s: 0.0, pixel_ray: NEUTRAL_RAY });
                }
            }
        }
        if self.cfg.sweep_windows > 0 && self.track.is_none() {
            let (nx, ny) = (fw.div_ceil(s), fh.div_ceil(s));
            for _ in 0..self.cfg.sweep_windows {
                let k = self.sweep_next % (nx * ny);
                self.sweep_next = self.sweep_next.wrapping_add(1);
                let c = [((k % nx) * s + s / 2) as f64, ((k / nx) * s + s / 2) as f64];
                if let Some(rect) = window(c[0], c[1], s, fw, fh) {
                    let x2_orb = [c[0] as f32, c[1] as f32, 0.0, 0.0, 0.0, 0.0];
                    out.push(Window { rect, source: WindowSource::Sweep, x2_orb, track_time_s: 0.0, pixel_ray: NEUTRAL_RAY });
                }
            }
        }
        // A window whose centre has no viewing ray cannot place a detection in 3-D.
        let half = (s / 2) as f64;
        out.retain_mut(|w| match self.camera.pixel_ray(Vector2::new(w.rect.x as f64 + half, w.rect.y as f64 + half)) {
            Some(r) => {
                w.pixel_ray = r.to_row();
                true
            }
            None => false,
        });
        Ok(out)
    }

}

/// Whether a blob's centroid lies within `radius_px` of `centre`.
fn cue_supported(blobs: &[EventBlob], centre: [f64; 2], radius_px: f64) -> bool {
    blobs.iter().any(|b| (f64::from(b.centroid[0]) - centre[0]).hypot(f64::from(b.centroid[1]) - centre[1]) <= radius_px)
}

/// What a query scores when the frame's queries compete (highest wins):
/// its `object_prob`, plus `gate_preference` in the track's gate when
/// cue-supported, plus `support_preference` when cue-supported.
fn query_rank(cfg: &EstimatorConfig, object_prob: f32, in_gate: bool, supported: bool) -> f32 {
    object_prob
        + if in_gate && supported { cfg.gate_preference } else { 0.0 }
        + if supported { cfg.support_preference } else { 0.0 }
}

/// A forecast's displacement from the filtered position: the motion
/// head's displacement `head_m` (from where it placed the target) weighed
/// `w` against the filter's constant-velocity one `cv_m`, at most `max_m`
/// long.
pub(crate) fn blended_displacement(head_m: [f64; 3], cv_m: [f64; 3], w: f64, max_m: f64) -> [f64; 3] {
    let d = Vector3::from([0, 1, 2].map(|a| w * head_m[a] + (1.0 - w) * cv_m[a]));
    let n = d.norm();
    let d = if n > max_m && n.is_finite() { d * (max_m / n) } else { d };
    d.into()
}

mod config;
mod input;
#[cfg(test)]
mod tests;
