//! `uavcast train` and `uavcast eval` (contract): thin file handling around
//! `uavcast_estimator::{train, evaluate}`.
//!
//! A model directory holds `model.onnx`, `manifest.json` and (beyond the
//! contract, for `--init`) `checkpoint.safetensors`.

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

use anyhow::Context;
use uavcast_estimator::{EvalLog, EvalOptions, TrainLog, TrainOptions, TrainProgress};

use crate::label::load_rig;

/// The shipped default model, relative to the working directory.
const DEFAULT_MODEL_DIR: &str = "models/default";

#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Rig logs to learn from (repeatable).
    #[arg(long = "log", required = true)]
    logs: Vec<PathBuf>,
    /// rig.yaml shared by the logs.
    #[arg(long)]
    rig: PathBuf,
    /// Output model directory.
    #[arg(long)]
    out: PathBuf,
    /// Use only messages stamped before this, ns.
    #[arg(long)]
    until_ns: Option<i64>,
    /// Start from this model directory's checkpoint instead of the shipped default.
    #[arg(long, conflicts_with = "from_scratch")]
    init: Option<PathBuf>,
    /// Start from freshly initialised weights.
    #[arg(long)]
    from_scratch: bool,
}

#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Model directory (model.onnx + manifest.json).
    #[arg(long)]
    model: PathBuf,
    #[arg(long)]
    log: PathBuf,
    #[arg(long)]
    rig: PathBuf,
    /// Output metrics.json.
    #[arg(long)]
    out: PathBuf,
    /// Evaluate frames stamped from this, ns.
    #[arg(long)]
    from_ns: Option<i64>,
    /// Also write every frame's estimate here (estimates.csv).
    #[arg(long)]
    estimates: Option<PathBuf>,
}

fn ort_library() -> PathBuf {
    std::env::var_os("ORT_DYLIB_PATH")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("third_party/ort/libonnxruntime.so.1.31.1"))
}

fn read_checkpoint(dir: &Path) -> anyhow::Result<Vec<u8>> {
    let path = dir.join("checkpoint.safetensors");
    std::fs::read(&path).with_context(|| format!("reading {}", path.display()))
}

pub fn train(args: &TrainArgs) -> anyhow::Result<()> {
    let (rig, camera) = load_rig(&args.rig)?;
    let init_checkpoint = match (&args.init, args.from_scratch) {
        (Some(dir), _) => Some(read_checkpoint(dir)?),
        (None, true) => None,
        (None, false) => match read_checkpoint(Path::new(DEFAULT_MODEL_DIR)) {
            Ok(bytes) => Some(bytes),
            Err(e) => {
                eprintln!("train: no shipped default model to start from ({e:#}); training from scratch");
                None
            }
        },
    };
    let mut logs = Vec::with_capacity(args.logs.len());
    for path in &args.logs {
        let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
        logs.push(TrainLog { name: path.display().to_string(), reader: BufReader::new(file), rig: rig.clone(), camera });
    }
    let options = TrainOptions {
        until_ns: args.until_ns,
        init_checkpoint,
        description: format!("uavcast train --log {:?} --until-ns {:?}", args.logs, args.until_ns),
        ..TrainOptions::default()
    };
    let trained = uavcast_estimator::train(&mut logs, &options, &mut |p| match p {
        TrainProgress::Labelling { log, stage, done, total } if done == total => {
            eprintln!("train: log {log}: labelling {stage} done")
        }
        TrainProgress::Labelling { .. } => {}
        TrainProgress::Frames { log, frames } => eprintln!("train: log {log}: {frames} labelled frames read"),
        TrainProgress::Stage { stage, samples } => eprintln!("train: stage {stage} on {samples} samples"),
    })
    .context("training")?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let write = |name: &str, bytes: &[u8]| {
        let path = args.out.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))
    };
    write("model.onnx", &trained.onnx)?;
    write("manifest.json", trained.manifest.to_json()?.as_bytes())?;
    write("checkpoint.safetensors", &trained.checkpoint)?;
    eprintln!(
        "train: wrote {} ({} stage-2 samples from the detector, {} from labels, {} motion samples)",
        args.out.display(),
        trained.stage2_from_detector,
        trained.stage2_from_labels,
        trained.motion_samples
    );
    Ok(())
}

pub fn eval(args: &EvalArgs) -> anyhow::Result<()> {
    let (rig, camera) = load_rig(&args.rig)?;
    let onnx_path = args.model.join("model.onnx");
    let manifest_path = args.model.join("manifest.json");
    let onnx = std::fs::read(&onnx_path).with_context(|| format!("reading {}", onnx_path.display()))?;
    let manifest =
        std::fs::read_to_string(&manifest_path).with_context(|| format!("reading {}", manifest_path.display()))?;
    let threads = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    let (mut model, _manifest) = uavcast_estimator::load_ort(&ort_library(), &onnx, &manifest, threads)
        .with_context(|| format!("loading {} with ONNX Runtime", args.model.display()))?;
    let file = File::open(&args.log).with_context(|| format!("opening {}", args.log.display()))?;
    let mut logs =
        vec![EvalLog { name: args.log.display().to_string(), reader: BufReader::new(file), rig, camera, tags: Vec::new() }];
    let options = EvalOptions { from_ns: args.from_ns, ..EvalOptions::default() };
    let output = uavcast_estimator::evaluate(&mut model, &mut [], &mut logs, &options, &mut |_| {})
        .with_context(|| format!("evaluating on {}", args.log.display()))?;
    std::fs::write(&args.out, serde_json::to_string_pretty(&output.metrics)?)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(path) = &args.estimates {
        let out = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let rows: Vec<_> = output.estimates.into_iter().flatten().collect();
        uavcast_estimator::write_estimates_csv(&rows, BufWriter::new(out))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    for row in &output.metrics.rows {
        eprintln!("eval: {:<18} frames {:>5}  E0s {:?}  E3s {:?}  E5s {:?}", row.method, row.frames, row.rmse.e0s, row.rmse.e3s, row.rmse.e5s);
    }
    Ok(())
}
