//! `evaluate`: video-only estimates on every camera frame of one or more
//! logs, scored against the log's ground-truth topic — the only place in
//! the crate that reads ground truth.
//!
//! Rows (`uavcast-eval`'s `MethodRow`, contract `metrics.json`):
//! `uavcast`; `cv-extrapolation`, `ca-extrapolation` and `kalman-cv` from
//! the same current estimates (only the forecasting differs); one row per
//! [`Variant`] (ablation models or estimator settings, e.g. no event
//! windows); each again per split tag when logs carry tags (day/night,
//! drone type). Eligible frames: ground truth exists, the drone projects
//! into the image through rig.yaml's extrinsic and lies within
//! `max_range_m` of the camera (occlusion is not known and not excluded).
//! Logs are scored together by placing them on disjoint time axes.

use std::io::{Read, Seek, SeekFrom};

use nalgebra::Vector3;
use uavcast_eval::baselines::{BaselineConfig, extrapolation, kalman_cv};
use uavcast_eval::{FrameEstimate, HORIZONS_S, MethodRow, MetricsFile, TruthTrack, score};
use uavcast_geometry::{MeiCamera, Rig, RigCamera};
use uavcast_log::{DEFAULT_REORDER_DEPTH, LogReader, RosMessage};

use crate::backend::CropModel;
use crate::error::{EstimatorError, Result};
use crate::frame::CameraStream;
use crate::online::{Estimate, EstimatorConfig, StreamState};

/// One log to evaluate on.
pub struct EvalLog<R> {
    /// Shown in messages.
    pub name: String,
    pub reader: R,
    pub rig: Rig,
    pub camera: MeiCamera,
    /// Split tags (e.g. `day`, `mavic2`); rows per tag are added when given.
    pub tags: Vec<String>,
}

/// A further method scored beside `uavcast`: another model (`Some`) or the
/// primary model (`None`), with its own estimator settings.
pub struct Variant<'a> {
    pub method: String,
    pub model: Option<&'a mut dyn CropModel>,
    pub config: EstimatorConfig,
}

/// Settings of an evaluation.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Only frames stamped at or after this (camera clock), ns.
    pub from_ns: Option<i64>,
    /// Frames count where the drone is within this range of the camera, m.
    pub max_range_m: f64,
    /// The primary method's estimator.
    pub estimator: EstimatorConfig,
    pub baselines: BaselineConfig,
    /// Ground truth is interpolated only across gaps up to this, s.
    pub truth_max_gap_s: f64,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            from_ns: None,
            max_range_m: 50.0,
            estimator: EstimatorConfig::default(),
            baselines: BaselineConfig::default(),
            truth_max_gap_s: 0.25,
        }
    }
}

/// Progress: frames done in log `log`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EvalProgress {
    pub log: usize,
    pub frames: usize,
}

/// What an evaluation returns.
#[derive(Clone, Debug)]
pub struct EvalOutput {
    pub metrics: MetricsFile,
    /// The primary method's estimate of every evaluated frame, per log.
    pub estimates: Vec<Vec<Estimate>>,
    /// Frames that could not be decoded (skipped).
    pub skipped_frames: usize,
    /// Mean model windows per frame of the primary method.
    pub mean_windows: f64,
}

/// The ground-truth track of the rig's `ground_truth.topic`.
pub fn read_truth<R: Read>(reader: R, rig: &Rig, max_gap_s: f64) -> Result<TruthTrack> {
    let topic = rig.ground_truth_topic.clone().ok_or_else(|| EstimatorError::Truth("rig.yaml names no ground_truth topic".into()))?;
    let mut samples = Vec::new();
    for m in LogReader::new(reader).with_topics([topic.clone()]).stamp_ordered(DEFAULT_REORDER_DEPTH) {
        let m = match m {
            Ok(m) => m,
            Err(e) if !e.is_fatal() => continue,
            Err(e) => return Err(e.into()),
        };
        let p = if let RosMessage::PointStamped(p) = &m.message {
            p.point.coords
        } else if let RosMessage::PoseStamped(p) = &m.message {
            p.pose.position.coords
        } else {
            continue;
        };
        if p.iter().all(|v| v.is_finite()) {
            samples.push((m.message.stamp_ns(), p));
        }
    }
    samples.dedup_by_key(|s| s.0);
    TruthTrack::from_unsorted(samples, (max_gap_s * 1e9) as i64)
        .map_err(|e| EstimatorError::Truth(format!("topic `{topic}`: {e}")))
}

/// An estimate as the scorer sees it.
pub fn to_frame_estimate(e: &Estimate) -> FrameEstimate {
    let mut fe = FrameEstimate::not_detected(e.timestamp_ns);
    if let (true, Some(p)) = (e.detected, e.position_m) {
        fe.position_m = Some(Vector3::from(p));
        for (k, h) in HORIZONS_S.iter().enumerate() {
            fe.forecasts[k] = e
                .forecasts
                .iter()
                .find(|f| (f.horizon_s - h).abs() < 1e-6)
                .map(|f| (Vector3::from(f.position_m), f.sigma_m));
        }
    }
    fe
}

struct LogScores {
    tags: Vec<String>,
    truth: Vec<(i64, Vector3<f64>)>,
    eligible: Vec<i64>,
    /// Per method (primary, baselines, variants): frame estimates.
    methods: Vec<Vec<FrameEstimate>>,
}

/// Runs the primary model and every variant over each log's camera frames
/// (from `options.from_ns`) and scores them. `progress` is called per frame.
pub fn evaluate<R: Read + Seek>(
    primary: &mut dyn CropModel,
    variants: &mut [Variant<'_>],
    logs: &mut [EvalLog<R>],
    options: &EvalOptions,
    progress: &mut dyn FnMut(EvalProgress),
) -> Result<EvalOutput> {
    if logs.is_empty() {
        return Err(EstimatorError::NotEnoughData("no log to evaluate".into()));
    }
    let mut per_log = Vec::new();
    let mut estimates_out = Vec::new();
    let (mut skipped, mut windows, mut frames_total) = (0usize, 0usize, 0usize);
    for (li, log) in logs.iter_mut().enumerate() {
        log.reader.seek(SeekFrom::Start(0)).map_err(|e| EstimatorError::Io { what: "log (seek)", source: e })?;
        let truth = read_truth(&mut log.reader, &log.rig, options.truth_max_gap_s)?;
        log.reader.seek(SeekFrom::Start(0)).map_err(|e| EstimatorError::Io { what: "log (seek)", source: e })?;
        let camera = RigCamera::on_rig(log.camera, &log.rig);
        let mut primary_state = StreamState::new(options.estimator.clone(), camera.clone())?;
        let mut states: Vec<StreamState> =
            variants.iter().map(|v| StreamState::new(v.config.clone(), camera.clone())).collect::<Result<_>>()?;
        let mut ours: Vec<Estimate> = Vec::new();
        let mut theirs: Vec<Vec<FrameEstimate>> = vec![Vec::new(); variants.len()];
        let camera_from_rig = log.rig.camera.rig_from_camera.inverse();
        let mut eligible = Vec::new();
        for frame in CameraStream::new(&mut log.reader, &log.rig.camera.topic, options.from_ns, None) {
            let frame = match frame {
                Ok(f) => f,
                Err(EstimatorError::Image { .. }) => {
                    skipped += 1;
                    continue;
                }
                Err(e) => return Err(e),
            };
            let view = frame.as_ref()?;
            let e = primary_state.step(&mut *primary, view, None)?;
            windows += e.windows;
            frames_total += 1;
            ours.push(e);
            for ((v, state), out) in variants.iter_mut().zip(&mut states).zip(&mut theirs) {
                let e = match v.model.as_deref_mut() {
                    Some(m) => state.step(m, view, None)?,
                    None => state.step(&mut *primary, view, None)?,
                };
                out.push(to_frame_estimate(&e));
            }
            if let Some(p) = truth.position_at(frame.timestamp_ns) {
                let pc = camera_from_rig * nalgebra::Point3::from(p);
                if pc.coords.norm() <= options.max_range_m && log.camera.project(&pc.coords).is_some() {
                    eligible.push(frame.timestamp_ns);
                }
            }
            progress(EvalProgress { log: li, frames: ours.len() });
        }
        if ours.is_empty() {
            return Err(EstimatorError::NotEnoughData(format!("{}: no camera frames on `{}` in range", log.name, log.rig.camera.topic)));
        }
        let fe: Vec<FrameEstimate> = ours.iter().map(to_frame_estimate).collect();
        let mut methods = vec![
            extrapolation(&fe, 1, &options.baselines),
            extrapolation(&fe, 2, &options.baselines),
            kalman_cv(&fe, &options.baselines),
        ];
        methods.insert(0, fe);
        methods.extend(theirs);
        let samples = truth_samples(&truth, &ours);
        per_log.push(LogScores { tags: log.tags.clone(), truth: samples, eligible, methods });
        estimates_out.push(ours);
    }
    let mut names: Vec<String> = ["uavcast", "cv-extrapolation", "ca-extrapolation", "kalman-cv"].map(String::from).to_vec();
    names.extend(variants.iter().map(|v| v.method.clone()));
    let mut tags: Vec<String> = per_log.iter().flat_map(|l| l.tags.clone()).collect();
    tags.sort();
    tags.dedup();
    let mut rows = score_split(&per_log, &names, None, options)?;
    for tag in &tags {
        let subset: Vec<&LogScores> = per_log.iter().filter(|l| l.tags.contains(tag)).collect();
        if subset.len() < per_log.len() {
            rows.extend(score_split_refs(&subset, &names, Some(tag), options)?);
        }
    }
    Ok(EvalOutput {
        metrics: MetricsFile { rows },
        estimates: estimates_out,
        skipped_frames: skipped,
        mean_windows: windows as f64 / frames_total.max(1) as f64,
    })
}

/// Ground truth resampled where the scorer needs it: at every frame and
/// every forecast time (keeps memory bounded and lets logs be re-timed).
fn truth_samples(truth: &TruthTrack, frames: &[Estimate]) -> Vec<(i64, Vector3<f64>)> {
    let step_ns = 10_000_000i64;
    let (start, end) = (truth.start_ns(), truth.end_ns());
    let last = frames.last().map_or(start, |e| e.timestamp_ns + 6_000_000_000).min(end);
    let first = frames.first().map_or(start, |e| e.timestamp_ns).max(start);
    (0..=((last - first) / step_ns).max(0))
        .filter_map(|k| {
            let t = first + k * step_ns;
            truth.position_at(t).map(|p| (t, p))
        })
        .collect()
}

fn score_split(logs: &[LogScores], names: &[String], split: Option<&String>, o: &EvalOptions) -> Result<Vec<MethodRow>> {
    score_split_refs(&logs.iter().collect::<Vec<_>>(), names, split, o)
}

fn score_split_refs(logs: &[&LogScores], names: &[String], split: Option<&String>, o: &EvalOptions) -> Result<Vec<MethodRow>> {
    // Each log on its own time axis: shifted past the previous one by an hour.
    let gap_ns = 3_600_000_000_000i64;
    let mut shift = Vec::new();
    let mut next_start: Option<i64> = None;
    for l in logs {
        let (s, e) = (l.truth.first().map_or(0, |x| x.0), l.truth.last().map_or(0, |x| x.0));
        let d = next_start.map_or(0, |n| n - s);
        shift.push(d);
        next_start = Some(e + d + gap_ns);
    }
    let truth: Vec<(i64, Vector3<f64>)> =
        logs.iter().zip(&shift).flat_map(|(l, d)| l.truth.iter().map(move |(t, p)| (t + d, *p))).collect();
    let track = TruthTrack::new(truth, (o.truth_max_gap_s * 1e9) as i64)
        .map_err(|e| EstimatorError::Truth(e.to_string()))?;
    let mut eligible: Vec<i64> = logs.iter().zip(&shift).flat_map(|(l, d)| l.eligible.iter().map(move |t| t + d)).collect();
    eligible.sort_unstable();
    let is_eligible = |t: i64, _: &Vector3<f64>| eligible.binary_search(&t).is_ok();
    let mut rows = Vec::new();
    for (m, name) in names.iter().enumerate() {
        let est: Vec<FrameEstimate> = logs
            .iter()
            .zip(&shift)
            .flat_map(|(l, d)| {
                l.methods[m].iter().map(move |e| FrameEstimate { timestamp_ns: e.timestamp_ns + d, ..e.clone() })
            })
            .collect();
        let mut row = score(name, &est, &track, &is_eligible);
        row.split = split.cloned();
        rows.push(row);
    }
    Ok(rows)
}
