//! `uavcast train` and `uavcast eval` (contract): thin file handling around
//! `uavcast_estimator::{train, evaluate}`.
//!
//! A model directory holds `model.onnx`, `manifest.json` and (beyond the
//! contract, for `--init`) `checkpoint.safetensors`.

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

use anyhow::Context;
use uavcast_estimator::{AcquisitionCue, EstimatorConfig, EvalLog, EvalOptions, TrainLog, TrainOptions, TrainProgress, Variant};

use crate::label::load_rig;

#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Rig logs to learn from (repeatable).
    #[arg(long = "log", required = true)]
    logs: Vec<PathBuf>,
    /// rig.yaml of the logs: once for every log (the contract's form), or
    /// beyond the contract repeated, one per `--log` in order (each rig log
    /// labelled with its own calibration).
    #[arg(long = "rig", required = true)]
    rigs: Vec<PathBuf>,
    /// Output model directory.
    #[arg(long)]
    out: PathBuf,
    /// Use only messages stamped before this, ns.
    #[arg(long)]
    until_ns: Option<i64>,
    /// Start from this model directory's checkpoint instead of the shipped default.
    #[arg(long, conflicts_with = "from_scratch")]
    init: Option<PathBuf>,
    /// The shipped default model that training starts from without --init
    /// or --from-scratch (beyond the contract; as `serve` and `worker`
    /// find it).
    #[arg(long, env = "UAVCAST_MODEL_DIR", default_value = "models/default")]
    default_model_dir: PathBuf,
    /// Start from freshly initialised weights.
    #[arg(long)]
    from_scratch: bool,
    /// Free-form provenance (e.g. how the logs were made) recorded in the
    /// manifest's training description (beyond the contract).
    #[arg(long)]
    note: Option<String>,
    /// Ablation (beyond the contract): the encoder of a fresh model,
    /// `mamba` (default) or `transformer-encoder`; only with --from-scratch.
    #[arg(long, requires = "from_scratch")]
    encoder: Option<String>,
    /// Ablation (beyond the contract): labels by naive projection with the
    /// rig.yaml extrinsic, no cross-modal alignment.
    #[arg(long)]
    no_align: bool,
    /// Ablation (beyond the contract): a model without event cues (its event
    /// branch sees zeros in training and serving); only with --from-scratch.
    #[arg(long, requires = "from_scratch")]
    no_events: bool,
    /// Experiment (beyond the contract, off by default as measured): a fresh
    /// model with a shape head, whose size class the online estimator
    /// gathers along each track for f3's size law; only with --from-scratch.
    #[arg(long, requires = "from_scratch")]
    shape_head: bool,
    /// Beyond the contract: training hyper-parameters to change, as JSON
    /// merged onto the defaults (`TrainConfig`), e.g.
    /// '{"detector":{"steps":0}}' keeps an --init model's detector and
    /// retrains the later stages, '{"stage3_range_loss":"metres"}'.
    #[arg(long)]
    train_config: Option<String>,
    /// Beyond the contract: every K-th log with labels is kept out of
    /// training and only calibrates the forecast σ (0: calibrate on the
    /// training logs themselves; default 8).
    #[arg(long, value_name = "K")]
    calibration_holdout_every: Option<usize>,
    /// Ablation (beyond the contract): learn every log at its own camera's
    /// pixels, not in the canonical camera of the init model (or of the
    /// logs' median camera) that serving scales to.
    #[arg(long)]
    native_pixels: bool,
    /// Beyond the contract: the most memory the training samples may take,
    /// GiB (default 8); beyond it the data set takes every k-th labelled
    /// frame, and the manifest says so.
    #[arg(long, value_name = "GIB")]
    max_sample_gib: Option<f64>,
}

/// `patch` merged into `base`, object by object.
fn merge_json(base: &mut serde_json::Value, patch: serde_json::Value) {
    match (base, patch) {
        (serde_json::Value::Object(b), serde_json::Value::Object(p)) => {
            for (k, v) in p {
                merge_json(b.entry(k).or_insert(serde_json::Value::Null), v);
            }
        }
        (b, p) => *b = p,
    }
}

/// The default `TrainConfig` with `--train-config` merged in.
fn train_config(patch: Option<&str>) -> anyhow::Result<uavcast_estimator::TrainConfig> {
    let mut value = serde_json::to_value(uavcast_estimator::TrainConfig::default())?;
    if let Some(text) = patch {
        let patch: serde_json::Value = serde_json::from_str(text).context("--train-config: not JSON")?;
        if !patch.is_object() {
            anyhow::bail!("--train-config: expected a JSON object of TrainConfig fields, got {patch}");
        }
        merge_json(&mut value, patch);
    }
    let config: uavcast_estimator::TrainConfig =
        serde_json::from_value(value).context("--train-config: not a valid TrainConfig")?;
    config.validate().map_err(|e| anyhow::anyhow!("--train-config: {e}"))?;
    Ok(config)
}

#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Model directory (model.onnx + manifest.json).
    #[arg(long)]
    model: PathBuf,
    /// Log to evaluate on; beyond the contract it may be repeated (the logs
    /// are scored together, and per tag when `--tags` is given).
    #[arg(long = "log", required = true)]
    logs: Vec<PathBuf>,
    /// rig.yaml of the log; repeated, one per `--log` in order (one rig.yaml
    /// for every log when given once).
    #[arg(long = "rig", required = true)]
    rigs: Vec<PathBuf>,
    /// Output metrics.json.
    #[arg(long)]
    out: PathBuf,
    /// Evaluate frames stamped from this, ns.
    #[arg(long)]
    from_ns: Option<i64>,
    /// Also write every frame's estimate here (estimates.csv; the first log's
    /// frames when several are given).
    #[arg(long)]
    estimates: Option<PathBuf>,
    /// Beyond the contract: write every log's estimates into this directory,
    /// as `<index>-<log file's parent directory name>.csv` (index from 0, in
    /// `--log` order).
    #[arg(long)]
    estimates_dir: Option<PathBuf>,
    /// Beyond the contract: comma-separated split tags of each log (e.g.
    /// `day,phantom4`), one `--tags` per `--log` in order; adds per-tag rows.
    #[arg(long = "tags")]
    tags: Vec<String>,
    /// Beyond the contract: an ablation row `NAME=MODEL_DIR` (another
    /// trained model run through the same estimator), repeatable; two names
    /// with no `=DIR` run the primary model with another acquisition:
    /// `event-acquisition` (cue windows on event blobs instead of
    /// foreground blobs) and `sweep-acquisition` (no cue windows: a
    /// whole-frame tile sweep while no track is held);
    /// `estimator:{"object_threshold":0.4,…}` runs it with those
    /// `EstimatorConfig` fields changed.
    #[arg(long = "variant")]
    variants: Vec<String>,
    /// Beyond the contract: the `uavcast` row's (and the estimates') online
    /// estimator with these `EstimatorConfig` fields changed, as a JSON
    /// object (e.g. `{"still_acquisition_s":0}`).
    #[arg(long)]
    estimator: Option<String>,
}

fn ort_library() -> PathBuf {
    std::env::var_os("ORT_DYLIB_PATH")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("third_party/ort/libonnxruntime.so.1.31.1"))
}

/// One rig (and its camera) per log: `--rig` given once serves every log,
/// else the k-th `--rig` is the k-th `--log`'s; each file is read once.
fn rigs_per_log(rigs: &[PathBuf], logs: usize) -> anyhow::Result<Vec<(uavcast_geometry::Rig, uavcast_geometry::MeiCamera)>> {
    if rigs.len() != 1 && rigs.len() != logs {
        anyhow::bail!("give one --rig for all logs or one per --log ({logs} logs, {} rigs)", rigs.len());
    }
    let loaded = rigs.iter().map(|path| load_rig(path)).collect::<anyhow::Result<Vec<_>>>()?;
    Ok((0..logs).map(|i| loaded[i.min(loaded.len() - 1)].clone()).collect())
}

fn read_checkpoint(dir: &Path) -> anyhow::Result<Vec<u8>> {
    let path = dir.join("checkpoint.safetensors");
    std::fs::read(&path).with_context(|| format!("reading {}", path.display()))
}

pub fn train(args: &TrainArgs) -> anyhow::Result<()> {
    crate::training_env::exec_with_training_env("train");
    let rigs = rigs_per_log(&args.rigs, args.logs.len())?;
    let mut options_init_from_default = false;
    let init_checkpoint = match (&args.init, args.from_scratch) {
        (Some(dir), _) => Some(read_checkpoint(dir)?),
        (None, true) => None,
        (None, false) => match read_checkpoint(&args.default_model_dir) {
            Ok(bytes) => {
                eprintln!(
                    "train: starting from {}/checkpoint.safetensors (its architecture; --from-scratch for a fresh default model)",
                    args.default_model_dir.display()
                );
                options_init_from_default = true;
                Some(bytes)
            }
            Err(e) => {
                eprintln!("train: no shipped default model to start from ({e:#}); training from scratch");
                None
            }
        },
    };
    let mut logs = Vec::with_capacity(args.logs.len());
    for (path, (rig, camera)) in args.logs.iter().zip(rigs) {
        let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
        logs.push(TrainLog { name: path.display().to_string(), reader: BufReader::new(file), rig, camera });
    }
    let mut model = uavcast_estimator::ModelConfig::default();
    match args.encoder.as_deref() {
        None | Some("mamba") => {}
        Some("transformer-encoder") => model.encoder = uavcast_estimator::EncoderKind::TransformerEncoder,
        Some(other) => anyhow::bail!("--encoder {other:?}: expected mamba or transformer-encoder"),
    }
    model.use_events = !args.no_events;
    if args.shape_head {
        model.shape_head = Some(uavcast_estimator::ShapeHeadConfig::standard());
    }
    let label = uavcast_label::LabelConfig { align: !args.no_align, ..uavcast_label::LabelConfig::default() };
    let train = train_config(args.train_config.as_deref())?;
    let options = TrainOptions {
        train,
        until_ns: args.until_ns,
        model,
        label,
        init_checkpoint,
        description: format!(
            "uavcast train --log {:?} --rig {} --until-ns {:?} --{}{}",
            args.logs,
            match args.rigs.as_slice() {
                [one] => one.display().to_string(),
                many => format!("{many:?} (one per --log)"),
            },
            args.until_ns,
            match (&args.init, args.from_scratch) {
                (Some(d), _) => format!("init {}", d.display()),
                (None, true) => "from-scratch".to_string(),
                (None, false) => format!("init {} (default)", args.default_model_dir.display()),
            },
            args.note.as_ref().map(|n| format!("; note: {n}")).unwrap_or_default()
        ) + &format!(
            "; encoder {}; label alignment {}; event cues {}{}{}",
            args.encoder.as_deref().unwrap_or("mamba"),
            if args.no_align { "off (--no-align)" } else { "on" },
            if args.no_events { "off (--no-events)" } else { "on" },
            if args.shape_head { "; shape head on (--shape-head)" } else { "" },
            args.train_config.as_ref().map(|t| format!("; --train-config {t}")).unwrap_or_default()
        ) + if args.native_pixels { "; each log at its own pixels (--native-pixels)" } else { "" },
        calibration_holdout_every: args.calibration_holdout_every.unwrap_or(TrainOptions::default().calibration_holdout_every),
        canonical_camera: !args.native_pixels,
        max_sample_bytes: match args.max_sample_gib {
            None => TrainOptions::default().max_sample_bytes,
            Some(g) if g.is_finite() && g > 0.0 => (g * f64::from(1u32 << 30)) as u64,
            Some(g) => anyhow::bail!("--max-sample-gib {g}: expected a positive number of GiB"),
        },
        ..TrainOptions::default()
    };
    let trained = uavcast_estimator::train(&mut logs, &options, &mut |p| match p {
        TrainProgress::Labelling { log, stage, done, total } if done == total => {
            eprintln!("train: log {log}: labelling {stage} done")
        }
        TrainProgress::Labelling { .. } => {}
        TrainProgress::Frames { log, frames } if frames % 300 == 0 => eprintln!("train: log {log}: {frames} camera frames read"),
        TrainProgress::Frames { .. } => {}
        TrainProgress::Stage { stage, samples } => eprintln!("train: stage {stage} on {samples} samples"),
        TrainProgress::Calibrating { log, frames } => eprintln!("train: σ calibration: log {log}: {frames} frames estimated"),
    })
    .with_context(|| match (&args.init, args.from_scratch) {
        (None, false) if options_init_from_default => format!(
            "training (starting from {}/checkpoint.safetensors; pass --from-scratch to train a fresh model)",
            args.default_model_dir.display()
        ),
        _ => "training".to_string(),
    })?;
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

fn load_model_dir(dir: &Path, threads: usize) -> anyhow::Result<uavcast_estimator::OrtModel> {
    let onnx_path = dir.join("model.onnx");
    let manifest_path = dir.join("manifest.json");
    let onnx = std::fs::read(&onnx_path).with_context(|| format!("reading {}", onnx_path.display()))?;
    let manifest =
        std::fs::read_to_string(&manifest_path).with_context(|| format!("reading {}", manifest_path.display()))?;
    let (model, _manifest) = uavcast_estimator::load_ort(&ort_library(), &onnx, &manifest, threads)
        .with_context(|| format!("loading {} with ONNX Runtime", dir.display()))?;
    Ok(model)
}

/// The default `EstimatorConfig` with the fields of the JSON object `json`
/// replaced, and a row name that lists them (`estimator-k=v,…`).
fn estimator_config(json: &str) -> anyhow::Result<(EstimatorConfig, String)> {
    let mut base = serde_json::to_value(EstimatorConfig::default())?;
    let over: serde_json::Value = serde_json::from_str(json).context("expected a JSON object of EstimatorConfig fields")?;
    let (Some(b), Some(o)) = (base.as_object_mut(), over.as_object()) else {
        anyhow::bail!("expected a JSON object of EstimatorConfig fields");
    };
    for (k, v) in o {
        if !b.contains_key(k) {
            anyhow::bail!("unknown estimator setting `{k}`");
        }
        b.insert(k.clone(), v.clone());
    }
    let name = format!("estimator-{}", o.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(","));
    Ok((serde_json::from_value(base)?, name))
}

pub fn eval(args: &EvalArgs) -> anyhow::Result<()> {
    let rigs = rigs_per_log(&args.rigs, args.logs.len())?;
    if !args.tags.is_empty() && args.tags.len() != args.logs.len() {
        anyhow::bail!("give one --tags per --log ({} logs, {} --tags)", args.logs.len(), args.tags.len());
    }
    let threads = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    let mut model = load_model_dir(&args.model, threads)?;
    let mut ablation_models = Vec::new();
    let mut variant_specs = Vec::new();
    let mut config_variants = Vec::new();
    for spec in &args.variants {
        if let Some(json) = spec.strip_prefix("estimator:") {
            // The primary model with estimator settings changed.
            let (config, name) = estimator_config(json).with_context(|| format!("--variant {spec:?}"))?;
            config_variants.push((name, config));
            continue;
        }
        match spec.split_once('=') {
            Some((name, dir)) if !name.is_empty() && !dir.is_empty() => {
                ablation_models.push(load_model_dir(Path::new(dir), threads)?);
                variant_specs.push((name.to_string(), true));
            }
            None if spec == "event-acquisition" || spec == "sweep-acquisition" => variant_specs.push((spec.clone(), false)),
            _ => anyhow::bail!("--variant {spec:?}: expected NAME=MODEL_DIR, event-acquisition or sweep-acquisition"),
        }
    }
    let mut ablation_iter = ablation_models.iter_mut();
    let mut variants = Vec::new();
    for (name, with_model) in variant_specs {
        let (model, config) = if with_model {
            let m = ablation_iter.next().context("variant model")?;
            (Some(m as &mut dyn uavcast_estimator::CropModel), EstimatorConfig::default())
        } else if name == "event-acquisition" {
            (None, EstimatorConfig { acquisition_cue: Some(AcquisitionCue::Events), ..EstimatorConfig::default() })
        } else {
            (None, EstimatorConfig { acquisition_cue: None, sweep_windows: 2, ..EstimatorConfig::default() })
        };
        variants.push(Variant { method: name, model, config });
    }
    for (name, config) in config_variants {
        variants.push(Variant { method: name, model: None, config });
    }
    let mut logs = Vec::with_capacity(args.logs.len());
    for (i, (path, (rig, camera))) in args.logs.iter().zip(rigs).enumerate() {
        let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
        let tags = args.tags.get(i).map(|t| t.split(',').filter(|s| !s.is_empty()).map(String::from).collect()).unwrap_or_default();
        logs.push(EvalLog { name: path.display().to_string(), reader: BufReader::new(file), rig, camera, tags });
    }
    let mut options = EvalOptions { from_ns: args.from_ns, ..EvalOptions::default() };
    if let Some(json) = &args.estimator {
        options.estimator = estimator_config(json).with_context(|| format!("--estimator {json:?}"))?.0;
    }
    let output = uavcast_estimator::evaluate(&mut model, &mut variants, &mut logs, &options, &mut |_| {})
        .with_context(|| format!("evaluating on {:?}", args.logs))?;
    std::fs::write(&args.out, serde_json::to_string_pretty(&output.metrics)?)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(dir) = &args.estimates_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        for (i, (rows, log)) in output.estimates.iter().zip(&args.logs).enumerate() {
            let stem = log.parent().and_then(|p| p.file_name()).map_or_else(|| "log".to_owned(), |n| n.to_string_lossy().into_owned());
            let path = dir.join(format!("{i}-{stem}.csv"));
            let out = File::create(&path).with_context(|| format!("creating {}", path.display()))?;
            uavcast_estimator::write_estimates_csv(rows, BufWriter::new(out)).with_context(|| format!("writing {}", path.display()))?;
        }
    }
    if let Some(path) = &args.estimates {
        let out = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let rows: Vec<_> = output.estimates.into_iter().next().unwrap_or_default();
        uavcast_estimator::write_estimates_csv(&rows, BufWriter::new(out))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    eprintln!("eval: {:.2} model windows per frame, {} undecodable frames skipped", output.mean_windows, output.skipped_frames);
    for row in &output.metrics.rows {
        eprintln!(
            "eval: {:<18} {:<10} frames {:>5}  det {:?}  E0s {:?}  E3s {:?}  E5s {:?}  1σ {:?}",
            row.method,
            row.split.as_deref().unwrap_or("all"),
            row.frames,
            row.detection_rate,
            row.rmse.e0s,
            row.rmse.e3s,
            row.rmse.e5s,
            row.within_1_sigma
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn train_config_merges_fields_onto_the_defaults() {
        let d = uavcast_estimator::TrainConfig::default();
        let c = train_config(Some(r#"{"detector":{"steps":0},"stage3_range_loss":"metres"}"#)).unwrap();
        assert_eq!(c.detector.steps, 0);
        assert_eq!(c.detector.batch_size, d.detector.batch_size);
        assert_eq!(c.stage3_range_loss, uavcast_estimator::RangeLoss::Metres);
        assert_eq!(c.stage2, d.stage2);
        assert_eq!(train_config(None).unwrap(), d);
        for (bad, says) in [("{", "not JSON"), ("[1]", "JSON object"), (r#"{"detectr":{}}"#, "valid TrainConfig"), (r#"{"stage2":{"batch_size":0}}"#, "batch_size")] {
            let e = format!("{:#}", train_config(Some(bad)).unwrap_err());
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn estimator_config_changes_only_the_named_fields() {
        let (c, name) = estimator_config(r#"{"still_acquisition_s":0,"object_threshold":0.4}"#).unwrap();
        let d = EstimatorConfig::default();
        assert_eq!(c.still_acquisition_s, 0.0);
        assert!((c.object_threshold - 0.4).abs() < 1e-6);
        assert_eq!((c.max_cue_windows, c.still_windows), (d.max_cue_windows, d.still_windows));
        assert!(name.contains("still_acquisition_s=0") && name.contains("object_threshold=0.4"), "{name}");
        for (bad, says) in [("{", "JSON object"), ("[1]", "JSON object"), (r#"{"still_acquisiton_s":1}"#, "unknown estimator setting `still_acquisiton_s`")] {
            let e = format!("{:#}", estimator_config(bad).unwrap_err());
            assert!(e.contains(says), "{bad}: {e}");
        }
    }
}
