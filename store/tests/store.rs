//! The store against a real SQLite file: migrations, repositories, keys.

use uavcast_store::{NewCamera, NewModel, Role, Store, StoreError, authenticate, create_api_key};

async fn temp_store() -> (tempfile::TempDir, Store) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("uavcast.sqlite3")).await.unwrap();
    (dir, store)
}

const IDENTITY: [[f64; 4]; 4] = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];

#[tokio::test]
async fn migrations_are_idempotent_and_the_file_reopens() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("db.sqlite3");
    let store = Store::open(&path).await.unwrap();
    store.migrate().await.unwrap();
    store.ping().await.unwrap();
    let cam = NewCamera { name: "front".into(), camchain_yaml: "cam0: {}".into(), t_rig_sensor: IDENTITY };
    store.insert_camera(&cam).await.unwrap();
    store.close().await;
    let again = Store::open(&path).await.unwrap();
    assert_eq!(again.list_cameras().await.unwrap().len(), 1);
    let mem = Store::connect("sqlite::memory:").await.unwrap();
    assert!(mem.list_cameras().await.unwrap().is_empty());
}

#[tokio::test]
async fn cameras_round_trip_and_names_are_unique() {
    let (_dir, store) = temp_store().await;
    let mut t = IDENTITY;
    t[0][3] = 0.25;
    let cam = NewCamera { name: "front".into(), camchain_yaml: "cam0: {}".into(), t_rig_sensor: t };
    let rec = store.insert_camera(&cam).await.unwrap();
    assert!(rec.id.starts_with("cam_") && rec.id.len() == 20, "{}", rec.id);
    assert_eq!(store.get_camera(&rec.id).await.unwrap().unwrap(), rec);
    assert!(matches!(store.insert_camera(&cam).await, Err(StoreError::Conflict { what: "camera", .. })));
    assert!(store.get_camera("cam_nope").await.unwrap().is_none());
    assert!(store.delete_camera(&rec.id).await.unwrap());
    assert!(!store.delete_camera(&rec.id).await.unwrap());
    assert!(store.list_cameras().await.unwrap().is_empty());
}

#[tokio::test]
async fn promotion_keeps_exactly_one_active_model() {
    let (_dir, store) = temp_store().await;
    assert!(store.active_model().await.unwrap().is_none());
    for v in ["m1", "m2"] {
        let metrics = serde_json::json!({"rows": [{"method": "uavcast", "frames": 3}]});
        store.register_model(&NewModel { version: v.into(), model_dir: format!("/models/{v}"), metrics }).await.unwrap();
    }
    let dup = NewModel { version: "m1".into(), model_dir: "x".into(), metrics: serde_json::json!({}) };
    assert!(matches!(store.register_model(&dup).await, Err(StoreError::Conflict { .. })));
    assert!(store.promote_model("nope").await.unwrap().is_none());
    let m1 = store.promote_model("m1").await.unwrap().unwrap();
    assert!(m1.is_active && m1.promoted_at_ms.is_some());
    store.promote_model("m2").await.unwrap().unwrap();
    let active: Vec<_> = store.list_models().await.unwrap().into_iter().filter(|m| m.is_active).collect();
    assert_eq!(active.len(), 1);
    assert_eq!(active[0].version, "m2");
    assert_eq!(store.get_model("m1").await.unwrap().unwrap().metrics["rows"][0]["frames"], 3);
}

#[tokio::test]
async fn api_keys_authenticate_only_exactly() {
    let (_dir, store) = temp_store().await;
    let admin = create_api_key(&store, Role::Admin).await.unwrap();
    let client = store.create_api_key(Role::Client, Some("ci")).await.unwrap();
    assert!(admin.starts_with("uavcast_") && admin.len() == 8 + 16 + 1 + 64, "{admin}");
    assert_eq!(authenticate(&store, &admin).await.unwrap().unwrap().role, Role::Admin);
    let rec = authenticate(&store, &client).await.unwrap().unwrap();
    assert_eq!((rec.role, rec.label.as_deref()), (Role::Client, Some("ci")));
    // One flipped secret digit, a truncated key, garbage: all rejected.
    let mut wrong = client.clone();
    let last = wrong.pop().unwrap();
    wrong.push(if last == '0' { '1' } else { '0' });
    for bad in [wrong.as_str(), &client[..client.len() - 1], "", "uavcast_", "Bearer x", "uavcast_zz_zz"] {
        assert!(authenticate(&store, bad).await.unwrap().is_none(), "{bad}");
    }
    assert!(Role::Admin.allows(Role::Client) && !Role::Client.allows(Role::Admin));
    assert_eq!("admin".parse::<Role>().unwrap(), Role::Admin);
    assert!("root".parse::<Role>().is_err());
    assert_eq!(store.list_api_keys().await.unwrap().len(), 2);
    assert!(store.revoke_api_key(&rec.id).await.unwrap());
    assert!(authenticate(&store, &client).await.unwrap().is_none());
}
