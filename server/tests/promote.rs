//! Model promotion while a stream is open: estimates switch model version,
//! the stream sees no error, nothing restarts.

mod common;

use common::*;
use serde_json::Value;
use tokio::sync::mpsc;
use tokio_stream::StreamExt;
use tokio_stream::wrappers::ReceiverStream;
use tonic::Request;
use tonic::metadata::MetadataValue;
use uavcast_proto::v1 as pb;

fn authed<T>(message: T, key: &str) -> Request<T> {
    let mut req = Request::new(message);
    req.metadata_mut().insert("authorization", MetadataValue::try_from(format!("Bearer {key}")).unwrap());
    req
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn promotion_while_streaming_switches_model_version_without_errors() {
    let server = start().await;
    server.add_model("blob-v2").await;
    let camera = server.register_camera("front").await;

    // REST stream and gRPC Track stream, both open across the promotion.
    let rest_stream = server.open_stream(&camera).await;
    let ch = tonic::transport::Channel::from_shared(server.grpc.clone()).unwrap().connect().await.unwrap();
    let mut forecast = pb::forecast_client::ForecastClient::new(ch.clone());
    let grpc_stream =
        forecast.create_stream(authed(pb::CreateStreamRequest { camera_id: camera.clone() }, &server.client)).await.unwrap().into_inner();
    let (tx, rx) = mpsc::channel(4);
    let mut responses = forecast.track(authed(ReceiverStream::new(rx), &server.client)).await.unwrap().into_inner();

    let mut rest_versions = Vec::new();
    let mut grpc_versions = Vec::new();
    for i in 0..10i64 {
        if i == 5 {
            let res = server.post("/v1/models/blob-v2/promote", &server.admin).send().await.unwrap();
            assert_eq!(res.status(), 200, "{}", res.text().await.unwrap());
        }
        let ts = 1_000 + i * 100;
        let res = server.post_jpeg(&rest_stream, ts, jpeg_frame(W, H, (50 + i as u32, 50))).await;
        assert_eq!(res.status(), 200);
        rest_versions.push(res.json::<Value>().await.unwrap()["model_version"].as_str().unwrap().to_owned());
        let frame = pb::Frame { timestamp_ns: ts, format: pb::PixelFormat::Jpeg as i32, data: jpeg_frame(W, H, (60, 60)), ..Default::default() };
        tx.send(pb::TrackRequest { stream_id: grpc_stream.stream_id.clone(), frame: Some(frame) }).await.unwrap();
        match responses.next().await.unwrap().unwrap().result {
            Some(pb::track_response::Result::Estimate(e)) => grpc_versions.push(e.model_version),
            other => panic!("frame {i}: {other:?}"),
        }
    }
    drop(tx);
    let expected: Vec<&str> = (0..10).map(|i| if i < 5 { "blob-v1" } else { "blob-v2" }).collect();
    assert_eq!(rest_versions, expected);
    assert_eq!(grpc_versions, expected);

    let ready: Value = server.http.get(server.url("/readyz")).send().await.unwrap().json().await.unwrap();
    assert_eq!(ready["model_version"], "blob-v2");
    let models: Vec<Value> = server.get("/v1/models", &server.admin).send().await.unwrap().json().await.unwrap();
    assert_eq!(models.len(), 1);
    assert_eq!((models[0]["active"].as_bool(), models[0]["serving"].as_bool()), (Some(true), Some(true)));
    let one: Value = server.get("/v1/models/blob-v2", &server.admin).send().await.unwrap().json().await.unwrap();
    assert_eq!(one["metrics"]["rows"][0]["rmse"]["E0s"], 1.5);
    assert!(one["promoted_at_ms"].as_i64().is_some());
    let metrics = server.http.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    assert!(metrics.contains("uavcast_model_info{version=\"blob-v2\"} 1"), "{metrics}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn promotion_failures_change_nothing() {
    let server = start().await;
    let res = server.post("/v1/models/nope/promote", &server.admin).send().await.unwrap();
    expect_error(res, 404, "model_not_found").await;
    let res = server.get("/v1/models/nope", &server.admin).send().await.unwrap();
    expect_error(res, 404, "model_not_found").await;
    // Registered, but its directory is gone: 409, the old model keeps serving.
    let dir = server.add_model("blob-broken").await;
    std::fs::remove_dir(&dir).unwrap();
    let msg = expect_error(server.post("/v1/models/blob-broken/promote", &server.admin).send().await.unwrap(), 409, "model_load_failed").await;
    assert!(msg.contains("not found"), "{msg}");
    // A directory holding another version than registered.
    let dir = server.data_dir.join("models").join("other-name");
    std::fs::create_dir_all(&dir).unwrap();
    let model = uavcast_store::NewModel { version: "blob-v9".into(), model_dir: dir.display().to_string(), metrics: serde_json::json!({}) };
    server.store.register_model(&model).await.unwrap();
    let msg = expect_error(server.post("/v1/models/blob-v9/promote", &server.admin).send().await.unwrap(), 409, "model_load_failed").await;
    assert!(msg.contains("other-name"), "{msg}");
    let ready: Value = server.http.get(server.url("/readyz")).send().await.unwrap().json().await.unwrap();
    assert_eq!(ready["model_version"], FIRST_MODEL);

    // gRPC promotion works the same.
    server.add_model("blob-v3").await;
    let ch = tonic::transport::Channel::from_shared(server.grpc.clone()).unwrap().connect().await.unwrap();
    let mut models = pb::models_client::ModelsClient::new(ch);
    let promoted = models.promote_model(authed(pb::PromoteModelRequest { version: "blob-v3".into() }, &server.admin)).await.unwrap().into_inner();
    assert!(promoted.active && promoted.promoted_at_ms.is_some());
    let got = models.get_model(authed(pb::GetModelRequest { version: "blob-v3".into() }, &server.admin)).await.unwrap().into_inner();
    assert_eq!(serde_json::from_str::<Value>(&got.metrics_json).unwrap()["rows"][0]["frames"], 10);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_promoted_model_is_loaded_again_after_restart() {
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let models = dir.path().join("models");
    for v in ["blob-v1", "blob-v2"] {
        std::fs::create_dir_all(models.join(v)).unwrap();
    }
    let config = uavcast_server::ServerConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        data_dir: state.clone(),
        model_dir: models.join("blob-v1"),
        ..Default::default()
    };
    let loader = std::sync::Arc::new(uavcast_server::test_support::BrightestBlobLoader::default());
    let first = uavcast_server::Server::new(config.clone()).with_model_loader(loader.clone()).bind().await.unwrap();
    let model = uavcast_store::NewModel { version: "blob-v2".into(), model_dir: models.join("blob-v2").display().to_string(), metrics: serde_json::json!({}) };
    first.store().register_model(&model).await.unwrap();
    first.service().do_promote_model("blob-v2").await.unwrap();
    first.run(async {}).await.unwrap();
    let second = uavcast_server::Server::new(config).with_model_loader(loader).bind().await.unwrap();
    assert_eq!(second.service().current_model_version().as_deref(), Some("blob-v2"));
}

/// The worker promotes by writing the database only; the service notices
/// within its sync interval and swaps, with the open stream unharmed. A
/// promoted directory that does not load leaves the current model serving.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_model_promoted_in_the_database_by_another_process_is_picked_up() {
    let loader = std::sync::Arc::new(uavcast_server::test_support::BrightestBlobLoader::default());
    let server = start_with(loader, |c| c.model_sync_interval_ms = 50).await;
    let camera = server.register_camera("front").await;
    let stream = server.open_stream(&camera).await;

    let broken = server.add_model("blob-gone").await;
    std::fs::remove_dir(&broken).unwrap();
    server.store.promote_model("blob-gone").await.unwrap();
    server.add_model("blob-v2").await;

    let mut versions = Vec::new();
    let mut ts = 1_000;
    for i in 0..200 {
        if i == 10 {
            server.store.promote_model("blob-v2").await.unwrap();
        }
        ts += 100;
        let res = server.post_jpeg(&stream, ts, jpeg_frame(W, H, (50, 50))).await;
        assert_eq!(res.status(), 200, "frame {i}");
        let version = res.json::<Value>().await.unwrap()["model_version"].as_str().unwrap().to_owned();
        let done = version == "blob-v2";
        versions.push(version);
        if done {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    assert_eq!(versions.last().map(String::as_str), Some("blob-v2"), "{versions:?}");
    // Until the good promotion, the broken one never replaced the first model.
    assert!(versions[..10].iter().all(|v| v == FIRST_MODEL), "{versions:?}");
    let ready: Value = server.http.get(server.url("/readyz")).send().await.unwrap().json().await.unwrap();
    assert_eq!(ready["model_version"], "blob-v2");
}
