//! `uavcast serve` (REST + gRPC on one port) and `uavcast keys create`.

use std::sync::Arc;

use anyhow::Context;
use uavcast_runtime::OrtModelLoader;
use uavcast_server::{ModelLoader, Role, Server, ServerConfig, Store};

#[derive(clap::Args, Debug)]
pub struct ServeArgs {
    #[command(flatten)]
    pub config: ServerConfig,
}

#[derive(clap::Subcommand, Debug)]
pub enum KeysCommand {
    /// Create an API key and print it once (only its hash is stored).
    Create {
        /// `client` (cameras, streams) or `admin` (also models and uploads).
        #[arg(long, default_value = "client")]
        role: String,
        #[command(flatten)]
        config: ServerConfig,
    },
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread().enable_all().build().context("starting the tokio runtime")
}

/// The model loader of the binary: ONNX Runtime from `ORT_DYLIB_PATH` or the
/// set-up script's location. A missing or unloadable model directory leaves
/// the service up but not ready (`/readyz` says why).
fn model_loader() -> Arc<dyn ModelLoader> {
    let library = std::env::var_os("ORT_DYLIB_PATH")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| "third_party/ort/libonnxruntime.so.1.31.1".into());
    Arc::new(OrtModelLoader::new(library))
}

pub fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let filter = tracing_subscriber::EnvFilter::try_from_env("UAVCAST_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).init();
    std::fs::create_dir_all(&args.config.data_dir)
        .with_context(|| format!("creating data dir {}", args.config.data_dir.display()))?;
    runtime()?.block_on(async move {
        let server = Server::new(args.config).with_model_loader(model_loader()).bind().await?;
        eprintln!("uavcast: serving REST and gRPC on http://{} (docs at /docs, spec at /openapi.json)", server.local_addr());
        server.run(uavcast_server::shutdown_signal()).await?;
        anyhow::Ok(())
    })
}

pub fn keys(command: KeysCommand) -> anyhow::Result<()> {
    match command {
        KeysCommand::Create { role, config } => {
            let role: Role = role.parse().map_err(|e| anyhow::anyhow!("--role: {e}"))?;
            std::fs::create_dir_all(&config.data_dir)
                .with_context(|| format!("creating data dir {}", config.data_dir.display()))?;
            let path = config.database_path();
            runtime()?.block_on(async move {
                let store = Store::open(&path).await.with_context(|| format!("opening {}", path.display()))?;
                let key = uavcast_server::create_api_key(&store, role).await?;
                println!("{key}");
                eprintln!("uavcast: created a {} key (stored hashed in {})", role.as_str(), path.display());
                anyhow::Ok(())
            })
        }
    }
}
