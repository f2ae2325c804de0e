//! # uavcast
//!
//! The one command line of uavcast (see `shared/contract.md`): `sim`,
//! `label`, `train`, `eval`, `project`, `serve`, `worker`. This crate is the
//! only place that reads files, environment variables and arguments; every
//! subcommand hands bytes and parsed values to the pipeline crates.

mod jobs;
mod label;
mod progress;
mod project;
mod serve;
mod sim;
mod train;
mod training_env;
mod worker;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Forecasts where a drone will be, in 3-D, 1–5 s ahead, from a fisheye video
/// stream; teaches itself from raw rig logs without manual labels.
#[derive(Parser, Debug)]
#[command(name = "uavcast", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Project camera-frame points through a Kalibr camchain (stdin JSON → stdout JSON).
    Project(project::ProjectArgs),
    /// Write a simulated rig log (MCAP) with rig.yaml, camchain.yaml and ground truth.
    Sim(sim::SimArgs),
    /// Label-free pseudo-labels from a rig log (labels.csv).
    Label(label::LabelArgs),
    /// Train the forecaster on label-free pseudo-labels of rig logs.
    Train(train::TrainArgs),
    /// Video-only estimates and forecasts on a log, scored against ground truth (metrics.json).
    Eval(train::EvalArgs),
    /// Run the REST and gRPC service.
    Serve(serve::ServeArgs),
    /// Manage API keys.
    #[command(subcommand)]
    Keys(serve::KeysCommand),
    /// Run the background job worker (label, train, evaluate, pipeline, sweep jobs).
    Worker(worker::WorkerArgs),
    /// Submit, list, follow and cancel jobs; read and compare runs.
    #[command(subcommand)]
    Jobs(jobs::JobsCommand),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Project(args) => project::run(&args),
        Command::Sim(args) => sim::run(&args),
        Command::Label(args) => label::run(&args),
        Command::Train(args) => train::train(&args),
        Command::Eval(args) => train::eval(&args),
        Command::Serve(args) => serve::serve(args),
        Command::Keys(command) => serve::keys(command),
        Command::Worker(args) => worker::run(args),
        Command::Jobs(command) => jobs::run(command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("uavcast: error: {}", error_text(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, each cause once: the crates'
/// errors already say their source in their own message (and also return
/// it as `source()`), so a cause whose text the line holds is not repeated.
fn error_text(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::error_text;

    #[derive(Debug, thiserror::Error)]
    #[error("reading the log: {0}")]
    struct Inner(&'static str);

    #[derive(Debug, thiserror::Error)]
    #[error("labelling: {0}")]
    struct Outer(#[from] Inner);

    #[test]
    fn each_cause_is_said_once() {
        let e = anyhow::Error::from(Outer(Inner("bad magic number"))).context("training");
        assert_eq!(format!("{e:#}"), "training: labelling: reading the log: bad magic number: reading the log: bad magic number");
        assert_eq!(error_text(&e), "training: labelling: reading the log: bad magic number");
        // A cause its parent does not quote is kept.
        let e = anyhow::anyhow!("no such file").context("reading model.onnx");
        assert_eq!(error_text(&e), "reading model.onnx: no such file");
    }
}
