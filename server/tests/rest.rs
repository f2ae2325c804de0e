//! End-to-end REST tests: the real server on port 0, a real HTTP client.

mod common;

use std::sync::Arc;
use std::time::Duration;

use common::*;
use serde_json::{Value, json};
use uavcast_server::NoModelLoader;
use uavcast_server::test_support::BrightestBlobLoader;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_readiness_metrics_and_docs_need_no_key() {
    let server = start().await;
    let res = server.http.get(server.url("/healthz")).send().await.unwrap();
    assert_eq!(res.status(), 200);
    assert_eq!(res.json::<Value>().await.unwrap()["status"], "ok");
    let res = server.http.get(server.url("/readyz")).send().await.unwrap();
    assert_eq!(res.status(), 200);
    let ready: Value = res.json().await.unwrap();
    assert_eq!((ready["ready"].as_bool(), ready["model_version"].as_str()), (Some(true), Some(FIRST_MODEL)), "{ready}");
    // The served document is the committed one.
    let served: Value = server.http.get(server.url("/openapi.json")).send().await.unwrap().json().await.unwrap();
    let committed: Value =
        serde_json::from_str(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../openapi/openapi.json")).unwrap())
            .unwrap();
    assert_eq!(served, committed, "GET /openapi.json differs from openapi/openapi.json");
    assert_eq!(served["openapi"].as_str().map(|v| v.starts_with("3.1")), Some(true));
    let docs = server.http.get(server.url("/docs/")).send().await.unwrap();
    assert_eq!(docs.status(), 200);
    assert!(docs.text().await.unwrap().contains("swagger"), "Swagger UI page");
    // Some traffic, then the metrics show it.
    let _ = server.get("/v1/cameras", &server.client).send().await.unwrap();
    let metrics = server.http.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    for name in ["uavcast_requests_total", "uavcast_request_duration_seconds", "uavcast_model_info"] {
        assert!(metrics.contains(name), "{name} missing from:\n{metrics}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn keys_are_required_and_roles_enforced() {
    let server = start().await;
    let res = server.http.get(server.url("/v1/cameras")).send().await.unwrap();
    expect_error(res, 401, "unauthenticated").await;
    let res = server.get("/v1/cameras", "uavcast_0123456789abcdef_00").send().await.unwrap();
    expect_error(res, 401, "unauthenticated").await;
    let wrong = format!("{}0", &server.client[..server.client.len() - 1]);
    let wrong = if wrong == server.client { format!("{}1", &server.client[..server.client.len() - 1]) } else { wrong };
    expect_error(server.get("/v1/cameras", &wrong).send().await.unwrap(), 401, "unauthenticated").await;
    let res = server.http.get(server.url("/v1/cameras")).header("x-api-key", &server.client).send().await.unwrap();
    assert_eq!(res.status(), 200);
    let msg = expect_error(server.get("/v1/models", &server.client).send().await.unwrap(), 403, "permission_denied").await;
    assert!(msg.contains("admin"), "{msg}");
    let res = server.post("/v1/models/blob-v1/promote", &server.client).send().await.unwrap();
    expect_error(res, 403, "permission_denied").await;
    assert_eq!(server.get("/v1/models", &server.admin).send().await.unwrap().status(), 200);
    // Admin may do what a client may.
    assert_eq!(server.get("/v1/cameras", &server.admin).send().await.unwrap().status(), 200);
    let res = server.get("/v1/nothing-here", &server.client).send().await.unwrap();
    expect_error(res, 404, "route_not_found").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_queries_multipart_bodies_and_methods_answer_the_json_error() {
    let server = start().await;
    for (path, field) in [
        ("/v1/jobs?limit=-1", "limit"),
        ("/v1/jobs?limit=99999999999999999999", "limit"),
        ("/v1/runs?since_ms=yesterday", "since_ms"),
        ("/v1/runs/compare?a=1", "`b`"),
    ] {
        let msg = expect_error(server.get(path, &server.admin).send().await.unwrap(), 400, "invalid_request").await;
        assert!(msg.contains(field), "{path}: {msg}");
    }
    // An upload that is not multipart, and one whose boundary is missing.
    let res = server.post("/v1/uploads", &server.admin).header("content-type", "application/octet-stream").body("x").send().await.unwrap();
    let msg = expect_error(res, 400, "invalid_request").await;
    assert!(msg.contains("multipart"), "{msg}");
    let res = server.post("/v1/uploads", &server.admin).header("content-type", "multipart/form-data").body("x").send().await.unwrap();
    let msg = expect_error(res, 400, "invalid_request").await;
    assert!(msg.contains("boundary"), "{msg}");
    // A known path with a method it does not have: 405, with `Allow`.
    let res = server.http.put(server.url("/v1/jobs")).bearer_auth(&server.admin).send().await.unwrap();
    let allow = res.headers().get("allow").map(|v| v.to_str().unwrap().to_owned()).unwrap_or_default();
    assert!(allow.contains("GET") && allow.contains("POST"), "Allow: {allow:?}");
    let msg = expect_error(res, 405, "method_not_allowed").await;
    assert!(msg.contains("PUT /v1/jobs"), "{msg}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_over_the_timeout_answers_408_with_the_error_body() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let server = start_with(Arc::new(BrightestBlobLoader::default()), |c| c.request_timeout_s = 1).await;
    let stream = server.open_stream(&server.register_camera("front").await).await;
    // A frame whose body stops arriving: 10 of the 1000 bytes it declares.
    let mut tcp = tokio::net::TcpStream::connect(server.base.trim_start_matches("http://")).await.unwrap();
    let head = format!(
        "POST /v1/streams/{stream}/frames?timestamp_ns=1&format=jpeg HTTP/1.1\r\nHost: test\r\n\
         Authorization: Bearer {}\r\nContent-Type: image/jpeg\r\nContent-Length: 1000\r\n\r\n0123456789",
        server.client
    );
    tcp.write_all(head.as_bytes()).await.unwrap();
    let mut response = Vec::new();
    let mut buf = [0u8; 4096];
    while !String::from_utf8_lossy(&response).contains("}") {
        let n = tokio::time::timeout(Duration::from_secs(10), tcp.read(&mut buf)).await.expect("no answer within 10 s").unwrap();
        if n == 0 {
            break;
        }
        response.extend_from_slice(&buf[..n]);
    }
    let text = String::from_utf8_lossy(&response);
    assert!(text.starts_with("HTTP/1.1 408"), "{text}");
    assert!(text.contains(r#""code":"request_timeout""#) && text.contains("1 s"), "{text}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cameras_crud_and_calibration_errors_name_the_field() {
    let server = start().await;
    let id = server.register_camera("front").await;
    let by_fields = json!({"name": "side", "calibration": calibration_json(), "T_rig_sensor": IDENTITY});
    let res = server.post("/v1/cameras", &server.client).json(&by_fields).send().await.unwrap();
    assert_eq!(res.status(), 201);
    let side: Value = res.json().await.unwrap();
    assert_eq!(side["calibration"]["fu"], 100.0);
    let list: Vec<Value> = server.get("/v1/cameras", &server.client).send().await.unwrap().json().await.unwrap();
    assert_eq!(list.len(), 2);
    let got: Value = server.get(&format!("/v1/cameras/{id}"), &server.client).send().await.unwrap().json().await.unwrap();
    assert_eq!((got["name"].as_str(), got["calibration"]["width"].as_u64()), (Some("front"), Some(u64::from(W))));
    assert!(got["camchain_yaml"].as_str().unwrap().contains("omni"));

    let res = server.post("/v1/cameras", &server.client).json(&camera_json("front")).send().await.unwrap();
    expect_error(res, 409, "camera_exists").await;

    let mut bad_fields = calibration_json();
    bad_fields["fu"] = json!(-5.0);
    let bad = json!({"name": "bad1", "calibration": bad_fields, "T_rig_sensor": IDENTITY});
    let msg = expect_error(server.post("/v1/cameras", &server.client).json(&bad).send().await.unwrap(), 422, "invalid_calibration").await;
    assert!(msg.contains("calibration.intrinsics.fu"), "{msg}");
    let yaml = camchain_yaml().replace("100.0, 100.0, 160.0", "100.0, 100.0, 9000.0");
    let bad = json!({"name": "bad2", "camchain_yaml": yaml, "T_rig_sensor": IDENTITY});
    let msg = expect_error(server.post("/v1/cameras", &server.client).json(&bad).send().await.unwrap(), 422, "invalid_calibration").await;
    assert!(msg.contains("camchain_yaml.cam0.intrinsics.pu"), "{msg}");
    // A focal length whose image circle cannot fit the sensor.
    let mut narrow = calibration_json();
    narrow["fv"] = json!(5000.0);
    let bad = json!({"name": "bad3", "calibration": narrow, "T_rig_sensor": IDENTITY});
    let msg = expect_error(server.post("/v1/cameras", &server.client).json(&bad).send().await.unwrap(), 422, "invalid_calibration").await;
    assert!(msg.contains("calibration.intrinsics.fv") && msg.contains("image circle"), "{msg}");
    let mut skew = IDENTITY;
    skew[0][1] = 0.5;
    let bad = json!({"name": "bad4", "camchain_yaml": camchain_yaml(), "T_rig_sensor": skew});
    let msg = expect_error(server.post("/v1/cameras", &server.client).json(&bad).send().await.unwrap(), 422, "invalid_calibration").await;
    assert!(msg.contains("T_rig_sensor"), "{msg}");
    let bad = json!({"name": "bad5", "camchain_yaml": "cam0: [not, a, camera", "T_rig_sensor": IDENTITY});
    let msg = expect_error(server.post("/v1/cameras", &server.client).json(&bad).send().await.unwrap(), 422, "invalid_calibration").await;
    assert!(msg.contains("camchain_yaml"), "{msg}");
    let both = json!({"name": "x", "camchain_yaml": camchain_yaml(), "calibration": calibration_json(), "T_rig_sensor": IDENTITY});
    expect_error(server.post("/v1/cameras", &server.client).json(&both).send().await.unwrap(), 400, "invalid_request").await;
    let res = server.post("/v1/cameras", &server.client).body("{").header("content-type", "application/json").send().await.unwrap();
    expect_error(res, 400, "invalid_request").await;
    let res = server.post("/v1/cameras", &server.client).body("{}").send().await.unwrap();
    expect_error(res, 415, "unsupported_format").await;

    let res = server.http.delete(server.url(&format!("/v1/cameras/{id}"))).bearer_auth(&server.client).send().await.unwrap();
    assert_eq!(res.status(), 204);
    let res = server.get(&format!("/v1/cameras/{id}"), &server.client).send().await.unwrap();
    expect_error(res, 404, "camera_not_found").await;
    let res = server.http.delete(server.url(&format!("/v1/cameras/{id}"))).bearer_auth(&server.client).send().await.unwrap();
    expect_error(res, 404, "camera_not_found").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_are_estimated_and_bad_frames_rejected_precisely() {
    let server = start().await;
    let camera = server.register_camera("front").await;
    let res = server.post("/v1/streams", &server.client).json(&json!({"camera_id": "cam_nope"})).send().await.unwrap();
    expect_error(res, 404, "camera_not_found").await;
    let stream = server.open_stream(&camera).await;
    let frames = format!("/v1/streams/{stream}/frames");

    let res = server.post_jpeg(&stream, 1_000, jpeg_frame(W, H, (100, 60))).await;
    assert_eq!(res.status(), 200);
    let est: Value = res.json().await.unwrap();
    assert_eq!((est["detected"].as_bool(), est["model_version"].as_str()), (Some(true), Some(FIRST_MODEL)), "{est}");
    assert!((est["box"]["cx"].as_f64().unwrap() - 100.0).abs() < 2.0, "{est}");
    assert!((est["box"]["cy"].as_f64().unwrap() - 60.0).abs() < 2.0, "{est}");
    assert_eq!(est["timestamp_ns"], 1_000);
    assert!(est["position"].is_null() && est["forecasts"].as_array().unwrap().is_empty());

    let res = server.post(&format!("{frames}?timestamp_ns=2000"), &server.client)
        .header("content-type", "image/png").body(png_frame(W, H, (200, 100))).send().await.unwrap();
    assert_eq!(res.status(), 200);
    let res = server.post(&format!("{frames}?timestamp_ns=3000&format=mono8&width={W}&height={H}"), &server.client)
        .body(gray_frame(W, H, (50, 50))).send().await.unwrap();
    assert_eq!(res.status(), 200);
    let rgb: Vec<u8> = gray_frame(W, H, (60, 70)).iter().flat_map(|&g| [g, g, g]).collect();
    let res = server.post(&format!("{frames}?timestamp_ns=3500&format=bgr8&width={W}&height={H}"), &server.client)
        .body(rgb.clone()).send().await.unwrap();
    let est: Value = res.json().await.unwrap();
    assert!((est["box"]["cx"].as_f64().unwrap() - 60.0).abs() < 2.0, "{est}");

    // Stamps: equal, then older.
    let msg = expect_error(server.post_jpeg(&stream, 3_500, jpeg_frame(W, H, (1, 1))).await, 409, "duplicate_timestamp").await;
    assert!(msg.contains("3500"), "{msg}");
    expect_error(server.post_jpeg(&stream, 10, jpeg_frame(W, H, (1, 1))).await, 409, "out_of_order_timestamp").await;
    // Contents.
    expect_error(server.post_jpeg(&stream, 4_000, b"not a jpeg".to_vec()).await, 422, "undecodable_image").await;
    let mut truncated = jpeg_frame(W, H, (10, 10));
    truncated.truncate(truncated.len() / 3);
    let msg = expect_error(server.post_jpeg(&stream, 4_000, truncated).await, 422, "undecodable_image").await;
    assert!(msg.contains("truncated"), "{msg}");
    let msg = expect_error(server.post_jpeg(&stream, 4_000, jpeg_frame(160, 120, (10, 10))).await, 422, "frame_size_mismatch").await;
    assert!(msg.contains("160×120") && msg.contains("320×240"), "{msg}");
    let res = server.post(&format!("{frames}?timestamp_ns=4000&format=rgb8&width={W}&height={H}"), &server.client)
        .body(vec![0u8; 100]).send().await.unwrap();
    expect_error(res, 422, "frame_size_mismatch").await;
    let res = server.post(&format!("{frames}?timestamp_ns=4000&format=rgb8&width=99999&height=99999"), &server.client)
        .body(vec![0u8; 100]).send().await.unwrap();
    expect_error(res, 422, "frame_size_mismatch").await;
    let res = server.post(&format!("{frames}?timestamp_ns=4000&format=rgb8"), &server.client).body(rgb.clone()).send().await.unwrap();
    expect_error(res, 400, "invalid_request").await;
    let res = server.post(&format!("{frames}?timestamp_ns=4000"), &server.client)
        .header("content-type", "application/octet-stream").body(rgb.clone()).send().await.unwrap();
    expect_error(res, 415, "unsupported_format").await;
    let res = server.post(&format!("{frames}?format=jpeg"), &server.client).body(jpeg_frame(W, H, (1, 1))).send().await.unwrap();
    expect_error(res, 400, "invalid_request").await;
    let res = server.post_jpeg("str_0000000000000000", 4_000, jpeg_frame(W, H, (1, 1))).await;
    expect_error(res, 404, "stream_not_found").await;

    // The stream survived all of that.
    assert_eq!(server.post_jpeg(&stream, 4_000, jpeg_frame(W, H, (30, 30))).await.status(), 200);
    // With a real event frame beside the image.
    let events = vec![1u8; (W * H) as usize];
    let form = reqwest::multipart::Form::new()
        .part("image", reqwest::multipart::Part::bytes(jpeg_frame(W, H, (40, 40))).mime_str("image/jpeg").unwrap())
        .part("events", reqwest::multipart::Part::bytes(events));
    let res = server.post(&format!("{frames}?timestamp_ns=5000&width={W}&height={H}"), &server.client).multipart(form).send().await.unwrap();
    assert_eq!(res.status(), 200, "{}", res.text().await.unwrap());
    let form = reqwest::multipart::Form::new()
        .part("image", reqwest::multipart::Part::bytes(jpeg_frame(W, H, (40, 40))).mime_str("image/jpeg").unwrap())
        .part("events", reqwest::multipart::Part::bytes(vec![0u8; 10]));
    let res = server.post(&format!("{frames}?timestamp_ns=6000&width={W}&height={H}"), &server.client).multipart(form).send().await.unwrap();
    expect_error(res, 422, "invalid_events").await;

    let info: Value = server.get(&format!("/v1/streams/{stream}"), &server.client).send().await.unwrap().json().await.unwrap();
    assert_eq!((info["frames"].as_u64(), info["last_timestamp_ns"].as_i64()), (Some(6), Some(5_000)), "{info}");
    let list: Vec<Value> = server.get("/v1/streams", &server.client).send().await.unwrap().json().await.unwrap();
    assert_eq!(list.len(), 1);
    let res = server.http.delete(server.url(&format!("/v1/streams/{stream}"))).bearer_auth(&server.client).send().await.unwrap();
    assert_eq!(res.status(), 204);
    expect_error(server.post_jpeg(&stream, 7_000, jpeg_frame(W, H, (1, 1))).await, 404, "stream_not_found").await;
    let metrics = server.http.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    assert!(metrics.contains("uavcast_frames_total") && metrics.contains("uavcast_stage_duration_seconds"), "{metrics}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_a_model_the_service_is_not_ready_and_refuses_frames() {
    let server = start_with(Arc::new(NoModelLoader), |_| {}).await;
    assert_eq!(server.http.get(server.url("/healthz")).send().await.unwrap().status(), 200);
    let res = server.http.get(server.url("/readyz")).send().await.unwrap();
    assert_eq!(res.status(), 503);
    let ready: Value = res.json().await.unwrap();
    assert_eq!(ready["ready"], false);
    assert!(ready["model_error"].as_str().unwrap().contains("no model loader"), "{ready}");
    let camera = server.register_camera("front").await;
    let stream = server.open_stream(&camera).await;
    let msg = expect_error(server.post_jpeg(&stream, 1, jpeg_frame(W, H, (5, 5))).await, 503, "model_unavailable").await;
    assert!(msg.contains("no model"), "{msg}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn overload_and_stream_limits_answer_429() {
    let loader = Arc::new(BrightestBlobLoader::with_delay(Duration::from_millis(400)));
    let server = start_with(loader, |c| {
        c.max_inflight_frames = 1;
        c.max_open_streams = 2;
    })
    .await;
    let camera = server.register_camera("front").await;
    let (a, b) = (server.open_stream(&camera).await, server.open_stream(&camera).await);
    let res = server.post("/v1/streams", &server.client).json(&json!({"camera_id": camera})).send().await.unwrap();
    expect_error(res, 429, "too_many_streams").await;
    let (ra, rb) = tokio::join!(server.post_jpeg(&a, 1, jpeg_frame(W, H, (5, 5))), async {
        tokio::time::sleep(Duration::from_millis(100)).await;
        server.post_jpeg(&b, 1, jpeg_frame(W, H, (5, 5))).await
    });
    assert_eq!(ra.status(), 200);
    expect_error(rb, 429, "overloaded").await;
    // Nothing was queued: the second stream works once the first is done.
    assert_eq!(server.post_jpeg(&b, 1, jpeg_frame(W, H, (5, 5))).await.status(), 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_streams_expire() {
    let server = start_with(Arc::new(BrightestBlobLoader::default()), |c| c.stream_idle_timeout_s = 1).await;
    let camera = server.register_camera("front").await;
    let stream = server.open_stream(&camera).await;
    tokio::time::sleep(Duration::from_millis(2_500)).await;
    let res = server.get(&format!("/v1/streams/{stream}"), &server.client).send().await.unwrap();
    expect_error(res, 404, "stream_not_found").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn graceful_shutdown_finishes_the_frame_in_flight() {
    let loader = Arc::new(BrightestBlobLoader::with_delay(Duration::from_millis(600)));
    let mut server = start_with(loader, |_| {}).await;
    let camera = server.register_camera("front").await;
    let stream = server.open_stream(&camera).await;
    let shutdown = server.take_shutdown();
    let request = server.post_jpeg(&stream, 1, jpeg_frame(W, H, (5, 5)));
    let ((), res) = tokio::join!(
        async move {
            tokio::time::sleep(Duration::from_millis(150)).await;
            let _ = shutdown.send(());
        },
        request
    );
    assert_eq!(res.status(), 200, "the frame in flight is answered");
    server.stop().await.unwrap();
}
