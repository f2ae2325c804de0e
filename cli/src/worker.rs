//! `uavcast worker`: claims jobs from the SQLite queue and runs them.

use anyhow::Context;
use uavcast_worker::WorkerConfig;

#[derive(clap::Args, Debug)]
pub struct WorkerArgs {
    #[command(flatten)]
    pub config: WorkerConfig,
}

pub fn run(args: WorkerArgs) -> anyhow::Result<()> {
    crate::training_env::exec_with_training_env("worker");
    let filter = tracing_subscriber::EnvFilter::try_from_env("UAVCAST_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    runtime.block_on(async move {
        uavcast_worker::run_worker(args.config, uavcast_server::shutdown_signal()).await?;
        anyhow::Ok(())
    })
}
