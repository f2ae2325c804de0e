//! A development server for trying the API and fuzzing it (schemathesis):
//! the real service with the BrightestBlob **test double** as its estimator
//! (it reports the brightest blob's pixel box, never 3-D — see
//! `uavcast_server::test_support`). Prints an admin key.
//!
//! ```sh
//! cargo run -p uavcast-server --example dev_server -- --bind 127.0.0.1:8080
//! ```

use std::sync::Arc;

use clap::Parser;

#[derive(Parser)]
struct Args {
    #[command(flatten)]
    server: uavcast_server::ServerConfig,
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).init();
    let Args { mut server } = Args::parse();
    // The test double "loads" any directory; give it one named for what it is.
    let models = server.data_dir.join("test-double-models");
    std::fs::create_dir_all(models.join("brightest-blob-v1"))?;
    std::fs::create_dir_all(models.join("brightest-blob-v2"))?;
    server.model_dir = models.join("brightest-blob-v1");
    let loader = Arc::new(uavcast_server::test_support::BrightestBlobLoader::default());
    let bound = uavcast_server::Server::new(server).with_model_loader(loader).bind().await?;
    let v2 = uavcast_store::NewModel {
        version: "brightest-blob-v2".into(),
        model_dir: models.join("brightest-blob-v2").display().to_string(),
        metrics: serde_json::json!({"rows": []}),
    };
    if bound.store().get_model(&v2.version).await?.is_none() {
        bound.store().register_model(&v2).await?;
    }
    let key = uavcast_server::create_api_key(bound.store(), uavcast_server::Role::Admin).await?;
    println!("listening on http://{}", bound.local_addr());
    println!("admin key: {key}");
    bound.run(uavcast_server::shutdown_signal()).await?;
    Ok(())
}
