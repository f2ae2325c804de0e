//! `uavcast-worker`: the job worker as its own process, for the kill -9
//! test and development (the product command is `uavcast worker`). Stops on
//! SIGINT/SIGTERM.
use clap::Parser;

#[derive(Parser)]
struct Args {
    #[command(flatten)]
    worker: uavcast_worker::WorkerConfig,
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() -> Result<(), uavcast_worker::WorkerError> {
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).with_writer(std::io::stderr).init();
    let args = Args::parse();
    uavcast_worker::run_worker(args.worker, async {
        let _ = tokio::signal::ctrl_c().await;
    })
    .await
}
