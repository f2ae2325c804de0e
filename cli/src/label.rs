//! `uavcast label --log LOG --rig RIG --out labels.csv [--no-align] [--no-tknn]`:
//! label-free pseudo-labels, one CSV row per labelled camera frame; progress
//! on stderr and a summary (frames, labelled, rejected, extrinsic correction,
//! clock offsets) at the end. The rig's ground-truth topic is never read.

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use uavcast_geometry::{MeiCamera, Rig, camchain};
use uavcast_label::{LabelConfig, Stage};

use crate::progress::Progress;

#[derive(clap::Args, Debug)]
pub struct LabelArgs {
    /// The rig log (MCAP, ros1 or cdr).
    #[arg(long)]
    log: PathBuf,
    /// rig.yaml (its camchain path is relative to it).
    #[arg(long)]
    rig: PathBuf,
    /// Output labels.csv.
    #[arg(long)]
    out: PathBuf,
    /// Ablation: naive projection with the rig.yaml extrinsic, no alignment.
    #[arg(long)]
    no_align: bool,
    /// Ablation: plain clustering and linking without the temporal-gradient filter.
    #[arg(long)]
    no_tknn: bool,
    /// Also write the run summary as JSON here.
    #[arg(long)]
    summary: Option<PathBuf>,
}

/// Reads rig.yaml and the camchain it names.
pub fn load_rig(rig_path: &Path) -> anyhow::Result<(Rig, MeiCamera)> {
    let text = std::fs::read_to_string(rig_path).with_context(|| format!("reading {}", rig_path.display()))?;
    let rig = Rig::from_yaml(&text).with_context(|| format!("rig {}", rig_path.display()))?;
    let camchain_path = rig_path.parent().unwrap_or(Path::new(".")).join(&rig.camera.camchain);
    let text = std::fs::read_to_string(&camchain_path)
        .with_context(|| format!("reading camchain {} (named by rig.yaml)", camchain_path.display()))?;
    let camera = camchain::parse(&text).with_context(|| format!("camchain {}", camchain_path.display()))?.camera;
    Ok((rig, camera))
}

fn stage_name(stage: Stage) -> &'static str {
    match stage {
        Stage::ReadingRangeSensors => "reading range sensors",
        Stage::Tracking => "tracking",
        Stage::ReadingCamera => "reading camera",
        Stage::Aligning => "aligning",
        Stage::Labelling => "labelling",
    }
}

fn stage_span(stage: Stage) -> (f64, f64) {
    match stage {
        Stage::ReadingRangeSensors => (0.0, 0.35),
        Stage::Tracking => (0.35, 0.45),
        Stage::ReadingCamera => (0.45, 0.85),
        Stage::Aligning => (0.85, 0.95),
        Stage::Labelling => (0.95, 1.0),
    }
}

pub fn run(args: &LabelArgs) -> anyhow::Result<()> {
    let (rig, camera) = load_rig(&args.rig)?;
    let config = LabelConfig { temporal_knn: !args.no_tknn, align: !args.no_align, ..LabelConfig::default() };
    let log = BufReader::new(File::open(&args.log).with_context(|| format!("opening {}", args.log.display()))?);
    let started = Instant::now();
    let mut bar = Progress::new("label");
    let output = uavcast_label::label_log(log, &rig, &camera, &config, &mut |p| {
        let (a, b) = stage_span(p.stage);
        let within = if p.total > 0 { p.done as f64 / p.total as f64 } else { 0.0 };
        bar.update(a + (b - a) * within, stage_name(p.stage));
    })
    .with_context(|| format!("labelling {}", args.log.display()))?;
    bar.finish();
    let out = File::create(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    uavcast_label::write_labels_csv(&output.rows, BufWriter::new(out))
        .with_context(|| format!("writing {}", args.out.display()))?;
    let s = &output.summary;
    eprintln!(
        "label: {} camera frames, {} labelled ({} snapped to image motion), rejected {:?}; {} tracks; {:.1} s",
        s.frames,
        s.labelled,
        s.snapped,
        s.rejected,
        s.tracks,
        started.elapsed().as_secs_f64()
    );
    match &s.rotation_correction {
        Some(r) => eprintln!("label: camera extrinsic correction {r:?}"),
        None => eprintln!("label: no extrinsic correction (alignment {})", if config.align { "failed" } else { "off" }),
    }
    if s.camera_clock_determined {
        eprintln!(
            "label: camera→reference clock offset {:.1} ms (σ {:.1} ms)",
            s.camera_to_reference_ns as f64 * 1e-6,
            s.camera_offset_sigma_ns * 1e-6
        );
    } else if config.align {
        eprintln!(
            "label: camera→reference clock offset unknown: the images do not determine it (σ {:.1} ms; labels of a moving drone carry that uncertainty)",
            s.camera_offset_sigma_ns * 1e-6
        );
    }
    for c in &s.sensor_clocks {
        eprintln!("label: clock {c:?}");
    }
    if let Some(path) = &args.summary {
        std::fs::write(path, serde_json::to_string_pretty(s)?).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
