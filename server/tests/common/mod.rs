//! Shared set-up of the end-to-end tests: a real server on port 0 over a
//! temporary data directory, keys of both roles, synthetic frames.
#![allow(dead_code)]

use std::io::Cursor;
use std::path::PathBuf;
use std::sync::Arc;

use serde_json::{Value, json};
use tokio::sync::oneshot;
use uavcast_server::test_support::BrightestBlobLoader;
use uavcast_server::{ModelLoader, Role, Server, ServerConfig, ServerError, Store, create_api_key};

pub const W: u32 = 320;
pub const H: u32 = 240;
pub const FIRST_MODEL: &str = "blob-v1";

pub struct TestServer {
    pub base: String,
    pub grpc: String,
    pub admin: String,
    pub client: String,
    pub store: Store,
    pub data_dir: PathBuf,
    pub http: reqwest::Client,
    shutdown: Option<oneshot::Sender<()>>,
    handle: Option<tokio::task::JoinHandle<Result<(), ServerError>>>,
    _dir: tempfile::TempDir,
}

/// Starts a server whose default model directory is `models/blob-v1` (loaded
/// by the test-double loader as version `blob-v1`).
pub async fn start_with(loader: Arc<dyn ModelLoader>, tweak: impl FnOnce(&mut ServerConfig)) -> TestServer {
    let dir = tempfile::tempdir().unwrap();
    let data_dir = dir.path().to_path_buf();
    std::fs::create_dir_all(data_dir.join("models").join(FIRST_MODEL)).unwrap();
    let mut config = ServerConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        data_dir: data_dir.join("state"),
        model_dir: data_dir.join("models").join(FIRST_MODEL),
        ..ServerConfig::default()
    };
    tweak(&mut config);
    let server = Server::new(config).with_model_loader(loader).bind().await.unwrap();
    let addr = server.local_addr();
    let store = server.store().clone();
    let admin = create_api_key(&store, Role::Admin).await.unwrap();
    let client = create_api_key(&store, Role::Client).await.unwrap();
    let (tx, rx) = oneshot::channel::<()>();
    let handle = tokio::spawn(server.run(async move {
        let _ = rx.await;
    }));
    TestServer {
        base: format!("http://{addr}"),
        grpc: format!("http://{addr}"),
        admin,
        client,
        store,
        data_dir,
        http: reqwest::Client::new(),
        shutdown: Some(tx),
        handle: Some(handle),
        _dir: dir,
    }
}

pub async fn start() -> TestServer {
    start_with(Arc::new(BrightestBlobLoader::default()), |_| {}).await
}

impl TestServer {
    /// Triggers the graceful shutdown and waits for it.
    pub async fn stop(&mut self) -> Result<(), ServerError> {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        match self.handle.take() {
            Some(handle) => handle.await.unwrap(),
            None => Ok(()),
        }
    }

    /// The sender that starts the graceful shutdown.
    pub fn take_shutdown(&mut self) -> oneshot::Sender<()> {
        self.shutdown.take().expect("shutdown already taken")
    }

    pub fn trigger_shutdown(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub fn get(&self, path: &str, key: &str) -> reqwest::RequestBuilder {
        self.http.get(self.url(path)).bearer_auth(key)
    }

    pub fn post(&self, path: &str, key: &str) -> reqwest::RequestBuilder {
        self.http.post(self.url(path)).bearer_auth(key)
    }

    pub async fn register_camera(&self, name: &str) -> String {
        let res = self.post("/v1/cameras", &self.client).json(&camera_json(name)).send().await.unwrap();
        assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
        res.json::<Value>().await.unwrap()["id"].as_str().unwrap().to_owned()
    }

    pub async fn open_stream(&self, camera_id: &str) -> String {
        let res = self.post("/v1/streams", &self.client).json(&json!({"camera_id": camera_id})).send().await.unwrap();
        assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
        res.json::<Value>().await.unwrap()["stream_id"].as_str().unwrap().to_owned()
    }

    /// Posts a JPEG frame.
    pub async fn post_jpeg(&self, stream_id: &str, timestamp_ns: i64, jpeg: Vec<u8>) -> reqwest::Response {
        self.post(&format!("/v1/streams/{stream_id}/frames?timestamp_ns={timestamp_ns}"), &self.client)
            .header("content-type", "image/jpeg")
            .body(jpeg)
            .send()
            .await
            .unwrap()
    }

    /// Registers a model whose directory exists (the test double loads it
    /// as version `version`).
    pub async fn add_model(&self, version: &str) -> PathBuf {
        let dir = self.data_dir.join("models").join(version);
        std::fs::create_dir_all(&dir).unwrap();
        let metrics = json!({"rows": [{"method": "uavcast", "frames": 10, "rmse": {"E0s": 1.5}}]});
        let model = uavcast_store::NewModel { version: version.into(), model_dir: dir.display().to_string(), metrics };
        self.store.register_model(&model).await.unwrap();
        dir
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        self.trigger_shutdown();
    }
}

pub const IDENTITY: [[f64; 4]; 4] = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];

/// A 320×240 Kalibr camchain (ξ = 1, f = 100 px: a wide fisheye).
pub fn camchain_yaml() -> String {
    format!(
        "cam0:\n  camera_model: omni\n  intrinsics: [1.0, 100.0, 100.0, 160.0, 120.0]\n  distortion_model: radtan\n  \
         distortion_coeffs: [-0.1, 0.01, 0.0, 0.0]\n  resolution: [{W}, {H}]\n  rostopic: /cam0/image/compressed\n"
    )
}

pub fn calibration_json() -> Value {
    json!({"xi": 1.0, "fu": 100.0, "fv": 100.0, "pu": 160.0, "pv": 120.0,
           "k1": -0.1, "k2": 0.01, "p1": 0.0, "p2": 0.0, "width": W, "height": H})
}

pub fn camera_json(name: &str) -> Value {
    json!({"name": name, "camchain_yaml": camchain_yaml(), "T_rig_sensor": IDENTITY})
}

/// A dark gray frame with a bright 6×6 square centred near `(x, y)`.
pub fn gray_frame(w: u32, h: u32, (x, y): (u32, u32)) -> Vec<u8> {
    let mut gray = vec![15u8; (w * h) as usize];
    for yy in y.saturating_sub(3)..(y + 3).min(h) {
        for xx in x.saturating_sub(3)..(x + 3).min(w) {
            gray[(yy * w + xx) as usize] = 250;
        }
    }
    gray
}

pub fn jpeg_frame(w: u32, h: u32, at: (u32, u32)) -> Vec<u8> {
    let img = image::GrayImage::from_raw(w, h, gray_frame(w, h, at)).unwrap();
    let mut out = Vec::new();
    image::DynamicImage::ImageLuma8(img).to_rgb8().write_to(&mut Cursor::new(&mut out), image::ImageFormat::Jpeg).unwrap();
    out
}

pub fn png_frame(w: u32, h: u32, at: (u32, u32)) -> Vec<u8> {
    let img = image::GrayImage::from_raw(w, h, gray_frame(w, h, at)).unwrap();
    let mut out = Vec::new();
    img.write_to(&mut Cursor::new(&mut out), image::ImageFormat::Png).unwrap();
    out
}

/// Asserts an error response's status and stable code; returns its message.
pub async fn expect_error(res: reqwest::Response, status: u16, code: &str) -> String {
    let got = res.status().as_u16();
    let body: Value = res.json().await.unwrap_or(Value::Null);
    assert_eq!((got, body["code"].as_str()), (status, Some(code)), "{body}");
    body["message"].as_str().unwrap_or_default().to_owned()
}
