//! `uavcast worker`: claims jobs from the SQLite queue and runs them.

use anyhow::Context;
use uavcast_worker::WorkerConfig;

#[derive(clap::Args, Debug)]
pub struct WorkerArgs {
    #[command(flatten)]
    pub config: WorkerConfig,
}

/// Threads candle's CPU kernels use in the worker's train step, unless
/// `RAYON_NUM_THREADS` is set (see `train.rs`: on the shared 2-core machine
/// one thread made detector steps 4–5× faster). candle reads the count from
/// the environment only and setting it in-process is `unsafe`, so the worker
/// replaces itself (`exec`, same PID: signals and `kill -9` reach it as
/// before) with the variable set. If that is impossible it goes on as it is.
#[cfg(unix)]
fn exec_with_thread_limit() {
    use std::os::unix::process::CommandExt;
    if std::env::var_os("RAYON_NUM_THREADS").is_some() {
        return;
    }
    let exe = match std::env::current_exe() {
        Ok(exe) => exe,
        Err(e) => {
            eprintln!("worker: cannot locate the executable to set RAYON_NUM_THREADS ({e}); training uses candle's default threads");
            return;
        }
    };
    let err = std::process::Command::new(&exe).args(std::env::args_os().skip(1)).env("RAYON_NUM_THREADS", "1").exec();
    eprintln!("worker: re-executing {} with RAYON_NUM_THREADS=1 failed ({err}); training uses candle's default threads", exe.display());
}

pub fn run(args: WorkerArgs) -> anyhow::Result<()> {
    #[cfg(unix)]
    exec_with_thread_limit();
    let filter = tracing_subscriber::EnvFilter::try_from_env("UAVCAST_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting tokio")?;
    runtime.block_on(async move {
        uavcast_worker::run_worker(args.config, uavcast_server::shutdown_signal()).await?;
        anyhow::Ok(())
    })
}
