//! End-to-end gRPC tests: the real server on port 0, tonic clients.

mod common;

use common::*;
use tokio_stream::StreamExt;
use tonic::metadata::MetadataValue;
use tonic::transport::Channel;
use tonic::{Code, Request};
use uavcast_proto::v1 as pb;
use uavcast_proto::v1::cameras_client::CamerasClient;
use uavcast_proto::v1::forecast_client::ForecastClient;
use uavcast_proto::v1::models_client::ModelsClient;

fn authed<T>(message: T, key: &str) -> Request<T> {
    let mut req = Request::new(message);
    req.metadata_mut().insert("authorization", MetadataValue::try_from(format!("Bearer {key}")).unwrap());
    req
}

fn code_of(status: &tonic::Status) -> &str {
    status.metadata().get("uavcast-error-code").and_then(|v| v.to_str().ok()).unwrap_or_default()
}

fn calibration() -> pb::Calibration {
    pb::Calibration { xi: 1.0, fu: 100.0, fv: 100.0, pu: 160.0, pv: 120.0, k1: -0.1, k2: 0.01, p1: 0.0, p2: 0.0, width: W, height: H }
}

fn identity() -> Vec<f64> {
    IDENTITY.iter().flatten().copied().collect()
}

fn frame(timestamp_ns: i64, data: Vec<u8>) -> pb::Frame {
    pb::Frame { timestamp_ns, format: pb::PixelFormat::Jpeg as i32, width: 0, height: 0, data, events: None }
}

async fn channel(server: &TestServer) -> Channel {
    Channel::from_shared(server.grpc.clone()).unwrap().connect().await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cameras_track_and_subscribe_over_grpc() {
    let server = start().await;
    let ch = channel(&server).await;
    let mut cameras = CamerasClient::new(ch.clone());
    let mut forecast = ForecastClient::new(ch.clone());
    let key = server.client.clone();

    let register = |name: &str, calibration: pb::Calibration| pb::RegisterCameraRequest {
        name: name.into(),
        source: Some(pb::register_camera_request::Source::Calibration(calibration)),
        t_rig_sensor: identity(),
    };
    let camera = cameras.register_camera(authed(register("front", calibration()), &key)).await.unwrap().into_inner();
    assert_eq!(camera.calibration.as_ref().map(|c| c.width), Some(W));
    let by_yaml = pb::RegisterCameraRequest {
        name: "side".into(),
        source: Some(pb::register_camera_request::Source::CamchainYaml(camchain_yaml())),
        t_rig_sensor: identity(),
    };
    let side = cameras.register_camera(authed(by_yaml, &key)).await.unwrap().into_inner();
    let bad = cameras.register_camera(authed(register("bad", pb::Calibration { xi: -1.0, ..calibration() }), &key)).await.unwrap_err();
    assert_eq!((bad.code(), code_of(&bad)), (Code::InvalidArgument, "invalid_calibration"));
    assert!(bad.message().contains("calibration.intrinsics.xi"), "{}", bad.message());
    let short = pb::RegisterCameraRequest { t_rig_sensor: vec![1.0; 15], ..register("bad2", calibration()) };
    let bad = cameras.register_camera(authed(short, &key)).await.unwrap_err();
    assert!(bad.message().contains("T_rig_sensor"), "{}", bad.message());
    let dup = cameras.register_camera(authed(register("front", calibration()), &key)).await.unwrap_err();
    assert_eq!((dup.code(), code_of(&dup)), (Code::AlreadyExists, "camera_exists"));
    let list = cameras.list_cameras(authed(pb::ListCamerasRequest {}, &key)).await.unwrap().into_inner();
    assert_eq!(list.cameras.len(), 2);
    let got = cameras.get_camera(authed(pb::GetCameraRequest { camera_id: camera.id.clone() }, &key)).await.unwrap();
    assert_eq!(got.into_inner().name, "front");
    cameras.delete_camera(authed(pb::DeleteCameraRequest { camera_id: side.id.clone() }, &key)).await.unwrap();
    let gone = cameras.get_camera(authed(pb::GetCameraRequest { camera_id: side.id }, &key)).await.unwrap_err();
    assert_eq!((gone.code(), code_of(&gone)), (Code::NotFound, "camera_not_found"));

    let stream = forecast.create_stream(authed(pb::CreateStreamRequest { camera_id: camera.id.clone() }, &key)).await.unwrap().into_inner();
    // A second consumer follows the stream.
    let mut follower = forecast.clone().subscribe(authed(pb::SubscribeRequest { stream_id: stream.stream_id.clone() }, &key)).await.unwrap().into_inner();

    let id = stream.stream_id.clone();
    let mut requests = vec![
        pb::TrackRequest { stream_id: id.clone(), frame: Some(frame(10, jpeg_frame(W, H, (100, 50)))) },
        pb::TrackRequest { stream_id: String::new(), frame: Some(frame(20, jpeg_frame(W, H, (110, 55)))) },
        pb::TrackRequest { stream_id: String::new(), frame: Some(frame(20, jpeg_frame(W, H, (110, 55)))) },
        pb::TrackRequest { stream_id: String::new(), frame: Some(frame(15, jpeg_frame(W, H, (110, 55)))) },
        pb::TrackRequest { stream_id: String::new(), frame: Some(frame(30, b"garbage".to_vec())) },
        pb::TrackRequest { stream_id: String::new(), frame: Some(frame(30, jpeg_frame(64, 48, (1, 1)))) },
        pb::TrackRequest { stream_id: String::new(), frame: Some(pb::Frame { format: 0, ..frame(30, vec![1]) }) },
    ];
    let raw = gray_frame(W, H, (200, 150));
    requests.push(pb::TrackRequest {
        stream_id: id.clone(),
        frame: Some(pb::Frame {
            timestamp_ns: 30,
            format: pb::PixelFormat::Mono8 as i32,
            width: W,
            height: H,
            data: raw,
            events: Some(pb::EventFrame { width: W, height: H, counts: vec![0; (W * H) as usize] }),
        }),
    });
    let responses: Vec<pb::TrackResponse> = forecast
        .track(authed(tokio_stream::iter(requests), &key))
        .await
        .unwrap()
        .into_inner()
        .map(Result::unwrap)
        .collect()
        .await;
    let summary: Vec<String> = responses
        .iter()
        .map(|r| match &r.result {
            Some(pb::track_response::Result::Estimate(e)) => format!("ok@{}", e.timestamp_ns),
            Some(pb::track_response::Result::Error(e)) => e.code.clone(),
            None => "none".into(),
        })
        .collect();
    assert_eq!(
        summary,
        ["ok@10", "ok@20", "duplicate_timestamp", "out_of_order_timestamp", "undecodable_image", "frame_size_mismatch", "unsupported_format", "ok@30"]
    );
    let Some(pb::track_response::Result::Estimate(last)) = &responses[7].result else { unreachable!() };
    let b = last.r#box.as_ref().unwrap();
    assert!((b.cx - 200.0).abs() < 2.0 && (b.cy - 150.0).abs() < 2.0, "{b:?}");
    assert_eq!(last.model_version, FIRST_MODEL);

    // The follower saw the three estimates, then the stream's end.
    let mut seen = Vec::new();
    for _ in 0..3 {
        seen.push(follower.next().await.unwrap().unwrap().timestamp_ns);
    }
    assert_eq!(seen, [10, 20, 30]);
    forecast.close_stream(authed(pb::CloseStreamRequest { stream_id: id.clone() }, &key)).await.unwrap();
    let end = tokio::time::timeout(std::time::Duration::from_secs(5), follower.next()).await.unwrap();
    assert!(end.is_none(), "{end:?}");

    // Calls on a closed or unknown stream end with NOT_FOUND.
    let gone = forecast.close_stream(authed(pb::CloseStreamRequest { stream_id: id.clone() }, &key)).await.unwrap_err();
    assert_eq!((gone.code(), code_of(&gone)), (Code::NotFound, "stream_not_found"));
    let again = vec![pb::TrackRequest { stream_id: id.clone(), frame: Some(frame(40, jpeg_frame(W, H, (5, 5)))) }];
    let mut out = forecast.track(authed(tokio_stream::iter(again), &key)).await.unwrap().into_inner();
    let status = out.next().await.unwrap().unwrap_err();
    assert_eq!((status.code(), code_of(&status)), (Code::NotFound, "stream_not_found"));
    let none = forecast.subscribe(authed(pb::SubscribeRequest { stream_id: id }, &key)).await.unwrap_err();
    assert_eq!(none.code(), Code::NotFound);
    let nameless = vec![pb::TrackRequest { stream_id: String::new(), frame: None }];
    let mut out = forecast.track(authed(tokio_stream::iter(nameless), &key)).await.unwrap().into_inner();
    assert_eq!(out.next().await.unwrap().unwrap_err().code(), Code::InvalidArgument);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn grpc_auth_health_and_reflection() {
    let server = start().await;
    let ch = channel(&server).await;
    let mut cameras = CamerasClient::new(ch.clone());
    let status = cameras.list_cameras(pb::ListCamerasRequest {}).await.unwrap_err();
    assert_eq!((status.code(), code_of(&status)), (Code::Unauthenticated, "unauthenticated"));
    let status = cameras.list_cameras(authed(pb::ListCamerasRequest {}, "uavcast_nope")).await.unwrap_err();
    assert_eq!(status.code(), Code::Unauthenticated);
    let mut req = Request::new(pb::ListCamerasRequest {});
    req.metadata_mut().insert("x-api-key", MetadataValue::try_from(server.client.as_str()).unwrap());
    cameras.list_cameras(req).await.unwrap();

    let mut models = ModelsClient::new(ch.clone());
    let denied = models.list_models(authed(pb::ListModelsRequest {}, &server.client)).await.unwrap_err();
    assert_eq!((denied.code(), code_of(&denied)), (Code::PermissionDenied, "permission_denied"));
    let list = models.list_models(authed(pb::ListModelsRequest {}, &server.admin)).await.unwrap().into_inner();
    assert!(list.models.is_empty());
    let missing = models.get_model(authed(pb::GetModelRequest { version: "nope".into() }, &server.admin)).await.unwrap_err();
    assert_eq!((missing.code(), code_of(&missing)), (Code::NotFound, "model_not_found"));

    let mut health = tonic_health::pb::health_client::HealthClient::new(ch.clone());
    for service in ["", "uavcast.v1.Forecast", "uavcast.v1.Cameras"] {
        // The Forecast status follows readiness on a short tick.
        let mut serving = false;
        for _ in 0..20 {
            let res = health.check(tonic_health::pb::HealthCheckRequest { service: service.into() }).await;
            if res.is_ok_and(|r| r.into_inner().status == tonic_health::pb::health_check_response::ServingStatus::Serving as i32) {
                serving = true;
                break;
            }
            tokio::time::sleep(std::time::Duration::from_millis(100)).await;
        }
        assert!(serving, "health of `{service}`");
    }

    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
    let mut reflection = ServerReflectionClient::new(ch);
    let request = tonic_reflection::pb::v1::ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut answers = reflection.server_reflection_info(tokio_stream::iter(vec![request])).await.unwrap().into_inner();
    let Some(MessageResponse::ListServicesResponse(list)) = answers.next().await.unwrap().unwrap().message_response else {
        panic!("expected a service list");
    };
    let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
    for expected in ["uavcast.v1.Cameras", "uavcast.v1.Forecast", "uavcast.v1.Models", "grpc.health.v1.Health"] {
        assert!(names.iter().any(|n| n == expected), "{expected} not in {names:?}");
    }
    let metrics = server.http.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    assert!(metrics.contains(r#"transport="grpc""#) && metrics.contains("uavcast.v1.Cameras"), "{metrics}");
}
