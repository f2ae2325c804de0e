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
    /// Beyond the contract: also write the rig file with the camera's
    /// extrinsic rotation corrected by the alignment (its camchain named so
    /// that it resolves from there); refused when the alignment found none.
    #[arg(long)]
    aligned_rig: Option<PathBuf>,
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

/// The camchain `named` by the rig file at `rig_path`, as a rig file at
/// `out` must name it: unchanged beside the original, else absolute.
fn camchain_from(rig_path: &Path, named: &Path, out: &Path) -> anyhow::Result<PathBuf> {
    let dir = |p: &Path| p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
    let original = dir(rig_path).join(named);
    let absolute = std::fs::canonicalize(&original).with_context(|| format!("camchain {}", original.display()))?;
    let same_dir = std::fs::canonicalize(dir(out)).ok() == std::fs::canonicalize(dir(rig_path)).ok();
    Ok(if same_dir && named.is_relative() { named.to_path_buf() } else { absolute })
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
    let r = &s.rejected;
    eprintln!(
        "label: {} camera frames, {} labelled ({} snapped to image motion); not labelled: {} no track, {} too uncertain, {} not visible, {} occluded; {} track(s) over {:.1} s; {:.1} s",
        s.frames,
        s.labelled,
        s.snapped,
        r.no_track,
        r.uncertain,
        r.not_visible,
        r.occluded,
        s.tracks,
        s.track_seconds.max(0.0),
        started.elapsed().as_secs_f64()
    );
    match &s.rotation_correction {
        Some(r) => {
            let w = nalgebra::Vector3::from(r.axis_angle_rad);
            let axis = if w.norm() > 0.0 { w.normalize() } else { w };
            eprintln!(
                "label: camera extrinsic correction {:.3}° (σ {:.3}°) about [{:.3}, {:.3}, {:.3}] (camera frame; camera_from_rig = exp(ω) · rig.yaml's)",
                r.angle_deg, r.sigma_deg, axis.x, axis.y, axis.z
            );
        }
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
        let role = match (c.reference, c.sparse_pairing) {
            (true, true) => ", the reference; tracked through the scans that miss the drone",
            (true, false) => ", the reference",
            (false, true) => "; tracked through the scans that miss the drone",
            (false, false) => "",
        };
        if let (true, Some(sigma_ms)) = (c.estimated, c.handover_sigma_ms) {
            eprintln!(
                "label: clock {} ({}{role}): t_camera = t_sensor {:+.1} ms, σ {sigma_ms:.1} ms, from a handover ({} measurements where its track meets the others', RMS {:.2} m)",
                c.name,
                c.topic,
                c.offset_to_camera_ns as f64 * 1e-6,
                c.inliers,
                c.rms_m
            );
        } else if c.estimated {
            eprintln!(
                "label: clock {} ({}{role}): t_camera = t_sensor {:+.1} ms, drift {:.1} ppm ({} clusters agree, RMS {:.2} m)",
                c.name,
                c.topic,
                c.offset_to_camera_ns as f64 * 1e-6,
                c.drift_ppm,
                c.inliers,
                c.rms_m
            );
        } else {
            eprintln!("label: clock {} ({}{role}): not estimated (too little overlap with the reference tracks)", c.name, c.topic);
        }
    }
    if let Some(path) = &args.aligned_rig {
        let correction = s
            .rotation_correction
            .as_ref()
            .with_context(|| format!("--aligned-rig {}: the alignment found no camera correction", path.display()))?;
        let mut aligned = correction.aligned_rig(&rig);
        aligned.camera.camchain = camchain_from(&args.rig, &rig.camera.camchain, path)?;
        std::fs::write(path, aligned.to_yaml()).with_context(|| format!("writing {}", path.display()))?;
        eprintln!("label: wrote the aligned rig file {}", path.display());
    }
    if let Some(path) = &args.summary {
        std::fs::write(path, serde_json::to_string_pretty(s)?).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
