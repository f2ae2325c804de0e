//! The per-log work of a training run, in two passes over the logs, each on
//! up to `prepare_threads` threads: every log is labelled first, then every
//! log's data set is built. Between the passes the run knows how many
//! labelled frames all logs hold, so it can bound the memory the samples
//! take: when every labelled frame's crops would exceed
//! `TrainOptions::max_sample_bytes`, the data set takes every k-th labelled
//! frame ([`DatasetConfig::frame_stride`]), k the least that fits. A
//! long upload then trains on fewer frames of it instead of running out of
//! memory (a 30-s log's 900 frames take up to ~200 MB of samples at the
//! shipped model's 48-px crops).

use std::io::{Read, Seek};

use uavcast_label::{LabelOutput, label_log};
use uavcast_model::ModelConfig;

use super::{TrainLog, TrainOptions, TrainProgress, seek0};
use crate::dataset::{DatasetConfig, LogDataset, build_log_dataset};
use crate::error::Result;
use crate::logcut::cut_log;
use crate::optics::Optics;

/// The frame stride that keeps `labelled_frames` frames' samples, at most
/// `bytes_per_frame` each, within `budget_bytes`: `requested` when they fit
/// at it, else the least stride that fits.
pub(crate) fn memory_stride(labelled_frames: u64, bytes_per_frame: u64, requested: usize, budget_bytes: u64) -> usize {
    let requested = requested.max(1);
    let total = labelled_frames.saturating_mul(bytes_per_frame);
    let needed = total.div_ceil(budget_bytes.max(1));
    requested.max(usize::try_from(needed).unwrap_or(usize::MAX))
}

/// Labels log `li` (or takes its precomputed labels). With `until_ns` the
/// log is labelled from a copy cut there, so nothing later informs it.
pub(super) fn label_one<R: Read + Seek>(
    li: usize,
    log: &mut TrainLog<R>,
    options: &TrainOptions,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<LabelOutput> {
    seek0(&mut log.reader)?;
    let mut report = |p: uavcast_label::Progress| {
        progress(TrainProgress::Labelling { log: li, stage: format!("{:?}", p.stage), done: p.done, total: p.total })
    };
    // Training needs the rows and summary only, not the diagnostics.
    let out = match options.until_ns {
        Some(t) => {
            let drop: Vec<String> = log.rig.ground_truth_topic.iter().cloned().collect();
            let (bytes, _) = cut_log(&mut log.reader, t, &drop)?;
            // A topic that is empty in the cut copy is empty before T, not in the log.
            label_log(std::io::Cursor::new(&bytes), &log.rig, &log.camera, &options.label, &mut report).map_err(|e| match e {
                uavcast_label::LabelError::Topic { topic, problem } => {
                    uavcast_label::LabelError::Topic { topic, problem: format!("{problem} before until_ns {t}") }
                }
                other => other,
            })?
        }
        None => match options.precomputed_labels.get(li).cloned().flatten() {
            Some(p) => LabelOutput { rows: p.rows, summary: p.summary, diagnostics: None },
            None => label_log(&mut log.reader, &log.rig, &log.camera, &options.label, &mut report)?,
        },
    };
    Ok(LabelOutput { diagnostics: None, ..out })
}

/// Builds log `li`'s data set from its labels, every `frame_stride`-th
/// labelled frame; with `until_ns` from the camera frames stamped before
/// it (the camera stream stops at the first later stamp, as the cut the
/// labeller read ends there; no second copy of the log).
pub(super) fn build_one<R: Read + Seek>(
    li: usize,
    log: &mut TrainLog<R>,
    labels: &LabelOutput,
    frame_stride: usize,
    options: &TrainOptions,
    cfg: &ModelConfig,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<LogDataset> {
    seek0(&mut log.reader)?;
    let dcfg = DatasetConfig {
        seed: options.dataset.seed ^ (li as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
        frame_stride,
        ..options.dataset.clone()
    };
    let topic = log.rig.camera.topic.clone();
    let optics = if options.canonical_camera {
        Optics::new(cfg, crate::optics::centre_rad_per_px(&log.rig_camera()))
    } else {
        Optics::native(cfg.crop_px)
    };
    let mut frames = |n| progress(TrainProgress::Frames { log: li, frames: n });
    build_log_dataset(&mut log.reader, &topic, &labels.rows, cfg, &dcfg, optics, options.until_ns, &mut frames)
}

/// `work(li, log, progress)` for every log on up to `threads` threads
/// ([`super::pool::ordered`]), results in log order. Each log's result is
/// the same whatever the count.
pub(super) fn per_log<R, T, F>(logs: &mut [TrainLog<R>], threads: usize, progress: &mut dyn FnMut(TrainProgress), work: F) -> Vec<Result<T>>
where
    R: Read + Seek + Send,
    T: Send,
    F: Fn(usize, &mut TrainLog<R>, &mut dyn FnMut(TrainProgress)) -> Result<T> + Sync,
{
    let mut workers = vec![(); threads.max(1)];
    super::pool::ordered(&mut workers, logs.iter_mut().collect(), progress, |_, li, log, p| work(li, log, p))
}

#[cfg(test)]
mod tests {
    use super::memory_stride;

    #[test]
    fn the_stride_is_the_least_that_fits_the_budget() {
        // 1000 frames of 1 MB: all fit 2 GB, every 2nd fits 500 MB, every
        // 3rd 400 MB (334 frames).
        assert_eq!(memory_stride(1000, 1_000_000, 1, 2_000_000_000), 1);
        assert_eq!(memory_stride(1000, 1_000_000, 1, 500_000_000), 2);
        assert_eq!(memory_stride(1000, 1_000_000, 1, 400_000_000), 3);
        // A requested stride is kept where it is already coarser.
        assert_eq!(memory_stride(1000, 1_000_000, 4, 400_000_000), 4);
        assert_eq!(memory_stride(0, 1_000_000, 1, 1), 1);
        assert_eq!(memory_stride(u64::MAX, u64::MAX, 1, 0), usize::MAX);
    }
}
