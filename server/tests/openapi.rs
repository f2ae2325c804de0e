//! The committed `openapi/openapi.json` must equal what the code generates.
//! Regenerate it with `UAVCAST_UPDATE_OPENAPI=1 cargo test -p uavcast-server --test openapi`.

#[test]
fn committed_openapi_document_matches_the_code() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../openapi/openapi.json");
    let generated = uavcast_server::http::openapi_json();
    if std::env::var_os("UAVCAST_UPDATE_OPENAPI").is_some() {
        std::fs::write(path, &generated).unwrap();
        return;
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == generated,
        "openapi/openapi.json is out of date; regenerate it with \
         `UAVCAST_UPDATE_OPENAPI=1 cargo test -p uavcast-server --test openapi` and commit it"
    );
    let doc: serde_json::Value = serde_json::from_str(&generated).unwrap();
    assert!(doc["openapi"].as_str().unwrap().starts_with("3.1"));
    for path in ["/v1/cameras", "/v1/streams/{stream_id}/frames", "/v1/models/{version}/promote", "/readyz"] {
        assert!(doc["paths"].get(path).is_some(), "{path} missing");
    }
}
